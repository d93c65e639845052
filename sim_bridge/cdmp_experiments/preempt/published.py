"""The node's trajectories as published (before any interpolation), pure: whether their points keep
the limits, whether a quintic interpolation of them (the bridge's and joint_trajectory_controller's,
``sim_bridge.control.Reference``) does, and whether each one continues the previous one at its
start instant. This places a step of the bridge's reference on the node's points, on their
consistency, or on a handover.

Input, as ``run.save_trajectories`` writes it: ``n`` points per trajectory and, concatenated per
point, time_from_start ``t``, positions ``P``, velocities ``V``, accelerations ``A``; ``stamp_ns``
per trajectory (0: starts on receipt)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .metrics import JUMP_TOLERANCE


def published_metrics(n: np.ndarray, t: np.ndarray, V: np.ndarray, A: np.ndarray, v_max: np.ndarray,
                      a_max: np.ndarray, tolerance: float = JUMP_TOLERANCE) -> dict[str, Any]:
    """The node's trajectories as published (their points, before any interpolation): ``n`` points
    per trajectory, concatenated per point: time_from_start ``t``, velocities ``V`` and
    accelerations ``A`` (nan: not given). The points' |a| / a_max, the velocity steps between
    consecutive points |v_{i+1} - v_i| / (a_max dt_i), and the acceleration field's consistency with
    them (|(v_{i+1} - v_i) / dt_i - (a_i + a_{i+1}) / 2|: what a quintic interpolation has to absorb
    between two points), so that a reference step can be placed on the node or on the interpolation."""
    n = np.asarray(n, dtype=np.int64)
    t, V, A = np.asarray(t, dtype=float), np.asarray(V, dtype=float), np.asarray(A, dtype=float)
    out: dict[str, Any] = {"published_trajectories": int(n.size), "published_points": int(t.size)}
    if t.size == 0:
        return out
    v_max, a_max = np.asarray(v_max, dtype=float), np.asarray(a_max, dtype=float)
    with np.errstate(invalid="ignore"):
        out["points_max_velocity_ratio"] = float(np.nanmax(np.abs(V) / v_max)) if np.isfinite(V).any() else None
        out["points_max_acceleration_ratio"] = float(np.nanmax(np.abs(A) / a_max)) if np.isfinite(A).any() else None
        out["points_acceleration_over"] = int((np.abs(A) > a_max * tolerance).any(axis=1).sum())
        # consecutive points of the same trajectory
        same = np.ones(t.size - 1, dtype=bool)
        same[np.cumsum(n)[:-1] - 1] = False
        dt = np.diff(t)[same]
        dv = np.diff(V, axis=0)[same]
        ratio = np.abs(dv) / (a_max * dt[:, None])
        out["points_max_velocity_step_ratio"] = float(np.nanmax(ratio)) if np.isfinite(ratio).any() else None
        out["points_velocity_steps_over"] = int((ratio > tolerance).any(axis=1).sum())
        mismatch = np.abs(dv / dt[:, None] - 0.5 * (A[1:][same] + A[:-1][same])) / a_max
        out["points_max_acceleration_mismatch_ratio"] = float(np.nanmax(mismatch)) if np.isfinite(mismatch).any() \
            else None
    return out


def quintic(h: float, p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, p1: np.ndarray, v1: np.ndarray,
            a1: np.ndarray) -> np.ndarray:
    """(6, m) coefficients of the quintic Hermite from (p0, v0, a0) to (p1, v1, a1) over ``h`` (the
    bridge's interpolation: sim_bridge.control.Reference)."""
    c = np.empty((6, len(p0)))
    c[0], c[1], c[2] = p0, v0, a0 / 2
    c[3] = (20 * (p1 - p0) - (8 * v1 + 12 * v0) * h - (3 * a0 - a1) * h ** 2) / (2 * h ** 3)
    c[4] = (30 * (p0 - p1) + (14 * v1 + 16 * v0) * h + (3 * a0 - 2 * a1) * h ** 2) / (2 * h ** 4)
    c[5] = (12 * (p1 - p0) - 6 * (v1 + v0) * h - (a0 - a1) * h ** 2) / (2 * h ** 5)
    return c


def _acc(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(len(x), m) second derivative of the quintic ``c`` at ``x``."""
    return 2 * c[2] + 6 * c[3] * x[:, None] + 12 * c[4] * x[:, None] ** 2 + 20 * c[5] * x[:, None] ** 3


def _state(c: np.ndarray, x: float) -> tuple[np.ndarray, np.ndarray]:
    pw = np.array([1.0, x, x ** 2, x ** 3, x ** 4, x ** 5])
    dpw = np.array([0.0, 1.0, 2 * x, 3 * x ** 2, 4 * x ** 3, 5 * x ** 4])
    return pw @ c, dpw @ c


def _split(n: np.ndarray) -> list[slice]:
    off = np.concatenate([[0], np.cumsum(np.asarray(n, dtype=np.int64))])
    return [slice(int(a), int(b)) for a, b in zip(off[:-1], off[1:])]


def sample_at(t: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray,
              tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(q, dq) of one trajectory at ``tau`` after its start, interpolated as the bridge does (held at
    rest before its first and after its last point)."""
    if tau < t[0]:
        return P[0].copy(), np.zeros(P.shape[1])
    if tau > t[-1] or len(t) == 1:
        return P[-1].copy(), np.zeros(P.shape[1])
    s = min(int(np.searchsorted(t, tau, side="right")) - 1, len(t) - 2)
    c = quintic(float(t[s + 1] - t[s]), P[s], V[s], A[s], P[s + 1], V[s + 1], A[s + 1])
    return _state(c, float(tau - t[s]))


def interpolated_metrics(n: np.ndarray, t: np.ndarray, P: np.ndarray, V: np.ndarray, A: np.ndarray,
                         a_max: np.ndarray, step: float = 1e-3,
                         tolerance: float = JUMP_TOLERANCE) -> dict[str, Any]:
    """The quintic interpolation of each trajectory on its own, sampled every ``step`` within each
    interval: its largest |acceleration| / a_max, the trajectories whose interpolation exceeds
    a_max (by ``tolerance``), and the largest position mismatch of two consecutive points with their
    velocities and accelerations (|p1 - p0 - h (v0 + v1) / 2 + h^2 (a1 - a0) / 12|, the correction
    the interpolation has to make; 0 for motion of up to cubic velocity)."""
    a_max = np.asarray(a_max, dtype=float)
    worst, over, mism = 0.0, 0, 0.0
    where: dict[str, Any] = {}
    for k, sl in enumerate(_split(n)):
        tt, PP, VV, AA = t[sl], P[sl], V[sl], A[sl]
        if len(tt) < 2 or not (np.isfinite(VV).all() and np.isfinite(AA).all()):
            continue
        h = np.diff(tt)
        e = np.abs(PP[1:] - PP[:-1] - h[:, None] * (VV[1:] + VV[:-1]) / 2 + h[:, None] ** 2 * (AA[1:] - AA[:-1]) / 12)
        mism = max(mism, float(e.max()))
        r_traj = 0.0
        for i in range(len(h)):
            c = quintic(float(h[i]), PP[i], VV[i], AA[i], PP[i + 1], VV[i + 1], AA[i + 1])
            x = np.append(np.arange(0.0, h[i], step), h[i])
            r = float((np.abs(_acc(c, x)) / a_max).max())
            if r > r_traj:
                r_traj = r
                if r > worst:
                    worst = r
                    where = {"trajectory": k, "interval": i, "t": float(tt[i])}
        over += int(r_traj > tolerance)
    return {"interpolated_max_acceleration_ratio": worst, "interpolated_trajectories_over": over,
            "interpolated_worst": where, "points_max_position_mismatch_rad": mism}


def handover_metrics(n: np.ndarray, stamp_ns: np.ndarray, t: np.ndarray, P: np.ndarray, V: np.ndarray,
                     A: np.ndarray) -> dict[str, Any]:
    """Each stamped trajectory against the previous one at its start instant (both stamped: one
    clock): the largest position and velocity differences between its first point and the
    previous trajectory interpolated there (what the bridge has to blend away)."""
    parts = _split(n)
    stamps = np.asarray(stamp_ns, dtype=np.int64)
    dp, dv, count = 0.0, 0.0, 0
    where: dict[str, Any] = {}
    for k in range(1, len(parts)):
        if stamps[k] == 0 or stamps[k - 1] == 0:
            continue
        a, b = parts[k - 1], parts[k]
        if not (np.isfinite(V[a]).all() and np.isfinite(A[a]).all() and np.isfinite(V[b]).all()):
            continue
        tau = (stamps[k] - stamps[k - 1]) / 1e9 + float(t[b][0])
        q, dq = sample_at(t[a], P[a], V[a], A[a], tau)
        ep, ev = float(np.abs(P[b][0] - q).max()), float(np.abs(V[b][0] - dq).max())
        count += 1
        if ev > dv:
            where = {"trajectory": k, "velocity_difference": ev, "position_difference": ep}
        dp, dv = max(dp, ep), max(dv, ev)
    return {"handovers": count, "handover_max_position_difference_rad": dp,
            "handover_max_velocity_difference": dv, "handover_worst": where}


def published_summary(n: np.ndarray, stamp_ns: np.ndarray, t: np.ndarray, P: np.ndarray, V: np.ndarray,
                      A: np.ndarray, v_max: np.ndarray, a_max: np.ndarray) -> dict[str, Any]:
    """``published_metrics``, ``interpolated_metrics`` and ``handover_metrics`` in one dict."""
    out = published_metrics(n, t, V, A, v_max, a_max)
    if t.size:
        out.update(interpolated_metrics(n, t, P, V, A, a_max))
        out.update(handover_metrics(n, stamp_ns, t, P, V, A))
    return out
