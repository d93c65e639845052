"""The live simulation in real time, in a thread of its own (no ROS here).

``LiveLoop`` steps a ``Simulation`` at its physics rate against a monotonic clock and takes a
``LiveSample`` (joint state and/or link distances) every ``joint_state_every`` /
``distance_every`` physics steps, i.e. at fixed instants of *simulated* time. Samples go into a
``SampleQueue`` that a publisher drains in another thread: publishing never waits behind physics
and physics never waits behind publishing (a full queue drops its oldest sample and counts it).

Each sample carries the simulated time ``t`` and ``stamp_ns``, the instant on the system clock
that simulated instant corresponds to (the simulation runs in real time: ``epoch + t``). A joint
state and link distances taken at the same physics step carry the same stamp, so a consumer can
pair them exactly.

When the loop falls more than ``max_catch_up`` steps behind the clock (a busy machine), it drops
the excess time instead of bunching steps (the simulation stays consistent, it just runs slower
than real time for a moment): ``lag_events`` counts the drops and ``dropped_s`` their total.
"""

from __future__ import annotations

import collections
import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from .rollout import Simulation
from .scene import LinkDistance


@dataclass
class LiveSample:
    """What the simulation looked like at one physics step."""

    t: float                                  # simulated time [s]
    stamp_ns: int                             # system-clock instant of that simulated time [ns]
    q: np.ndarray | None = None               # all movable joints (None: no joint state in this sample)
    dq: np.ndarray | None = None
    tau: np.ndarray | None = None
    distances: list[LinkDistance] | None = None   # None: no distances in this sample


class SampleQueue:
    """A bounded FIFO between the physics thread and a publisher; a full queue drops its oldest."""

    def __init__(self, maxlen: int = 64) -> None:
        self._q: collections.deque[LiveSample] = collections.deque()
        self._maxlen = maxlen
        self._cv = threading.Condition()
        self.dropped = 0
        self.closed = False

    def put(self, s: LiveSample) -> None:
        with self._cv:
            if len(self._q) >= self._maxlen:
                self._q.popleft()
                self.dropped += 1
            self._q.append(s)
            self._cv.notify()

    def get(self, timeout: float) -> LiveSample | None:
        """The oldest sample, waiting up to ``timeout`` s; None on timeout or when closed."""
        with self._cv:
            if not self._q and not self.closed:
                self._cv.wait(timeout)
            return self._q.popleft() if self._q else None

    def close(self) -> None:
        with self._cv:
            self.closed = True
            self._cv.notify_all()


def every(physics_hz: float, rate_hz: float, what: str) -> int:
    """Physics steps between two samples of ``rate_hz`` (the nearest whole number, >= 1)."""
    if not (rate_hz > 0 and physics_hz > 0):
        raise ValueError(f"{what} = {rate_hz} Hz must be > 0")
    return max(1, round(physics_hz / rate_hz))


