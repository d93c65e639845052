"""A simulation (plant + controller + scene) and one-shot rollouts for the learner (ExecuteRollout).

``Simulation.step()`` advances one physics step under computed torque. ``execute_rollout`` resets a
scene to the trajectory's first point, runs the trajectory (plus ``settle_time``) as fast as the CPU
allows and returns what the costs of Eq. 40-41 need, sampled every ``sample_stride`` steps.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .config import ObstacleSpec, RobotConfig, SceneSpec
from .control import Controller, JointTrajectoryData, TrajectoryError
from .plant import Plant, pb
from .scene import Scene


class Simulation:
    """One pybullet world: the robot under computed torque, obstacles, cup and ball."""

    def __init__(self, cfg: RobotConfig, scenes: dict[str, SceneSpec] | None = None, gui: bool = False) -> None:
        self.cfg = cfg
        self.scenes = scenes or {"empty": SceneSpec(name="empty", start={})}
        self.plant = Plant(cfg, gui=gui)
        self.ctrl = Controller(self.plant)
        self.scene = Scene(self.plant)
        self.scene_name = "empty"
        self.t = 0.0                     # simulated time [s]
        self.steps = 0
        pl = self.plant
        self.q, self.dq = pl.state()
        self.qdd = np.zeros(pl.dof)

    # -- state -------------------------------------------------------------------------------
    def start_posture(self, scene: str) -> np.ndarray:
        """All movable joints: home, overridden by the scene's start of the active joints (a start
        value of a locked joint is ignored: locked joints stay at home). Raises KeyError when the
        scene is unknown or names joints this robot does not have (a scene of another robot)."""
        pl = self.plant
        if scene not in self.scenes:
            raise KeyError(f"scene {scene!r} unknown; configured scenes: {sorted(self.scenes)}")
        start = self.scenes[scene].start
        foreign = [j for j in start if j not in pl.dof_of]
        if foreign:
            raise KeyError(f"scene {scene!r} is not a scene of this robot ({self.cfg.model}): its start names "
                           f"joint(s) {foreign} that it does not have")
        q = pl.home.copy()
        active = set(self.cfg.active_joints)
        for j, v in start.items():
            if j in active:
                q[pl.dof_of[j]] = v
        return q

    def reset(self, scene: str | None = None, q_active: np.ndarray | None = None,
              extra_obstacles: list[ObstacleSpec] | None = None, hold_ball: bool = True) -> None:
        """Reset time, robot (to ``q_active`` or the scene start, at rest) and, if ``scene`` is given,
        the scene's obstacles, cup and ball (held under the hand)."""
        pl = self.plant
        name = self.scene_name if scene is None else scene
        if name not in self.scenes:
            raise KeyError(f"scene {name!r} unknown; configured scenes: {sorted(self.scenes)}")
        q = self.start_posture(name)
        if q_active is not None:
            q[pl.active_dofs] = q_active
        pl.reset(q)
        self.q, self.dq = q.copy(), np.zeros(pl.dof)
        self.qdd = np.zeros(pl.dof)
        self.ctrl.hold_at(q[pl.active_dofs])
        self.t, self.steps = 0.0, 0
        if scene is not None:
            spec = self.scenes[name]
            self.scene.load(spec, extra_obstacles)
            self.scene_name = name
            if spec.ball is not None and hold_ball:
                self.scene.spawn_ball(spec.ball, hold=True)

    def step(self) -> None:
        """One physics step under computed torque; updates q, dq, qdd (finite difference) and t."""
        pl = self.plant
        tau = self.ctrl.torques(self.t, self.q, self.dq)
        pl.apply_torques(tau)
        pl.step()
        self.t += pl.dt
        self.steps += 1
        s = pb.getJointStates(pl.robot, pl.movable, physicsClientId=pl.cid)
        q = np.array([x[0] for x in s])
        dq = np.array([x[1] for x in s])
        self.qdd = (dq - self.dq) / pl.dt
        self.q, self.dq = q, dq

    def active_state(self) -> tuple[np.ndarray, np.ndarray]:
        a = self.plant.active_dofs
        return self.q[a].copy(), self.dq[a].copy()

    def close(self) -> None:
        self.plant.close()


@dataclass
class RolloutResult:
    success: bool
    message: str
    dt: float = 0.0
    joint_names: list[str] = field(default_factory=list)
    torque_sq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    qdd_sq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    ee_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    min_link_distance: float = math.inf
    task_success: bool = False
    ball_final: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    limit_violations: int = 0
    max_limit_violation: float = 0.0
    tracking_rmse: float = 0.0
    sim_time: float = 0.0
    wall_time: float = 0.0


