"""The bridge's reference log (``python -m sim_bridge.node --reference-log FILE``): what the live
simulation's controller actually followed, at every physics step (1 kHz), and every trajectory it
received.

Per physics step: the simulated time ``t`` at which the controller evaluated its torques, the
reference (q, dq, ddq) of the active joints it followed at that instant (``Controller.reference(t)``,
the joint_trajectory_controller-like interpolation of ``sim_bridge.control``), the measured positions
of the active joints it saw at that instant, and the system clock when the step ran (``wall_ns``,
to place outside events such as a goal sent on the system clock on the simulated time axis).

Per trajectory received on ``cdmp/trajectory`` (accepted or refused): the simulated time of its
arrival, its header stamp, the simulated instant it starts at, its point count, its joints and
first point's positions and velocities, the reference velocity at the moment it arrived, and the
bridge's verdict.

The log is kept in memory (about 230 B a step for 7 joints: 0.8 MB a simulated minute) and written
when the bridge closes, as an ``.npz`` (``load_reference_log`` reads it back). At most
``max_samples`` steps are kept (``truncated`` counts the steps after that); the events are always
kept. No ROS and no pybullet here: the recorder takes plain arrays.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "sim_bridge.reference_log/1"


@dataclass
class TrajectoryEvent:
    """One trajectory as the bridge received it."""

    t: float                       # simulated time of arrival [s]
    wall_ns: int                   # system clock at arrival [ns]
    stamp_ns: int                  # header.stamp [ns] (0: start on receipt)
    t_start: float                 # simulated instant it starts at [s] (nan when not parsed)
    points: int
    joints: list[str]
    first_positions: list[float]
    first_velocities: list[float]  # empty when the trajectory has none
    reference_velocity: list[float]   # the active joints' reference velocity at arrival [rad/s]
    accepted: bool
    message: str = ""


@dataclass
class ReferenceLogData:
    """A reference log read back: ``n`` physics steps of ``m`` active joints, and the events."""

    joints: list[str]
    physics_hz: float
    t: np.ndarray          # (n,) simulated time [s]
    wall_ns: np.ndarray    # (n,) int64 system clock when the step ran [ns]
    q_ref: np.ndarray      # (n, m) reference position [rad]
    dq_ref: np.ndarray     # (n, m) reference velocity [rad/s]
    ddq_ref: np.ndarray    # (n, m) reference acceleration [rad/s^2]
    q: np.ndarray          # (n, m) measured position at the same instant [rad]
    events: list[TrajectoryEvent] = field(default_factory=list)
    truncated: int = 0     # steps not kept (past max_samples)
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])


class ReferenceLog:
    """Records the controller's reference at every physics step and the trajectories received.

    ``record`` is called by the physics thread and ``event`` by the executor thread: each append is
    guarded by a lock of its own (cheap, never contended for long)."""

    def __init__(self, joints: Sequence[str], physics_hz: float, max_samples: int = 3_600_000,
                 chunk: int = 20_000, wall_ns: Callable[[], int] = time.time_ns) -> None:
        if max_samples < 0 or chunk < 1:
            raise ValueError(f"max_samples = {max_samples} must be >= 0 and chunk = {chunk} >= 1")
        self.joints = list(joints)
        self.m = len(self.joints)
        self.physics_hz = float(physics_hz)
        self.max_samples = int(max_samples)
        self.chunk = int(chunk)
        self.wall_ns = wall_ns
        self._lock = threading.Lock()
        self._done: list[tuple[np.ndarray, ...]] = []   # full chunks
        self._n_done = 0
        self._new_chunk()
        self.truncated = 0
        self.events: list[TrajectoryEvent] = []
        self.meta: dict[str, Any] = {}

    def _new_chunk(self) -> None:
        c, m = self.chunk, self.m
        self._t = np.empty(c)
        self._w = np.empty(c, dtype=np.int64)
        self._qr, self._dqr, self._ddqr, self._q = (np.empty((c, m)) for _ in range(4))
        self._i = 0

    def __len__(self) -> int:
        return self._n_done + self._i

    def record(self, t: float, q_ref: np.ndarray, dq_ref: np.ndarray, ddq_ref: np.ndarray,
               q: np.ndarray, wall_ns: int | None = None) -> None:
        """One physics step: the reference followed at simulated time ``t`` and the measured
        positions of the active joints at ``t``."""
        with self._lock:
            if self._n_done + self._i >= self.max_samples:
                self.truncated += 1
                return
            if self._i == self.chunk:
                self._done.append((self._t, self._w, self._qr, self._dqr, self._ddqr, self._q))
                self._n_done += self.chunk
                self._new_chunk()
            i = self._i
            self._t[i] = t
            self._w[i] = self.wall_ns() if wall_ns is None else wall_ns
            self._qr[i] = q_ref
            self._dqr[i] = dq_ref
            self._ddqr[i] = ddq_ref
            self._q[i] = q
            self._i = i + 1

    def record_step(self, sim: Any) -> None:
        """``LiveLoop.on_step``: the step ``sim`` (a ``Simulation``) just ran, from the reference
        its controller kept (``Controller.last_reference``)."""
        last = sim.ctrl.last_reference
        if last is None:
            return
        t, qa, dqa, dda, q_full = last
        self.record(t, qa, dqa, dda, q_full[sim.plant.active_dofs])

    def event(self, ev: TrajectoryEvent) -> None:
        with self._lock:
            self.events.append(ev)

    def data(self) -> ReferenceLogData:
        """Everything recorded so far, as arrays (copies)."""
        with self._lock:
            parts = self._done + [(self._t[:self._i], self._w[:self._i], self._qr[:self._i],
                                   self._dqr[:self._i], self._ddqr[:self._i], self._q[:self._i])]
            cols = [np.concatenate([p[k] for p in parts]) for k in range(6)]
            events = list(self.events)
            truncated = self.truncated
        return ReferenceLogData(self.joints, self.physics_hz, cols[0], cols[1], cols[2], cols[3], cols[4],
                                cols[5], events, truncated, dict(self.meta))

    def save(self, path: str | Path) -> Path:
        """Writes the log to ``path`` (an .npz; the folder is made); returns the path."""
        return save_reference_log(self.data(), path)


def save_reference_log(d: ReferenceLogData, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp.npz")
    header = {"format": FORMAT, "joints": d.joints, "physics_hz": d.physics_hz, "truncated": d.truncated,
              "meta": d.meta, "events": [asdict(e) for e in d.events]}
    np.savez(tmp, t=d.t, wall_ns=d.wall_ns, q_ref=d.q_ref, dq_ref=d.dq_ref, ddq_ref=d.ddq_ref, q=d.q,
             header=np.array(json.dumps(header)))
    tmp.replace(p)   # whole or not at all: a reader never sees a half-written file
    return p


def load_reference_log(path: str | Path) -> ReferenceLogData:
    """A log written by ``ReferenceLog.save``; ValueError when it is not one."""
    with np.load(Path(path), allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        if header.get("format") != FORMAT:
            raise ValueError(f"{path}: not a reference log (format {header.get('format')!r}, expected {FORMAT!r})")
        events = [TrajectoryEvent(**e) for e in header["events"]]
        return ReferenceLogData(list(header["joints"]), float(header["physics_hz"]), z["t"], z["wall_ns"],
                                z["q_ref"], z["dq_ref"], z["ddq_ref"], z["q"], events, int(header["truncated"]),
                                dict(header.get("meta", {})))
