"""The preemption experiment's stimulus, pure and seeded: when each joint goal is sent and where it
lies (as fractions of the active limits, so that the same sequence fits narrowed limits), the
instants of the limit change and of the cancel, and the new limits around the motion in progress."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# 0.3-1.2 s between two goals: the node's 2 s plans are always under way when the next comes
GAP_S = (0.3, 1.2)
# the limit change and the cancel come this long after their goal (the arm is moving then) ...
EVENT_AFTER_S = 0.3
# ... and the goal after them no sooner than this after their goal
EVENT_GAP_S = 0.8


@dataclass
class Schedule:
    """``at[k]``: when goal k is sent [s from the first]; ``fractions[k]``: where it lies in the
    active limits of the moment (0 = lower + pad, 1 = upper - pad, per joint); the limit change and
    the cancel come ``EVENT_AFTER_S`` after goals ``limits_after`` and ``cancel_after``."""

    at: np.ndarray          # (n,)
    fractions: np.ndarray   # (n, m)
    limits_after: int
    cancel_after: int
    seed: int

    def __len__(self) -> int:
        return int(self.at.shape[0])


def make_schedule(n_goals: int, n_joints: int, seed: int, gap_s: tuple[float, float] = GAP_S) -> Schedule:
    """``n_goals`` goals at random gaps in ``gap_s``; the limit change after goal n/3, the cancel
    after goal 2n/3, each followed by a gap of at least ``EVENT_GAP_S``."""
    if n_goals < 4:
        raise ValueError(f"n_goals = {n_goals}: at least 4 (a limit change and a cancel between goals)")
    lo, hi = gap_s
    if not (0.0 < lo <= hi):
        raise ValueError(f"gap_s = {gap_s} must be 0 < low <= high")
    rng = np.random.default_rng(seed)
    gaps = rng.uniform(lo, hi, n_goals - 1)
    fractions = rng.uniform(0.0, 1.0, (n_goals, n_joints))
    k_lim, k_cancel = n_goals // 3, (2 * n_goals) // 3
    for k in (k_lim, k_cancel):
        gaps[k] = max(gaps[k], EVENT_GAP_S)   # gap k: between goal k and goal k + 1
    at = np.concatenate([[0.0], np.cumsum(gaps)])
    return Schedule(at, fractions, k_lim, k_cancel, seed)


def pad_of(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """How far inside the limits goals stay: 5 % of the range, at least 0.02 rad (the node refuses
    goals on a limit, and keeps its braking margin from them)."""
    return np.maximum(0.05 * (upper - lower), 0.02)


def goal_in(fraction: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The goal at ``fraction`` of the padded limits."""
    pad = pad_of(lower, upper)
    return lower + pad + np.asarray(fraction) * (upper - lower - 2 * pad)


def narrowed_limits(q: np.ndarray, goal: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                    urdf_lower: np.ndarray, urdf_upper: np.ndarray, n_joints: int = 2,
                    band: float = 0.25, eps: float = 1e-3) -> tuple[list[int], np.ndarray, np.ndarray]:
    """New limits for the ``n_joints`` joints with the most motion left (|goal - q|): the span from
    the measured ``q`` to the running ``goal`` widened by ``band`` [rad] on both sides, inside the
    URDF limits (by ``eps``) and inside the current limits; they contain the measured state and the
    rest of the motion (its braking too). Returns (joint indices, lower, upper) of all joints."""
    left = np.abs(np.asarray(goal) - np.asarray(q))
    idx = sorted(int(i) for i in np.argsort(-left, kind="stable")[:n_joints])
    lo, hi = np.array(lower, dtype=float), np.array(upper, dtype=float)
    for i in idx:
        lo[i] = max(min(q[i], goal[i]) - band, urdf_lower[i] + eps, lower[i])
        hi[i] = min(max(q[i], goal[i]) + band, urdf_upper[i] - eps, upper[i])
        if not lo[i] < q[i] < hi[i]:
            raise ValueError(f"joint {i}: measured {q[i]} not inside the new limits [{lo[i]}, {hi[i]}]")
    return idx, lo, hi
