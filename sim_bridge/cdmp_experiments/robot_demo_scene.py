"""What `robot_demo` computes in a kinematic copy of the scene (no ROS): the goal postures of any
arm, the monitored link the obstacle goes beside, and the box.

**Placement rule.** The link coupling (Eq. 12) moves a link only in the null space of the end
effector: ``ddq = (J_o (I - J_e^+ J_e))^+ ddx_l``. A box beside a link whose null-space motion
is small (a wrist a few cm from the flange) is one the field cannot push the link away from. So
the box goes beside the monitored link (``robot.monitored_links``) and along the direction that
null-space motion moves most, at the midpoint posture of the plain path: for each link the
largest singular value of ``J_l N`` (``J_l`` the 3 x n position Jacobian of the link's centre of
mass, ``N = I - J_e^+ J_e``) and its left singular vector. A box along that direction whose
nearest face the chosen link passes ``clearance`` from on the plain path (bisection on the
offset) is accepted when every other monitored link stays outside the field's influence distance
from it (the field then has one link to move, and a link it cannot move away does not decide the
measured distance); else the next candidate (the horizontal direction away from the base, then
the links by decreasing score) is tried, and when none qualifies the one that keeps the other
links farthest. The robot config's ``[demo] obstacle_link`` overrides the link.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim_bridge.config import ObstacleSpec, RobotConfig

# displacements of the joint goal and the Cartesian-goal posture from home, per joint (cycled for
# more than 7 joints): the ones the Panda and iiwa demos have always used
JOINT_GOAL_STEP = (0.6, 0.3, -0.4, 0.35, 0.3, -0.3, 0.5)
CARTESIAN_STEP = (-0.5, 0.25, 0.3, 0.3, -0.2, -0.2, 0.0)
BOX = (0.06, 0.06, 0.06)


def posture(home: np.ndarray, lower: np.ndarray, upper: np.ndarray, step: tuple[float, ...]) -> np.ndarray:
    """``home`` plus ``step`` (cycled to the number of joints), kept inside the limits by 0.05 rad
    (a quarter of the range for joints narrower than 0.2 rad)."""
    n = len(home)
    d = np.array([step[i % len(step)] for i in range(n)])
    m = np.minimum(0.05, 0.25 * (upper - lower))
    return np.clip(home + d, lower + m, upper - m)


def _com(pl: Any, link: str) -> np.ndarray:
    import pybullet as pb

    li = pl.link_index[link]
    if li < 0:
        return np.asarray(pl.link_pose(li)[0])
    return np.asarray(pb.getLinkState(pl.robot, li, physicsClientId=pl.cid)[0])


def null_space_mobility(sim: Any, cfg: RobotConfig, q: np.ndarray) -> dict[str, tuple[float, np.ndarray]]:
    """Per monitored link at active posture ``q``: the largest singular value of ``J_l N`` [m/rad]
    and its direction (unit, world frame)."""
    pl = sim.plant
    full = pl.full_from_active(q)
    pl.reset(full)
    Je = pl.jacobian_active(full)
    N = np.eye(Je.shape[1]) - np.linalg.pinv(Je, rcond=1e-6) @ Je
    out: dict[str, tuple[float, np.ndarray]] = {}
    for link in cfg.monitored_links:
        li = pl.link_index[link]
        if li < 0:
            out[link] = (0.0, np.array([1.0, 0.0, 0.0]))
            continue
        U, S, _ = np.linalg.svd(pl.jacobian_active(full, li) @ N)
        out[link] = (float(S[0]), U[:, 0])
    return out


@dataclass
class Placement:
    """The box and how it was chosen."""

    box: ObstacleSpec
    link: str
    rule: str
    direction: list[float]
    closest_link: str
    scores: dict[str, float] = field(default_factory=dict)
    tried: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        return {"link": self.link, "rule": self.rule, "direction": self.direction,
                "closest_link_on_plain_path": self.closest_link,
                "null_space_mobility_m_per_rad": self.scores, "candidates_tried": self.tried}


def _path(q_start: np.ndarray, q_goal: np.ndarray, n: int = 51) -> list[np.ndarray]:
    """The plain plan: the straight joint-space line at minimum-jerk timing, ``n`` postures."""
    out = []
    for s in np.linspace(0.0, 1.0, n):
        sm = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        out.append(q_start + sm * (q_goal - q_start))
    return out


def place_box(sim: Any, cfg: RobotConfig, q_start: np.ndarray, q_goal: np.ndarray, clearance: float,
              field_links: list[str] | None = None, influence: float = 0.01) -> Placement:
    """The 6 cm box of the demo (module docstring: the placement rule); ``field_links``: the links
    the link field acts on, when not every monitored link (plan mode: the capsule links);
    ``influence``: the field's influence distance [m] (`coupling.link_influence_m`), which the other
    monitored links must keep from the box along the plain path."""
    pl = sim.plant
    q_mid = 0.5 * (q_start + q_goal)
    mobility = null_space_mobility(sim, cfg, q_mid)
    scores = {k: round(v[0], 4) for k, v in mobility.items()}
    if cfg.demo_obstacle_link is not None:
        links, rule = [cfg.demo_obstacle_link], "demo.obstacle_link of the robot config"
    else:
        pool = [l for l in cfg.monitored_links if field_links is None or l in field_links] or list(cfg.monitored_links)
        # ties (to 1 mm/rad: two links on one frame) go to the link listed first
        links = sorted(pool, key=lambda k: (-round(mobility[k][0], 3), cfg.monitored_links.index(k)))
        rule = "the monitored link with the most null-space mobility at mid path (largest singular value of J_l N)"
        if field_links is not None:
            rule += ", among the capsule links (plan mode)"
    path = _path(q_start, q_goal)
    idx = {l: pl.link_index[l] for l in cfg.monitored_links}

    def clearances(centre: np.ndarray) -> dict[str, float]:
        """Smallest signed distance of each monitored link from a box at ``centre`` along the path."""
        sim.scene.delete_all()
        sim.scene.add_obstacle(ObstacleSpec(id="demo/1", shape="box", size=BOX, position=tuple(centre.tolist())))
        best = dict.fromkeys(idx, math.inf)
        for q in path:
            pl.reset(pl.full_from_active(q))
            for name, li in idx.items():
                best[name] = min(best[name], sim.scene.min_link_distance([li], 1.0))
        sim.scene.delete_all()
        return best

    tried: list[str] = []
    fallback: tuple[float, Placement] | None = None
    for link in links:
        pl.reset(pl.full_from_active(q_mid))
        p = _com(pl, link)
        radial = np.array([p[0], p[1], 0.0])
        radial = radial / (np.linalg.norm(radial) + 1e-12)
        u = mobility[link][1]
        u = u if float(u @ radial) >= 0 else -u          # away from the base's axis
        for name, d in (("null-space direction", u), ("horizontal, away from the base", radial)):
            lo, hi = 0.0, 0.5
            for _ in range(20):  # bisection on the offset: the link's clearance grows with it
                mid = 0.5 * (lo + hi)
                if clearances(p + mid * d)[link] < clearance:
                    lo = mid
                else:
                    hi = mid
            c = clearances(p + hi * d)
            others = min((v for k, v in c.items() if k != link), default=math.inf)
            box = ObstacleSpec(id="demo/1", shape="box", size=BOX, position=tuple((p + hi * d).tolist()))
            tried.append(f"{link} ({name}): the other links pass {others * 100:.2f} cm from it")
            placed = Placement(box, link, rule + f"; {name}", np.round(d, 4).tolist(),
                               min(c, key=lambda k: c[k]), scores, tried)
            if others >= influence:
                return placed
            if fallback is None or others > fallback[0]:
                fallback = (others, placed)
    assert fallback is not None
    fallback[1].rule += f" (no candidate kept the other links {influence * 100:.0f} cm away: the best one)"
    return fallback[1]
