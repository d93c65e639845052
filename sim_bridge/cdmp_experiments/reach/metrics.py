"""The reaching experiment's figures from plain data (no ROS, no pybullet): the ripple of a live
distance record, what one online run measured, the loop latency, the strong field at the
config's factor. Tested in sim_bridge/tests/test_experiments_reach.py."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .common import GOAL, SETTLE_S

Trace = tuple[np.ndarray, np.ndarray]


def ripple(t: np.ndarray, d: np.ndarray, influence: float,
           settle: float = 0.0) -> tuple[float | None, float | None]:
    """(peak-to-peak of the distance from ``settle`` s after its first entry into the influence
    zone to the end of the record, time of that entry); (None, None) when the link never entered
    the zone."""
    inside = np.nonzero(d < influence)[0]
    if len(inside) == 0:
        return None, None
    k = int(inside[0])
    sel = t >= t[k] + settle
    if not sel.any():
        return None, float(t[k])
    return float(d[sel].max() - d[sel].min()), float(t[k])


def final_distance(trace: Trace) -> float:
    """The distance at the end of a live record: the median of its last 10 samples."""
    return float(np.median(trace[1][-10:]))


def points_outside(points: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> int:
    """How many rows of ``points`` (points x joints) have a joint outside [lower, upper]."""
    if not len(points):
        return 0
    return int(np.sum(np.any((points < lower) | (points > upper), axis=1)))


def online_result(trace: Trace, finished: Mapping[str, str], segment_rx: list[float], points: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray, ee: list[float], keys: Mapping[str, str],
                  influence: float) -> dict[str, Any]:
    """What one online run measured: its live distance record ``trace``, the values of the node's
    'finished' status, the receive times of its segments, every streamed point (points x joints)
    against the node's limits, the measured end effector ``ee`` and the node.toml values ``keys``."""
    t_on, d_on = trace
    rip, t_contact = ripple(t_on, d_on, influence, SETTLE_S)
    p2p, _ = ripple(t_on, d_on, influence)
    gaps = np.diff(segment_rx) if len(segment_rx) > 1 else np.zeros(1)
    return {
        "trace": (t_on, d_on),
        "link_distance_m": float(np.median(d_on[-10:])),
        "link_distance_min_m": float(d_on.min()),
        "ripple_m": rip,
        "peak_to_peak_after_contact_m": p2p,
        "contact_s": t_contact,
        "stale_events": int(finished.get("stale_events", -1)),
        "segments": len(segment_rx),
        "segments_matched_to_joint_states": int(finished.get("segments_matched_to_joint_states", -1)),
        "segment_interval_max_ms": float(gaps.max() * 1e3),
        "points": int(len(points)),
        "points_outside_limits": points_outside(points, lower, upper),
        "points_finite": bool(np.all(np.isfinite(points))),
        "ee_final": [round(v, 5) for v in ee],
        "ee_error_m": float(np.linalg.norm(np.array(ee) - np.array(GOAL))),
        "node_config": dict(keys),
    }


