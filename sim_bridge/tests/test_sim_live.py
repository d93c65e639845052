"""The live loop (sim_bridge.live) against a fake clock: real-time stepping, samples at fixed
simulated instants with shared stamps, time dropped (and counted) when far behind, pauses."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from sim_bridge.config import ObstacleSpec
from sim_bridge.live import LiveLoop, LiveSample, SampleQueue, every


class FakeClock:
    def __init__(self) -> None:
        self.ns = 5_000_000_000

    def __call__(self) -> int:
        return self.ns

    def advance(self, s: float) -> None:
        self.ns += round(s * 1e9)


WALL_OFFSET = 1_700_000_000_000_000_000   # system clock - monotonic clock of the fake clocks


def make_loop(sim, clock: FakeClock, samples: list[LiveSample], **kw) -> LiveLoop:
    sim.reset("empty")
    sim.scene.add_obstacle(ObstacleSpec("t/0", "box", (0.1, 0.1, 0.01), (0.2, 0.1, 0.8), (0, 0, 0, 1),
                                        (1, 0, 0, 1)))
    loop = LiveLoop(sim, threading.Lock(), samples.append, ["l_upper_arm"], 0.5,
                    physics_hz=sim.cfg.physics_hz, joint_state_hz=kw.get("js", 100.0),
                    distance_hz=kw.get("ld", 100.0), max_catch_up=kw.get("catch_up", 50),
                    clock_ns=clock, wall_ns=lambda: clock() + WALL_OFFSET)
    loop.restart_clock()
    return loop


def test_steps_follow_the_clock_and_samples_share_stamps(sim) -> None:
    clock, samples = FakeClock(), list[LiveSample]()
    loop = make_loop(sim, clock, samples)
    for _ in range(10):
        clock.advance(0.0035)
        dropped, got = loop.run_due()
        assert dropped == 0
        for s in got:
            samples.append(s)
    assert sim.steps == 35                       # 35 ms at 1 kHz
    assert [round(s.t, 6) for s in samples] == [0.01, 0.02, 0.03]
    for s in samples:
        assert s.q is not None and s.distances is not None   # both at the same physics step
        assert s.stamp_ns == loop.stamp_ns(s.t)
        assert loop.sim_time_of(s.stamp_ns) == pytest.approx(s.t, abs=1e-12)
        assert s.distances[0].link_name == "l_upper_arm"
    # stamps are the simulated instant on the system clock: 10 ms apart
    assert np.diff([s.stamp_ns for s in samples]).tolist() == [10_000_000, 10_000_000]
    assert loop.lag_events == 0


def test_far_behind_the_clock_drops_time_once_and_counts_it(sim) -> None:
    clock, samples = FakeClock(), list[LiveSample]()
    loop = make_loop(sim, clock, samples, catch_up=20)
    clock.advance(0.5)                           # a 0.5 s stall
    dropped, got = loop.run_due()
    assert sim.steps == 20 and dropped == 480
    assert loop.lag_events == 1 and loop.dropped_s == pytest.approx(0.48)
    # the dropped time moved the epoch: simulated time and stamps stay consistent
    clock.advance(0.001)
    dropped, _ = loop.run_due()
    assert dropped == 0 and sim.steps == 21
    assert loop.stamp_ns(sim.t) == pytest.approx(clock() + WALL_OFFSET, abs=1_000_000)


def test_pause_is_not_lag(sim) -> None:
    clock, samples = FakeClock(), list[LiveSample]()
    loop = make_loop(sim, clock, samples, catch_up=20)
    with loop.paused():
        clock.advance(2.0)                       # a snapshot
    clock.advance(0.002)
    dropped, _ = loop.run_due()
    assert dropped == 0 and sim.steps == 2 and loop.lag_events == 0


def test_sample_rates_and_bad_rates() -> None:
    assert every(1000, 100, "x") == 10 and every(1000, 3000, "x") == 1 and every(1000, 30, "x") == 33
    with pytest.raises(ValueError, match="joint_state_hz = 0"):
        every(1000, 0, "joint_state_hz")


def test_queue_drops_oldest_when_full() -> None:
    q = SampleQueue(maxlen=3)
    for k in range(5):
        q.put(LiveSample(t=k, stamp_ns=k))
    assert q.dropped == 2
    got = [q.get(0.0) for _ in range(3)]
    assert [None if s is None else s.t for s in got] == [2, 3, 4]
    assert q.get(0.0) is None
    q.close()
    assert q.get(1.0) is None                    # closed: no wait


def test_a_failing_step_stops_the_thread_with_the_reason() -> None:
    class Broken:
        t, steps = 0.0, 0

        def step(self) -> None:
            raise RuntimeError("pybullet lost its world")

    loop = LiveLoop(Broken(), threading.Lock(), lambda s: None, [], 0.5, physics_hz=1000.0,  # type: ignore[arg-type]
                    joint_state_hz=100.0, distance_hz=100.0)
    loop.start()
    loop._thread.join(5.0)  # type: ignore[union-attr]
    assert not loop.alive()
    assert loop.error == "RuntimeError: pybullet lost its world"
