"""What every part of the reaching experiment shares: the goal, the paper's figures, the board's
marker id, the node's limits and the coupling settings of config/robot.toml."""

from __future__ import annotations

import time
import tomllib
from typing import Any

from sim_bridge.config import load_robot, repo_root

ROOT = repo_root()

# the one definition of the reaching goal: [reaching] goal_ee of config/scenes.toml
_GOAL = tomllib.loads((ROOT / "config" / "scenes.toml").read_text())["reaching"]["goal_ee"]
GOAL: tuple[float, float, float] = (float(_GOAL[0]), float(_GOAL[1]), float(_GOAL[2]))
PAPER: dict[str, Any] = {
    # the headline: the online closed loop (link coupling from the bridge's measured distances)
    "link_distance_with_m_online": 0.0103,
    "ee_final_online": [0.354, 0.083, 0.848],
    # plan mode (the node's capsule model) and the rest
    "link_distance_without_m": -0.0137,
    "link_distance_with_m": 0.0103,
    "ee_final": [0.354, 0.083, 0.848],
    "strong_field_cdmp_violations": 0,
    "strong_field_dmp_violations": "> 0",
}
LINK = "l_upper_arm"
BOARD_NS, BOARD_ID = "reach_board", 0
BOARD_OID = f"{BOARD_NS}/{BOARD_ID}"
# plan period of the strong-field node: the node integrates its plan at the trajectory period, and
# at 10 ms a x500 field makes the CDMP chatter between its limits faster than the plant can follow
STRONG_DT = 0.001
# the ripple is measured once the distance has settled: from this long after the first entry
# into the influence zone (the first bounce off the zone is a transient, reported separately)
SETTLE_S = 0.25
# labels of the live records (plot legends, trace keys)
WITHOUT = "without coupling"
WITH = "with link coupling (Eq. 12)"
ONLINE = "online closed loop (bridge distances, compensated)"
ONLINE_RAW = "online, distances as measured, 50 Hz (contrast)"


class Failure(RuntimeError):
    """A step of the experiment failed (message says which and why)."""


def log(msg: str) -> None:
    print(f"[reach {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def node_limits() -> tuple[list[str], list[float], list[float]]:
    """The node's joints and limits: robot.toml's active joints with the URDF limits."""
    r = load_robot(ROOT / "config" / "robot.toml")
    names = list(r.active_joints)
    return names, [r.limits[j][0] for j in names], [r.limits[j][1] for j in names]


def lower_of(names: list[str]) -> list[float]:
    """The node's lower limits of the joints ``names``."""
    n, lo, _ = node_limits()
    return [lo[n.index(x)] for x in names]


def upper_of(names: list[str]) -> list[float]:
    """The node's upper limits of the joints ``names``."""
    n, _, hi = node_limits()
    return [hi[n.index(x)] for x in names]


def _coupling() -> dict[str, Any]:
    coupling: dict[str, Any] = tomllib.loads((ROOT / "config" / "robot.toml").read_text()).get("coupling", {})
    return coupling


def strong_factor() -> float:
    """[coupling] strong_factor of config/robot.toml (the paper's very strong field)."""
    return float(_coupling().get("strong_factor", 1000.0))


def link_influence() -> float:
    """[coupling] link_influence_m of config/robot.toml: the link field acts below this distance."""
    return float(_coupling().get("link_influence_m", 0.01))