def online_summary(res: Mapping[str, Any], contrast: bool) -> dict[str, Any]:
    """The summary keys of the online part from its runs ``res["online"]`` (and
    ``res["online_uncompensated"]`` with ``contrast``)."""
    o = res["online"]
    out: dict[str, Any] = {
        "link_distance_with_m_online": o["link_distance_m"],
        "link_distance_min_with_m_online": o["link_distance_min_m"],
        "online_ripple_m": o["ripple_m"],
        "online_ripple_definition": f"peak-to-peak of the live distance from {SETTLE_S} s after the first "
                                    "entry into the influence zone to the end of the record",
        "online_peak_to_peak_after_contact_m": o["peak_to_peak_after_contact_m"],
        "online_stale_events": o["stale_events"],
        "online_points_outside_limits": o["points_outside_limits"],
        "ee_final_online": o["ee_final"],
        "ee_error_online_m": o["ee_error_m"],
        "online_segments": o["segments"],
    }
    if contrast:
        u = res["online_uncompensated"]
        out.update({"link_distance_with_m_online_uncompensated": u["link_distance_m"],
                    "online_ripple_m_uncompensated": u["ripple_m"],
                    "online_peak_to_peak_after_contact_m_uncompensated": u["peak_to_peak_after_contact_m"],
                    "online_stale_events_uncompensated": u["stale_events"]})
        # each feature of the loop off alone, the rest as in the headline run
        for tag in ("online_no_latency_compensation", "online_no_damping", "online_no_stamping"):
            if tag in res:
                r, suffix = res[tag], tag[len("online_"):]
                out.update({f"link_distance_with_m_online_{suffix}": r["link_distance_m"],
                            f"link_distance_min_with_m_online_{suffix}": r["link_distance_min_m"],
                            f"online_ripple_m_{suffix}": r["ripple_m"],
                            f"online_stale_events_{suffix}": r["stale_events"]})
    return out


def latency_stats(latencies_ms: list[float], unfinished: int, stimulus: str) -> dict[str, Any]:
    """The loop-latency summary of the trials' stimulus-to-response times [ms]."""
    a = np.array(latencies_ms)
    return {"loop_latency_p50_ms": float(np.percentile(a, 50)), "loop_latency_p99_ms": float(np.percentile(a, 99)),
            "loop_latency_max_ms": float(a.max()), "loop_latency_trials": len(a),
            "loop_latency_samples_ms": [round(v, 3) for v in latencies_ms],
            "loop_latency_unfinished_motions": unfinished,
            "loop_latency_stimulus": stimulus}


def strong_field_at_config(factor: float, model: Mapping[str, Any], dumps: Mapping[str, Any],
                           cdmp: Mapping[str, Any], dmp: Mapping[str, Any]) -> dict[str, Any]:
    """The strong field at the config's factor: `cdmp reach-model`'s summary ``model`` and
    trajectory dumps ``dumps`` (references), the measured rollouts ``cdmp`` and ``dmp``."""
    ref = np.array(dumps["strong_cdmp"]["positions"])
    lo, hi = np.array(dumps["lower"]), np.array(dumps["upper"])
    return {
        "factor": factor,
        "cdmp_reference_samples_outside_limits": int(np.sum(np.any((ref < lo) | (ref > hi), axis=1))),
        "dmp_reference_samples_outside_limits": model["strong_field_dmp_violations"],
        "cdmp_reference_max_speed_rad_s": float(np.abs(np.array(dumps["strong_cdmp"]["velocities"])).max()),
        "cdmp_reference_max_acceleration_rad_s2": float(np.abs(np.array(dumps["strong_cdmp"]["accelerations"])).max()),
        "cdmp_reference_max_velocity_ratio": model.get("strong_field_max_velocity_ratio"),
        "cdmp_reference_max_acceleration_ratio": model.get("strong_field_max_acceleration_ratio"),
        "dmp_reference_max_velocity_ratio": model.get("strong_field_dmp_max_velocity_ratio"),
        "cdmp_measured_violations": cdmp["limit_violations"],
        "cdmp_measured_max_violation_rad": cdmp["max_limit_violation"],
        "cdmp_tracking_rmse_rad": cdmp["tracking_rmse"],
        "dmp_measured_violations": dmp["limit_violations"],
        "dmp_measured_max_violation_rad": dmp["max_limit_violation"],
    }


def widest_excursion_joint(lower: np.ndarray, upper: np.ndarray, positions: np.ndarray) -> int:
    """The joint (column of ``positions``) that goes farthest outside [lower, upper]."""
    ex = [max(float(np.max(lower[i] - positions[:, i])), float(np.max(positions[:, i] - upper[i])))
          for i in range(len(lower))]
    return int(np.argmax(ex))