def execute_rollout(sim: Simulation, scene: str, traj: JointTrajectoryData, settle_time: float = 0.0,
                    sample_stride: int = 1, release_ball: bool = True,
                    extra_obstacles: list[ObstacleSpec] | None = None,
                    distance_every: int = 5) -> RolloutResult:
    """Reset ``scene`` with the robot at the trajectory's first point, track it, settle, report.

    ``traj`` must be validated (control.validate_trajectory) and name only active joints; active
    joints it does not name start at the scene's start posture and are held there.
    Link distances are checked every ``distance_every`` physics steps.
    """
    wall0 = time.perf_counter()
    if scene not in sim.scenes:
        return RolloutResult(False, f"scene: {scene!r} unknown; configured scenes: {sorted(sim.scenes)}")
    if not (math.isfinite(settle_time) and 0.0 <= settle_time <= 60.0):
        return RolloutResult(False, f"settle_time = {settle_time} s must be in [0, 60]")
    if sample_stride < 1:
        sample_stride = 1
    pl = sim.plant
    cfg = sim.cfg
    active = list(cfg.active_joints)
    idx = [active.index(n) for n in traj.joint_names]
    try:
        q_start = sim.start_posture(scene)[pl.active_dofs]
        q_start[idx] = traj.positions[0]
        sim.reset(scene, q_start, extra_obstacles)
    except Exception as e:  # noqa: BLE001 - reported, never raised through the service
        return RolloutResult(False, f"reset failed: {e}")
    if traj.velocities is not None:
        # start with the first point's velocity
        dq0 = np.zeros(pl.dof)
        dq0[pl.active_dofs[idx]] = traj.velocities[0]
        pl.reset(sim.q, dq0)
        sim.dq = dq0
        if sim.scene.ball is not None and sim.scene.ball_constraint is not None:
            pass  # the constraint drags the ball along from the first step
    sim.ctrl.set_trajectory(traj, 0.0, 0.0)
    n_traj = int(math.ceil(traj.times[-1] / pl.dt - 1e-9))
    n_settle = int(math.ceil(settle_time / pl.dt - 1e-9))
    n_total = n_traj + n_settle
    n_samples = n_total // sample_stride + 1
    a = pl.active_dofs
    torque_sq = np.empty(n_samples)
    qdd_sq = np.empty(n_samples)
    positions = np.empty((n_samples, len(a)))
    ee_path = np.empty((n_samples, 3))
    lo, hi = pl.cdmp_lower, pl.cdmp_upper
    violations = 0
    max_violation = 0.0
    sq_err = 0.0
    min_dist = math.inf
    links = cfg.monitored_links
    link_ids = [pl.link_index[n] for n in links]
    dmax = max(cfg.distance_max, 0.05)
    check_dist = bool(sim.scene.obstacles) and bool(links)
    k_out = 0
    scene_spec = sim.scenes[scene]
    released = False

    def record(k: int) -> None:
        nonlocal k_out
        tau = sim.ctrl.last_tau[a]
        qdd = sim.qdd[a]
        torque_sq[k_out] = float(tau @ tau)
        qdd_sq[k_out] = float(qdd @ qdd)
        positions[k_out] = sim.q[a]
        ee_path[k_out] = pl.ee_position()
        k_out += 1

    # sample 0: the start state (torques of the first step are unknown yet: computed here)
    sim.ctrl.torques(sim.t, sim.q, sim.dq)
    record(0)
    for k in range(1, n_total + 1):
        if k == n_traj + 1 and release_ball and not released:
            sim.scene.release_ball()
            released = True
        sim.step()
        qa = sim.q[a]
        if k <= n_traj:
            q_ref = sim.ctrl.reference(sim.t)[0]
            err = qa - q_ref
            sq_err += float(err @ err)
        over = np.maximum(lo - qa, qa - hi)
        worst = float(over.max())
        if worst > 1e-9:
            violations += 1
            max_violation = max(max_violation, worst)
        if check_dist and k % distance_every == 0:
            min_dist = min(min_dist, sim.scene.min_link_distance(link_ids, dmax))
        if k % sample_stride == 0:
            record(k)
    if release_ball and not released:
        sim.scene.release_ball()
    if check_dist:
        min_dist = min(min_dist, sim.scene.min_link_distance(link_ids, dmax))
    bs = sim.scene.ball_state()
    if scene_spec.cup is not None:
        task = sim.scene.ball_in_cup()
    else:
        task = min_dist > 0.0
    rmse = math.sqrt(sq_err / max(n_traj, 1) / len(a))
    return RolloutResult(
        success=True, message=f"ok: {n_total} steps, {k_out} samples",
        dt=pl.dt * sample_stride, joint_names=active,
        torque_sq=torque_sq[:k_out], qdd_sq=qdd_sq[:k_out], positions=positions[:k_out],
        ee_path=ee_path[:k_out], min_link_distance=min_dist, task_success=bool(task),
        ball_final=bs[0] if bs is not None else np.full(3, math.nan),
        limit_violations=violations, max_limit_violation=max_violation, tracking_rmse=rmse,
        sim_time=sim.t, wall_time=time.perf_counter() - wall0,
    )


def trajectory_from_arrays(names: list[str], times: np.ndarray, P: np.ndarray,
                           V: np.ndarray | None = None, A: np.ndarray | None = None) -> JointTrajectoryData:
    if P.shape != (len(times), len(names)):
        raise TrajectoryError(f"positions shape {P.shape} != ({len(times)}, {len(names)})")
    return JointTrajectoryData(list(names), np.asarray(times, float), P, V, A)
