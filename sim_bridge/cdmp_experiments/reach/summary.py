"""The plan-mode part of the reaching summary (summary.json) from what the steps measured: pure,
no ROS, no pybullet (tested in sim_bridge/tests/test_experiments_reach.py)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_bridge.values import floats

from .common import GOAL, LINK, PAPER, WITH, WITHOUT
from .metrics import Trace, final_distance

MEASURED_IN = ("pybullet (sim bridge): distances = live /cdmp/link_distances of l_upper_arm "
               "(convex hull) at the end of the motion (median of the last 10 samples, 50 Hz); "
               "ee_final and violations from /sim/execute_rollout")
MEASURED_IN_ONLINE = ("pybullet (sim bridge): live /cdmp/link_distances of l_upper_arm (convex hull), "
                      "100 Hz; ripple = peak-to-peak after the first entry into the influence zone")


@dataclass
class PlanModeResults:
    """What the plan-mode steps measured (rollouts as `Rig.rollout` returns them)."""

    live: dict[str, Trace]          # live distance records by label (WITHOUT, WITH, the strong field's)
    replay: dict[str, Trace]        # per-link distances replayed along the rollouts r0, r1
    r0: dict[str, Any]              # rollout of T0 (uncoupled)
    r1: dict[str, Any]              # rollout of T1 (coupled)
    r2: dict[str, Any]              # rollout of T2 (strong field, the node's CDMP)
    r_dmp: dict[str, Any]           # rollout of reach-model's plain DMP under the strong field
    r_cdmp_model: dict[str, Any]    # rollout of reach-model's CDMP under the strong field
    st1: dict[str, str]             # the node's status values of T1
    st2: dict[str, str]             # ... of T2
    model: dict[str, Any]           # reach-model's summary.json at the strong factor
    lower: np.ndarray               # the CDMP limits of reach-model's dumps
    upper: np.ndarray
    q_goal: np.ndarray              # T0's final posture (the node's IK)
    p2: np.ndarray                  # T2's positions (points x joints)
    strong: float                   # the strong factor run here
    strong_config: float            # config/robot.toml's strong_factor
    extreme: dict[str, Any]         # strong_field_at_config(...) or {} (same factor)
    online: dict[str, Any]          # the online part's summary keys


def _opt_float(values: dict[str, str], key: str) -> float | None:
    return float(values[key]) if key in values else None


def plan_summary(r: PlanModeResults) -> dict[str, Any]:
    """The summary keys of the plan-mode run, in the order of summary.json."""
    ee1, ee0 = r.r1["ee_path"][-1], r.r0["ee_path"][-1]
    goal = np.array(GOAL)
    sf = r.strong
    out: dict[str, Any] = {
        "link": LINK,
        "link_distance_without_m": final_distance(r.live[WITHOUT]),
        "link_distance_with_m": final_distance(r.live[WITH]),
        "ee_final": ee1.round(5).tolist(),
        "strong_field_cdmp_violations": r.r2["limit_violations"],
        "strong_field_dmp_violations": r.r_dmp["limit_violations"],
    }
    out.update({f"paper_{k}": v for k, v in PAPER.items()})
    ex = r.extreme
    out.update({
        "measured_in": MEASURED_IN,
        "link_distance_min_with_m_live": float(r.live[WITH][1].min()),
        "link_distance_without_m_replayed": float(r.replay[WITHOUT][1][-1]),
        "link_distance_with_m_replayed": float(r.replay[WITH][1][-1]),
        "rollout_min_link_distance_all_links_without_m": r.r0["min_link_distance"],
        "rollout_min_link_distance_all_links_with_m": r.r1["min_link_distance"],
        "ee_final_without": ee0.round(5).tolist(),
        "ee_error_m": float(np.linalg.norm(ee1 - goal)),
        "ee_error_without_m": float(np.linalg.norm(ee0 - goal)),
        "paper_ee_error_m": float(np.linalg.norm(np.array(PAPER["ee_final"]) - goal)),
        "tracking_rmse_rad": {"without": r.r0["tracking_rmse"], "with": r.r1["tracking_rmse"],
                              "strong_cdmp": r.r2["tracking_rmse"], "strong_dmp": r.r_dmp["tracking_rmse"]},
        "model_link_distance_with_m": _opt_float(r.st1, "link_distance_final_m"),
        "model_link_distance_min_with_m": _opt_float(r.st1, "link_distance_min_m"),
        "model_link_distance_without_m": r.model["distance_without_m"],
        "model_ee_final_with": floats(r.st1["ee_final"]) if "ee_final" in r.st1 else None,
        "model_note": "node/reach-model kinematic model: the upper arm as a capsule of radius 3 cm between "
                      "l_shoulder_3 and l_elbow_1; the simulator measures the link's convex hull",
        "strong_factor": sf,
        "strong_factor_config": r.strong_config,
        "strong_field_at_config_factor": ex or None,
        # issue 12: the x1000 CDMP reference within v_max and a_max, measured in the simulator
        "strong_field_max_velocity_ratio": ex.get("cdmp_reference_max_velocity_ratio"),
        "strong_field_max_acceleration_ratio": ex.get("cdmp_reference_max_acceleration_ratio"),
        "strong_field_measured_violations": ex.get("cdmp_measured_violations"),
        "strong_field_measured_max_violation_rad": ex.get("cdmp_measured_max_violation_rad"),
        "strong_field_tracking_error_rad": ex.get("cdmp_tracking_rmse_rad"),
        "strong_field_unit": "physics steps (1 kHz) with a measured joint outside the CDMP limits",
        "strong_field_cdmp_max_violation_rad": r.r2["max_limit_violation"],
        "strong_field_dmp_max_violation_rad": r.r_dmp["max_limit_violation"],
        "strong_field_cdmp_reach_model_violations": r.r_cdmp_model["limit_violations"],
        "strong_field_cdmp_reference_min_margin_rad": float(np.min(np.minimum(r.p2 - r.lower, r.upper - r.p2))),
        "strong_field_dmp_model_violations_samples": r.model["strong_field_dmp_violations"],
        "strong_field_cdmp_model_violations_samples": r.model["strong_field_cdmp_violations"],
        "strong_field_model_link_distance_m": _opt_float(r.st2, "link_distance_final_m"),
        "strong_field_link_distance_live_m": final_distance(r.live[f"field x{sf:g} (CDMP)"]),
        **r.online,
        "ik_q_node_minus_reach_model_rad": float(np.max(np.abs(r.q_goal - np.array(r.model["ik_q_rad"])))),
    })
    return out
