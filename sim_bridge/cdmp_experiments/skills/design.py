"""What the skills experiment sends, and its contrast, without ROS: the designed demonstration
(3 s, three joints, l_elbow rising to within `PEAK_BELOW_LIMIT_RAD` of its upper limit and back),
the joint and Cartesian goals of the executions, and the plain DMP of the same demonstration rolled
out toward the same goals from the same starts (`cdmp.Primitive.imitate(..., limits=None)`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

DEMO_JOINTS = ["l_elbow", "l_shoulder_pitch", "l_shoulder_roll"]
LIMIT_JOINT = "l_elbow"              # the joint whose demonstration passes close to its upper limit
DEMO_DURATION_S = 3.0
DEMO_SAMPLES = 151
PEAK_BELOW_LIMIT_RAD = 0.005         # the demonstration's l_elbow peak: 5 mrad below the URDF limit
CONTRAST_DT_S = 0.01                 # the plain DMP's sample period (the node's plan.dt_s)
CONTRAST_N_BASIS = 20                # the node's plan.n_basis (teach_skill with n_basis = 0)
SKILL = "wave"                       # the designed demonstration, taught through ~/teach_skill
RECORDED = "wave_recorded"           # the same, driven in the simulator and recorded (~/record_demonstration)
# the recording's basis functions: it holds rest before and after the motion (3.3 s for the 3 s
# motion) and its samples are stamped at their arrival in the node, so that /joint_states delivery
# jitter enters its times; 40 basis functions keep its imitation RMSE below the bar
RECORDED_N_BASIS = 40


@dataclass
class Demonstration:
    """A demonstration of ``DEMO_JOINTS``: ``times`` (n,) [s], ``positions`` (n, 3) [rad]."""

    joints: list[str]
    times: np.ndarray
    positions: np.ndarray


def demonstration(upper_elbow: float, n: int = DEMO_SAMPLES, duration: float = DEMO_DURATION_S) -> Demonstration:
    """l_elbow 0.8 -> 1.0 with a bump up to ``upper_elbow - PEAK_BELOW_LIMIT_RAD`` on the way (a wave
    close to the limit), l_shoulder_pitch -0.55 -> -0.85, l_shoulder_roll 0.55 -> 0.7 (min-jerk)."""
    t = np.linspace(0.0, duration, n)
    u = t / duration
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    peak = upper_elbow - PEAK_BELOW_LIMIT_RAD
    elbow = 0.8 + 0.2 * s + (peak - 0.9) * np.sin(math.pi * u) ** 2
    pos = np.column_stack([np.minimum(elbow, peak), -0.55 - 0.3 * s, 0.55 + 0.15 * s])
    return Demonstration(list(DEMO_JOINTS), t, pos)


@dataclass
class Execution:
    """One execution of the taught skill: a joint goal (``joints``/``positions``) or, with
    ``point`` set, a Cartesian goal for the left hand; ``duration_s`` 0: the demonstration's;
    ``cancel_after_rad``: cancelled once the limit joint has moved that far (not a counted execution)."""

    label: str
    duration_s: float
    joints: list[str] = field(default_factory=list)
    positions: list[float] = field(default_factory=list)
    point: tuple[float, float, float] | None = None
    cancel_after_rad: float | None = None
    skill: str = SKILL
    snapshot: bool = False           # a pybullet snapshot of the live scene once it has arrived
    board: bool = False              # with the reaching experiment's board on /cdmp/obstacles (link coupling)

    @property
    def cartesian(self) -> bool:
        return self.point is not None


# joint goals: new goals for the demonstrated joints (some near their limits: l_elbow upper 1.850 and
# lower 0.262, l_shoulder_pitch lower -1.667), the demonstration's duration, 1.5x faster, 2x slower
JOINT_GOALS: list[Execution] = [
    Execution("joint: elbow 1.2, pitch -0.8 (demo's 3 s)", 0.0, ["l_elbow", "l_shoulder_pitch"], [1.2, -0.8]),
    Execution("joint: elbow 1.78 near its upper limit (2x slower, 6 s)", 6.0, ["l_elbow"], [1.78], snapshot=True),
    Execution("joint: elbow 0.5 (1.5x faster, 2 s)", 2.0, ["l_elbow"], [0.5]),
    Execution("joint: pitch -1.6 near its lower limit, elbow 1.1 (3 s)", 3.0,
              ["l_shoulder_pitch", "l_elbow"], [-1.6, 1.1]),
    Execution("joint: elbow 0.32 near its lower limit, roll 0.35 (2.5 s)", 2.5,
              ["l_elbow", "l_shoulder_roll"], [0.32, 0.35]),
    Execution("joint: elbow 1.4, pitch -0.6, roll 0.9 (4 s)", 4.0,
              ["l_elbow", "l_shoulder_pitch", "l_shoulder_roll"], [1.4, -0.6, 0.9]),
]
# postures whose left-hand positions (forward kinematics in a kinematic copy) are the Cartesian
# goals: reachable by construction; the node solves its own IK inside the limits from the measured state
CARTESIAN_POSTURES: list[dict[str, float]] = [
    {"l_shoulder_pitch": -0.9, "l_shoulder_roll": 0.6, "l_elbow": 1.3, "torso_yaw": 0.1},
    {"l_shoulder_pitch": -0.45, "l_shoulder_roll": 0.8, "l_shoulder_yaw": 0.2, "l_elbow": 0.7},
]
RECORDED_GOAL = Execution("recorded skill: elbow 1.3, pitch -0.7 (3 s)", 3.0, ["l_elbow", "l_shoulder_pitch"],
                          [1.3, -0.7], skill=RECORDED)
CANCELED = Execution("cancel: elbow 1.5 (4 s), canceled mid-motion", 4.0, ["l_elbow"], [1.5], cancel_after_rad=0.05)


def goal_vector(ex: Execution, skill_goal: np.ndarray, joints: list[str] = DEMO_JOINTS) -> np.ndarray:
    """The goal of the demonstrated ``joints``: the execution's named joints, the skill's own goal for
    the others (what the node does)."""
    g = skill_goal.copy()
    for j, p in zip(ex.joints, ex.positions):
        if j in joints:
            g[joints.index(j)] = p
    return g


def plain_dmp_rollout(demo: Demonstration, start: np.ndarray, goal: np.ndarray, duration: float) -> np.ndarray:
    """The plain DMP (no limits) of ``demo`` from ``start`` to ``goal`` over ``duration`` s:
    positions (n, 3) every CONTRAST_DT_S."""
    import cdmp

    p = cdmp.Primitive.imitate(demo.times, demo.positions, limits=None, n_basis=CONTRAST_N_BASIS)
    traj = p.rollout(start=start, goal=goal, dt=CONTRAST_DT_S, duration=duration, tau=duration)
    return np.asarray(traj.positions)


def samples_outside(positions: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> int:
    """Samples (rows) with a joint outside [lower, upper]."""
    return int(np.count_nonzero(np.any((positions < lower) | (positions > upper), axis=1)))
