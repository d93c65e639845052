"""Reference trajectories and computed-torque control (paper Eq. 2).

    tau = M(q) (qdd_ref + Kp (q_ref - q) + Kd (dq_ref - dq)) + h(q, dq)

applied to every movable joint: the active joints follow the reference trajectory, the others are
held at home with the same law. Interpolation between trajectory points follows
joint_trajectory_controller: positions only -> linear, + velocities -> cubic Hermite,
+ accelerations -> quintic Hermite. Before the first point the reference moves from the state it
had when the trajectory arrived; after the last point it holds the last position. The reference is
per joint: a trajectory replaces the reference of the joints it names only (``Controller``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .plant import Plant


class TrajectoryError(ValueError):
    """A trajectory is malformed; the message names the field, the index and the value."""


@dataclass
class JointTrajectoryData:
    """Plain-data view of a trajectory_msgs/JointTrajectory (times relative to its start) [s, rad]."""

    joint_names: list[str]
    times: np.ndarray                 # (n,) time_from_start
    positions: np.ndarray             # (n, m)
    velocities: np.ndarray | None = None      # (n, m) or None
    accelerations: np.ndarray | None = None   # (n, m) or None


def validate_trajectory(names: Sequence[str], times: Sequence[float],
                        positions: Sequence[Sequence[float]],
                        velocities: Sequence[Sequence[float]] | None,
                        accelerations: Sequence[Sequence[float]] | None,
                        known_joints: Sequence[str]) -> JointTrajectoryData:
    """Check a trajectory and return it as arrays; raise TrajectoryError naming the culprit.

    ``velocities``/``accelerations`` per point may be empty (absent); they must be absent or present
    for all points alike. Times must be finite, >= 0 and strictly increasing.
    """
    names = list(names)
    if not names:
        raise TrajectoryError("joint_names is empty")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise TrajectoryError(f"joint_names has duplicates: {dup}")
    unknown = [n for n in names if n not in known_joints]
    if unknown:
        raise TrajectoryError(f"joint_names: unknown joint(s) {unknown}; this bridge controls {list(known_joints)}")
    n = len(positions)
    if n == 0:
        raise TrajectoryError("points is empty")
    if len(times) != n:
        raise TrajectoryError(f"{len(times)} time_from_start values for {n} points")
    m = len(names)
    t = np.asarray(times, dtype=float)
    for i, ti in enumerate(t):
        if not math.isfinite(ti) or ti < 0:
            raise TrajectoryError(f"points[{i}].time_from_start = {ti} is not finite and >= 0")
        if i > 0 and not ti > t[i - 1]:
            raise TrajectoryError(f"points[{i}].time_from_start = {ti} s is not greater than "
                                  f"points[{i - 1}].time_from_start = {t[i - 1]} s (must increase strictly)")

    def block(field: str, rows: Sequence[Sequence[float]] | None, required: bool) -> np.ndarray | None:
        if rows is None:
            return None
        lens = [len(r) for r in rows]
        if not required and all(k == 0 for k in lens):
            return None
        out = np.empty((n, m))
        for i, r in enumerate(rows):
            if len(r) != m:
                raise TrajectoryError(f"points[{i}].{field} has {len(r)} values for {m} joint_names"
                                      + ("" if required else " (give all points or none)"))
            a = np.asarray(r, dtype=float)
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                k = int(bad[0])
                raise TrajectoryError(f"points[{i}].{field}[{k}] ({names[k]}) = {a[k]} is not finite")
            out[i] = a
        return out

    P = block("positions", positions, True)
    assert P is not None
    V = block("velocities", velocities, False)
    A = block("accelerations", accelerations, False)
    if A is not None and V is None:
        raise TrajectoryError("accelerations given without velocities")
    return JointTrajectoryData(names, t, P, V, A)


class Reference:
    """Piecewise-polynomial reference over time [s] for ``m`` joints, evaluated with derivatives."""

    def __init__(self, times: np.ndarray, P: np.ndarray, V: np.ndarray | None, A: np.ndarray | None) -> None:
        self.times = np.asarray(times, dtype=float)
        self._tlist = self.times.tolist()   # bisect on a list: no numpy scalars per comparison
        self._t_first, self._t_last = self._tlist[0], self._tlist[-1]
        self.P = P
        n, m = P.shape
        self.m = m
        # coefficients c[k, seg, j] of sum_k c_k s^k, s = t - t_seg
        self.coef = np.zeros((6, max(n - 1, 0), m))
        for s in range(n - 1):
            h = self.times[s + 1] - self.times[s]
            p0, p1 = P[s], P[s + 1]
            if V is None:
                self.coef[0, s], self.coef[1, s] = p0, (p1 - p0) / h
                continue
            v0, v1 = V[s], V[s + 1]
            if A is None:
                self.coef[0, s], self.coef[1, s] = p0, v0
                self.coef[2, s] = (3 * (p1 - p0) / h - 2 * v0 - v1) / h
                self.coef[3, s] = (2 * (p0 - p1) / h + v0 + v1) / h ** 2
                continue
            a0, a1 = A[s], A[s + 1]
            self.coef[0, s], self.coef[1, s], self.coef[2, s] = p0, v0, a0 / 2
            self.coef[3, s] = (20 * (p1 - p0) - (8 * v1 + 12 * v0) * h - (3 * a0 - a1) * h ** 2) / (2 * h ** 3)
            self.coef[4, s] = (30 * (p0 - p1) + (14 * v1 + 16 * v0) * h + (3 * a0 - 2 * a1) * h ** 2) / (2 * h ** 4)
            self.coef[5, s] = (12 * (p1 - p0) - 6 * (v1 + v0) * h - (a0 - a1) * h ** 2) / (2 * h ** 5)

        self.coef_t = np.ascontiguousarray(self.coef.transpose(1, 0, 2))  # (seg, 6, m)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, dq, ddq) at time t; held constant (zero velocity/acceleration) outside the span.

        The span is closed: at its first and last instants the polynomials give the points' own
        velocities and accelerations (a trajectory that starts in motion starts in motion at its
        first instant, as joint_trajectory_controller samples it; holding at rest there put a 1 ms
        dip to zero velocity at the start of every segment)."""
        if t < self._t_first or len(self._tlist) == 1:
            z = np.zeros(self.m)
            return self.P[0].copy(), z, z.copy()
        if t > self._t_last:
            z = np.zeros(self.m)
            return self.P[-1].copy(), z, z.copy()
        s = min(bisect.bisect_right(self._tlist, t) - 1, len(self._tlist) - 2)
        x = t - self._tlist[s]
        x2 = x * x
        x3 = x2 * x
        x4 = x3 * x
        pw = np.array(((1.0, x, x2, x3, x4, x4 * x),
                       (0.0, 1.0, 2 * x, 3 * x2, 4 * x3, 5 * x4),
                       (0.0, 0.0, 2.0, 6 * x, 12 * x2, 20 * x3)))
        out = pw @ self.coef_t[s]
        return out[0], out[1], out[2]