class LiveLoop:
    """Runs ``sim`` in real time in a daemon thread; ``lock`` guards ``sim`` (hold it to touch it).

    ``sink`` receives every sample (a ``SampleQueue.put``); it is called with the lock released.
    ``clock_ns`` is the monotonic clock and ``wall_ns`` the system clock the stamps refer to
    (injectable for tests).
    """

    def __init__(self, sim: Simulation, lock: threading.Lock, sink: Callable[[LiveSample], None],
                 links: tuple[str, ...] | list[str], distance_max: float, *, physics_hz: float,
                 joint_state_hz: float, distance_hz: float, max_catch_up: int = 50,
                 clock_ns: Callable[[], int] = time.monotonic_ns,
                 wall_ns: Callable[[], int] = time.time_ns) -> None:
        self.sim = sim
        self.lock = lock
        self.sink = sink
        self.links = tuple(links)
        self.distance_max = float(distance_max)
        self.physics_hz = float(physics_hz)
        self.js_every = every(physics_hz, joint_state_hz, "joint_state_hz")
        self.ld_every = every(physics_hz, distance_hz, "link_distance_hz")
        self.max_catch_up = int(max_catch_up)
        self.clock_ns = clock_ns
        self._offset_ns = wall_ns() - clock_ns()    # system clock - monotonic clock
        self.wall0_ns = clock_ns()                  # monotonic instant of simulated time 0
        self.lag_events = 0
        self.dropped_s = 0.0
        self.on_lag: Callable[[int], None] | None = None   # called (outside the lock) with the steps dropped
        # called after every physics step with the simulation (lock held): the reference log
        self.on_step: Callable[[Simulation], None] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: str | None = None      # why the thread stopped, if it failed

    # -- time --------------------------------------------------------------------------------
    def restart_clock(self) -> None:
        """Simulated time 0 is now (call with the lock held, right after ``sim.reset``)."""
        self.wall0_ns = self.clock_ns() - round(self.sim.t * 1e9)

    def stamp_ns(self, t: float) -> int:
        """System-clock instant of simulated time ``t``."""
        return self._offset_ns + self.wall0_ns + round(t * 1e9)

    def sim_time_of(self, stamp_ns: int) -> float:
        """Simulated time of the system-clock instant ``stamp_ns`` (the inverse of ``stamp_ns``):
        a trajectory stamped for that instant starts there, however far the physics is behind the
        clock at the moment (a mapping through the current lag would shift every segment by it)."""
        return (stamp_ns - self._offset_ns - self.wall0_ns) / 1e9

    @contextlib.contextmanager
    def paused(self) -> Iterator[None]:
        """Hold the simulation still (lock held) for a while without counting it as lag."""
        with self.lock:
            t0 = self.clock_ns()
            try:
                yield
            finally:
                self.wall0_ns += self.clock_ns() - t0

    # -- the loop ----------------------------------------------------------------------------
    def _sample(self) -> LiveSample | None:
        sim = self.sim
        js = sim.steps % self.js_every == 0
        ld = sim.steps % self.ld_every == 0
        if not (js or ld):
            return None
        s = LiveSample(t=sim.t, stamp_ns=self.stamp_ns(sim.t))
        if js:
            s.q, s.dq, s.tau = sim.q.copy(), sim.dq.copy(), sim.ctrl.last_tau.copy()
        if ld:
            s.distances = sim.scene.link_distances(self.links, self.distance_max)
        return s

    def run_due(self) -> tuple[int, list[LiveSample]]:
        """Advance the simulation to the clock (at most ``max_catch_up`` steps, dropping the rest
        of the lag); returns (steps dropped, samples taken). Takes the lock."""
        out: list[LiveSample] = []
        dropped = 0
        with self.lock:
            elapsed = self.clock_ns() - self.wall0_ns
            due = int(elapsed * self.physics_hz // 1_000_000_000) - self.sim.steps
            if due > self.max_catch_up:
                dropped = due - self.max_catch_up
                self.wall0_ns += round(dropped * 1e9 / self.physics_hz)
                self.lag_events += 1
                self.dropped_s += dropped / self.physics_hz
                due = self.max_catch_up
            on_step = self.on_step
            for _ in range(max(due, 0)):
                self.sim.step()
                if on_step is not None:
                    on_step(self.sim)
                s = self._sample()
                if s is not None:
                    out.append(s)
            next_ns = self.wall0_ns + round((self.sim.steps + 1) * 1e9 / self.physics_hz)
        self._next_ns = next_ns
        return dropped, out

    def _run(self) -> None:
        try:
            self._loop()
        except Exception as e:  # noqa: BLE001 - reported by the owner (alive() turns false)
            self.error = f"{type(e).__name__}: {e}"

    def _loop(self) -> None:
        while not self._stop.is_set():
            dropped, samples = self.run_due()
            for s in samples:
                self.sink(s)
            if dropped and self.on_lag is not None:
                self.on_lag(dropped)
            wait = (self._next_ns - self.clock_ns()) / 1e9
            if wait > 0:
                self._stop.wait(wait)

    def start(self) -> None:
        with self.lock:
            self.restart_clock()
        self._thread = threading.Thread(target=self._run, name="sim_bridge_physics", daemon=True)
        self._thread.start()

    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
