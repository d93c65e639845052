"""The bridge's reference log (sim_bridge.reflog): one row per physics step across chunks, the
cap, the events, the file read back; fed by a fake simulation and by the live loop's real
simulation (the reference logged is the one the controller followed at that step)."""

from __future__ import annotations

import threading
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from sim_bridge.control import minimum_jerk_points
from sim_bridge.live import LiveLoop
from sim_bridge.reflog import ReferenceLog, TrajectoryEvent, load_reference_log

JOINTS = ["a", "b"]


def event(t: float, accepted: bool = True) -> TrajectoryEvent:
    return TrajectoryEvent(t=t, wall_ns=7, stamp_ns=0, t_start=t, points=3, joints=["b"], first_positions=[0.5],
                           first_velocities=[], reference_velocity=[0.0, 0.1], accepted=accepted,
                           message="" if accepted else "ended in the past")


def test_rows_across_chunks_events_and_the_file(tmp_path: Path) -> None:
    log = ReferenceLog(JOINTS, 1000.0, chunk=3, wall_ns=lambda: 42)
    for k in range(8):
        v = np.array([k, -k], dtype=float)
        log.record(k * 1e-3, v, 2 * v, 3 * v, v + 0.5)
    log.event(event(0.002))
    log.event(event(0.005, accepted=False))
    log.meta["lag_events"] = 0
    assert len(log) == 8
    path = log.save(tmp_path / "sub" / "ref.npz")
    d = load_reference_log(path)
    assert d.joints == JOINTS and d.physics_hz == 1000.0 and len(d) == 8 and d.truncated == 0
    assert d.t.tolist() == pytest.approx([k * 1e-3 for k in range(8)])
    assert d.q_ref[:, 0].tolist() == list(range(8)) and d.dq_ref[:, 1].tolist() == [-2 * k for k in range(8)]
    assert d.ddq_ref[7].tolist() == [21.0, -21.0] and d.q[3].tolist() == [3.5, -2.5]
    assert d.wall_ns.dtype == np.int64 and set(d.wall_ns.tolist()) == {42}
    assert [e.accepted for e in d.events] == [True, False] and d.events[1].message == "ended in the past"
    assert d.events[0] == event(0.002) and d.meta == {"lag_events": 0}
    assert not list(tmp_path.glob("sub/*.tmp.npz"))


def test_cap_counts_the_steps_left_out() -> None:
    log = ReferenceLog(JOINTS, 1000.0, max_samples=5, chunk=2)
    z = np.zeros(2)
    for k in range(9):
        log.record(k * 1e-3, z, z, z, z)
    d = log.data()
    assert len(d) == 5 and d.truncated == 4 and d.t[-1] == pytest.approx(0.004)


def test_not_a_log_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "x.npz"
    np.savez(p, header=np.array('{"format": "other"}'))
    with pytest.raises(ValueError, match="not a reference log"):
        load_reference_log(p)


def test_record_step_from_a_fake_simulation() -> None:
    """The step's reference and the measured positions of the active joints only."""
    log = ReferenceLog(JOINTS, 1000.0)
    q_full = np.array([9.0, 1.0, 9.0, 2.0])
    ctrl = SimpleNamespace(last_reference=None)
    sim = SimpleNamespace(ctrl=ctrl, plant=SimpleNamespace(active_dofs=np.array([1, 3])))
    log.record_step(sim)                 # nothing followed yet: nothing logged
    assert len(log) == 0
    ctrl.last_reference = (0.25, np.array([1.1, 2.1]), np.array([0.3, 0.4]), np.array([5.0, 6.0]), q_full)
    log.record_step(sim)
    d = log.data()
    assert d.t.tolist() == [0.25] and d.q[0].tolist() == [1.0, 2.0]
    assert d.q_ref[0].tolist() == [1.1, 2.1] and d.dq_ref[0].tolist() == [0.3, 0.4] and d.ddq_ref[0].tolist() == [5, 6]


def test_live_loop_logs_every_physics_step_with_the_reference_followed(sim) -> None:
    """Every step of the live loop: t on the 1 ms grid, the reference equal to the controller's at
    that instant and the measured q the state the torques were computed from."""
    sim.reset("empty")
    pl = sim.plant
    ad = pl.active_dofs
    q0 = sim.q[ad].copy()
    traj = minimum_jerk_points(q0, q0 + 0.2, 0.5, 51)
    traj.joint_names = list(sim.cfg.active_joints)
    sim.ctrl.set_trajectory(traj, 0.0, 0.0)
    clock = [1_000_000_000]
    loop = LiveLoop(sim, threading.Lock(), lambda s: None, [], 0.5, physics_hz=sim.cfg.physics_hz,
                    joint_state_hz=100.0, distance_hz=100.0, clock_ns=lambda: clock[0], wall_ns=lambda: clock[0])
    loop.restart_clock()
    log = ReferenceLog(list(sim.cfg.active_joints), sim.cfg.physics_hz)
    loop.on_step = log.record_step
    measured = []
    for _ in range(40):
        measured.append(sim.q[ad].copy())
        clock[0] += 1_000_000
        loop.run_due()
    d = log.data()
    assert len(d) == sim.steps == 40
    assert np.allclose(np.diff(d.t), 1e-3, atol=1e-12) and d.t[0] == 0.0
    for k in (0, 17, 39):
        q, dq, ddq = sim.ctrl.reference(float(d.t[k]))
        assert np.array_equal(d.q_ref[k], q) and np.array_equal(d.dq_ref[k], dq) and np.array_equal(d.ddq_ref[k], ddq)
        assert np.array_equal(d.q[k], measured[k])
    assert float(np.abs(d.dq_ref).max()) > 0.05   # the minimum-jerk move is under way