def minimum_jerk(q0: np.ndarray, q1: np.ndarray, duration: float,
                 t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk move from q0 to q1 (rest to rest): (q, dq, ddq) at time t."""
    s = min(max(t / duration, 0.0), 1.0)
    d = q1 - q0
    p = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    v = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / duration
    a = (60 * s - 180 * s ** 2 + 120 * s ** 3) / duration ** 2
    return q0 + p * d, v * d, a * d


def minimum_jerk_points(q0: np.ndarray, q1: np.ndarray, duration: float, n: int) -> JointTrajectoryData:
    """Sampled minimum-jerk trajectory with positions, velocities and accelerations (n points)."""
    ts = np.linspace(0.0, duration, n)
    P, V, A = (np.array(x) for x in zip(*(minimum_jerk(q0, q1, duration, t) for t in ts)))
    return JointTrajectoryData([], ts, P, V, A)


@dataclass
class _Segment:
    """One trajectory in progress (or a hold) and the active joints it drives.

    ``ref`` spans all active joints (the columns of the joints it does not drive are ignored);
    ``ref is None`` holds ``hold`` at rest."""

    ref: Reference | None
    t0: float
    hold: np.ndarray
    joints: list[int]

    def finished(self, t: float) -> bool:
        return self.ref is None or t - self.t0 >= self.ref.duration

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.ref is None:
            z = np.zeros(len(self.hold))
            return self.hold.copy(), z, z.copy()
        return self.ref.sample(t - self.t0)


class Controller:
    """Computed-torque tracking of the active joints; the rest held at home.

    The reference is per joint, as with one joint_trajectory_controller per joint set: each active
    joint follows the last trajectory that named it (a ``Reference`` started at its ``t0``, sim
    time), or holds. ``set_trajectory`` replaces the reference of the joints it names only,
    starting from their reference state at that moment; every other joint keeps following its own
    trajectory or holds its last point. Two controllers driving disjoint joint sets (the two arms)
    thus do not disturb each other.
    """

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        cfg = plant.cfg
        self.kp, self.kd = cfg.kp, cfg.kd
        self.active = list(cfg.active_joints)
        m = len(self.active)
        self.segments: list[_Segment] = [_Segment(None, 0.0, plant.home[plant.active_dofs].copy(), list(range(m)))]
        self.last_tau = np.zeros(plant.dof)
        # what the last ``torques`` call followed: (t, q_ref, dq_ref, ddq_ref of the active joints,
        # the measured q of all movable joints it was given); read by the bridge's reference log
        self.last_reference: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def hold_at(self, q_active: np.ndarray) -> None:
        """Every active joint holds ``q_active`` at rest (any trajectory dropped)."""
        self.segments = [_Segment(None, 0.0, np.asarray(q_active, dtype=float).copy(), list(range(len(self.active))))]

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference (q, dq, ddq) of the active joints at sim time t."""
        if len(self.segments) == 1:
            return self.segments[0].sample(t)
        m = len(self.active)
        q, dq, ddq = np.empty(m), np.empty(m), np.empty(m)
        for seg in self.segments:
            qs, dqs, dds = seg.sample(t)
            j = seg.joints
            q[j], dq[j], ddq[j] = qs[j], dqs[j], dds[j]
        return q, dq, ddq

    def set_trajectory(self, traj: JointTrajectoryData, t_start: float, t_now: float) -> None:
        """Track ``traj`` (validated) from sim time ``t_start`` on the joints it names; the other
        active joints keep their own reference (a trajectory in progress, or their last point)."""
        q_now, dq_now, dd_now = self.reference(t_now)
        idx = [self.active.index(n) for n in traj.joint_names]
        n = len(traj.times)
        m = len(self.active)
        P: np.ndarray = np.tile(q_now, (n, 1))
        P[:, idx] = traj.positions
        V: np.ndarray | None = None
        A: np.ndarray | None = None
        if traj.velocities is not None:
            V = np.zeros((n, m))
            V[:, idx] = traj.velocities
        if traj.accelerations is not None:
            A = np.zeros((n, m))
            A[:, idx] = traj.accelerations
        times = traj.times + (t_start - t_now)   # relative to now
        if abs(times[0]) <= 1e-9:
            # point 0 is due now: it is the start state (rollouts, or time_from_start = 0 and no stamp)
            pass
        elif times[0] > 0:
            # a future start: from the current reference state now, smoothly to point 0
            times = np.concatenate([[0.0], times])
            P = np.vstack([q_now, P])
            V = None if V is None else np.vstack([dq_now, V])
            A = None if A is None else np.vstack([dd_now, A])
        elif times[-1] > 0:
            # started in the past (a stamped segment that took a while to arrive): sampled at the
            # present between its own points, as joint_trajectory_controller does once the first
            # point is past. Blending from the old reference to the next point instead would
            # squeeze the mismatch into the fraction of a period left before that point.
            pass
        else:
            # the whole trajectory lies in the past: refused, the current reference stays
            # (joint_trajectory_controller rejects it too; holding its last point would jump there)
            raise TrajectoryError(f"the trajectory ended {-times[-1]:.3f} s ago (header.stamp + last "
                                  "time_from_start is in the past): nothing left to track")
        # The new segment drives the named joints, and also every joint whose own reference is over
        # (holding its last point): the new segment holds exactly that point in the columns it was
        # not given (current reference, zero velocity and acceleration), so handing them over
        # changes nothing and keeps a single segment whenever nothing else is in progress.
        named = set(idx)
        kept: list[_Segment] = []
        for seg in self.segments:
            if seg.finished(t_now):
                named.update(seg.joints)
                continue
            seg.joints = [j for j in seg.joints if j not in named]
            if seg.joints:
                kept.append(seg)
        self.segments = kept + [_Segment(Reference(times, P, V, A), t_now, q_now, sorted(named))]

    def finished(self, t: float) -> bool:
        """Every joint's trajectory is over (or it holds)."""
        return all(seg.finished(t) for seg in self.segments)

    def torques(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """tau for all movable joints at sim time t and state (q, dq)."""
        pl = self.plant
        ad = pl.active_dofs
        qa, dqa, dda = self.reference(t)
        self.last_reference = (t, qa, dqa, dda, q)
        a = self.kp * (pl.home - q) - self.kd * dq       # locked joints: hold home at rest
        a[ad] = dda + self.kp * (qa - q[ad]) + self.kd * (dqa - dq[ad])
        # M(q) a + h(q, dq) in one recursive Newton-Euler pass: inverse dynamics at acceleration a
        # (identical to forming M and h separately, ~7x cheaper; test_control checks the identity)
        tau = pl.inverse_dynamics(q, dq, a)
        self.last_tau = tau
        return tau
