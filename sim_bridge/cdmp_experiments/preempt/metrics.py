"""The preemption experiment's figures from the bridge's 1 kHz reference log, pure (arrays in,
numbers out): the reference's velocity and acceleration against the kinematic limits, its
velocity steps, its jerk, the preemptions, and the measured joints against the URDF limits.

Definitions (issue 25, item 7):

* ``reference_max_velocity_ratio``: max over the log and the joints of |dq| / v_max;
* ``reference_max_acceleration_ratio``: max of |dv| / dt / a_max, dv the step of the reference
  velocity over one physics step dt (1 ms);
* ``reference_velocity_jumps``: physics steps on which some joint's |dv| > a_max dt * 1.01;
* ``reference_max_jerk``: max |d(dv/dt)/dt| over two consecutive steps (reported, not bounded);
* ``preemptions``: trajectories accepted while the reference was moving (some |dq| > 1e-3 at the
  last step before their arrival); ``goal_preemptions``: goals the node accepted that were sent
  while it was moving (the step that ran last before the goal's send instant on the system clock);
  ``splices``: online segments accepted;
* ``measured_violations``: measured joint samples (step x joint) outside the URDF limits.

Steps across a gap in simulated time (a reset, a missing stretch) are not differenced.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_bridge.reflog import ReferenceLogData

MOVING = 1e-3          # [rad/s]: the reference moves when some |dq| exceeds this
JUMP_TOLERANCE = 1.01  # a velocity step counts as a jump above a_max dt times this
BAR_PREEMPTIONS = 50


@dataclass
class JointLimits:
    """Per-joint limits the figures are judged against (the node's kinematic limits, the URDF's)."""

    joints: list[str]
    v_max: np.ndarray
    a_max: np.ndarray
    urdf_lower: np.ndarray
    urdf_upper: np.ndarray


def valid_steps(t: np.ndarray, physics_hz: float) -> np.ndarray:
    """(n-1,) bools: step k -> k+1 is one physics step (0 < dt <= 1.5 / physics_hz)."""
    dt = np.diff(np.asarray(t, dtype=float))
    return (dt > 0.0) & (dt <= 1.5 / physics_hz)


def reference_metrics(t: np.ndarray, dq: np.ndarray, v_max: np.ndarray, a_max: np.ndarray,
                      physics_hz: float, joints: list[str] | None = None,
                      tolerance: float = JUMP_TOLERANCE) -> dict[str, Any]:
    """Velocity and acceleration ratios, velocity jumps and jerk of the reference velocity ``dq``
    (n x m) sampled at simulated times ``t``."""
    t = np.asarray(t, dtype=float)
    dq = np.asarray(dq, dtype=float)
    v_max, a_max = np.asarray(v_max, dtype=float), np.asarray(a_max, dtype=float)
    m = dq.shape[1] if dq.ndim == 2 else 0
    names = joints or [f"joint {i}" for i in range(m)]
    out: dict[str, Any] = {"samples": int(t.shape[0])}
    if t.shape[0] == 0:
        return out | {"reference_max_velocity_ratio": 0.0, "reference_max_acceleration_ratio": 0.0,
                      "reference_velocity_jumps": 0, "reference_max_jerk": 0.0, "worst_velocity_steps": []}
    vr = np.abs(dq) / v_max
    out["reference_max_velocity_ratio"] = float(vr.max())
    out["velocity_ratio_per_joint"] = dict(zip(names, vr.max(axis=0).round(6).tolist()))
    ok = valid_steps(t, physics_hz)
    dt = np.diff(t)
    dv = np.diff(dq, axis=0)
    acc = np.zeros_like(dv)
    acc[ok] = dv[ok] / dt[ok, None]          # signed finite-difference acceleration, 0 across gaps
    ar = np.abs(acc) / a_max
    out["reference_max_acceleration_ratio"] = float(ar.max()) if ar.size else 0.0
    out["acceleration_ratio_per_joint"] = dict(zip(names, (ar.max(axis=0) if ar.size else np.zeros(m)).round(6)
                                                   .tolist()))
    over = ok[:, None] & (np.abs(dv) > a_max * dt[:, None] * tolerance)
    out["reference_velocity_jumps"] = int(over.any(axis=1).sum())
    out["velocity_jumps_per_joint"] = dict(zip(names, over.sum(axis=0).astype(int).tolist()))
    # the largest steps (at most 10), for diagnostics: when, which joint, how big against the allowed
    worst = []
    if over.any():
        rows, cols = np.nonzero(over)
        order = np.argsort(-(np.abs(dv[rows, cols]) / (a_max[cols] * dt[rows])))[:10]
        for r, c in zip(rows[order], cols[order]):
            worst.append({"t": round(float(t[r + 1]), 4), "joint": names[c], "dv": float(dv[r, c]),
                          "allowed": float(a_max[c] * dt[r])})
    out["worst_velocity_steps"] = worst
    both = ok[1:] & ok[:-1]                  # two consecutive physics steps
    if both.any():
        jerk = (acc[1:][both] - acc[:-1][both]) / dt[1:][both, None]
        out["reference_max_jerk"] = float(np.abs(jerk).max())
    else:
        out["reference_max_jerk"] = 0.0
    return out


def moving_before(times: np.ndarray, axis: np.ndarray, dq: np.ndarray, threshold: float = MOVING) -> np.ndarray:
    """For each instant of ``times`` (on the time axis ``axis`` of the log: simulated time, or the
    system clock of the steps): was the reference moving at the last step strictly before it?"""
    times = np.asarray(times)
    if times.size == 0 or len(axis) == 0:
        return np.zeros(times.shape, dtype=bool)
    k = np.searchsorted(np.asarray(axis), times, side="left") - 1
    speed = np.abs(np.asarray(dq)).max(axis=1)
    return (k >= 0) & (speed[np.clip(k, 0, None)] > threshold)


def measured_violations(q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                        joints: list[str] | None = None) -> dict[str, Any]:
    """Measured samples (step x joint) outside [lower, upper], the steps with one, the worst excursion."""
    q = np.asarray(q, dtype=float)
    m = q.shape[1] if q.ndim == 2 else 0
    names = joints or [f"joint {i}" for i in range(m)]
    if q.shape[0] == 0:
        return {"measured_violations": 0, "measured_violation_steps": 0, "measured_max_excursion_rad": 0.0,
                "measured_violations_per_joint": dict.fromkeys(names, 0)}
    exc = np.maximum(np.asarray(lower) - q, q - np.asarray(upper))
    out = exc > 0.0
    return {"measured_violations": int(out.sum()), "measured_violation_steps": int(out.any(axis=1).sum()),
            "measured_max_excursion_rad": float(max(exc.max(), 0.0)),
            "measured_violations_per_joint": dict(zip(names, out.sum(axis=0).astype(int).tolist()))}


def run_metrics(log: ReferenceLogData, limits: JointLimits, mode: str,
                goal_sent_ns: list[int] | None = None) -> dict[str, Any]:
    """Every figure of one run (``mode`` "plan" | "online") from its reference log; ``goal_sent_ns``:
    the send instants (system clock) of the goals the node accepted."""
    if log.joints != limits.joints:
        raise ValueError(f"the log's joints {log.joints} are not the limits' {limits.joints}")
    accepted = [e for e in log.events if e.accepted]
    ev_t = np.array([e.t for e in accepted])
    res: dict[str, Any] = {"mode": mode, "trajectories": len(accepted),
                           "trajectories_refused": len(log.events) - len(accepted),
                           "duration_s": float(log.t[-1] - log.t[0]) if len(log) else 0.0}
    res["preemptions"] = int(moving_before(ev_t, log.t, log.dq_ref).sum())
    res["splices"] = len(accepted) if mode == "online" else 0
    if goal_sent_ns is not None:
        sent = np.array(sorted(goal_sent_ns), dtype=np.int64)
        res["goal_preemptions"] = int(moving_before(sent, log.wall_ns, log.dq_ref).sum())
    res.update(reference_metrics(log.t, log.dq_ref, limits.v_max, limits.a_max, log.physics_hz, limits.joints))
    res.update(measured_violations(log.q, limits.urdf_lower, limits.urdf_upper, limits.joints))
    res["tracking_error_max_rad"] = float(np.abs(log.q - log.q_ref).max()) if len(log) else 0.0
    res["log_truncated_steps"] = log.truncated
    res["lag_events"] = int(log.meta.get("lag_events", 0))
    res["dropped_s"] = float(log.meta.get("dropped_s", 0.0))
    return res


SUMMED = ("preemptions", "goal_preemptions", "splices", "reference_velocity_jumps", "measured_violations",
          "measured_violation_steps", "trajectories", "trajectories_refused", "samples", "lag_events")
MAXED = ("reference_max_velocity_ratio", "reference_max_acceleration_ratio", "reference_max_jerk",
         "measured_max_excursion_rad", "tracking_error_max_rad")


def combine(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The overall figures of several runs: counts summed, maxima maxed."""
    out: dict[str, Any] = {}
    for k in SUMMED:
        vals = [r[k] for r in runs if k in r]
        if vals:
            out[k] = int(sum(vals))
    for k in MAXED:
        vals = [r[k] for r in runs if k in r]
        if vals:
            out[k] = float(max(vals))
    return out


def bars(figures: dict[str, Any], preemption_key: str = "preemptions") -> dict[str, bool]:
    """The issue's bars on one set of figures (a run or the overall)."""
    return {
        "reference_max_velocity_ratio <= 1": figures.get("reference_max_velocity_ratio", np.inf) <= 1.0,
        "reference_max_acceleration_ratio <= 1.01": figures.get("reference_max_acceleration_ratio", np.inf) <= 1.01,
        "reference_velocity_jumps == 0": figures.get("reference_velocity_jumps", -1) == 0,
        "measured_violations == 0": figures.get("measured_violations", -1) == 0,
        f"{preemption_key} >= {BAR_PREEMPTIONS}": figures.get(preemption_key, 0) >= BAR_PREEMPTIONS,
    }
