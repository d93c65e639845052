"""Interpolation, validation and computed-torque tracking (Eq. 2)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from sim_bridge.control import Reference, TrajectoryError, minimum_jerk, minimum_jerk_points, validate_trajectory

J = ["a", "b"]


def test_quintic_reproduces_points_and_derivatives() -> None:
    t = np.array([0.0, 0.4, 1.0])
    P = np.array([[0.0, 1.0], [0.5, 0.0], [1.0, 2.0]])
    V = np.array([[0.0, 0.0], [1.0, -1.0], [0.0, 0.0]])
    A = np.array([[0.0, 0.0], [2.0, 3.0], [0.0, 0.0]])
    r = Reference(t, P, V, A)
    for k in range(3):
        for eps in (-1e-9, 1e-9):
            tk = min(max(t[k] + eps, 0), 1.0)
            q, dq, ddq = r.sample(tk)
            np.testing.assert_allclose(q, P[k], atol=1e-6)
            if 0 < k < 2:
                np.testing.assert_allclose(dq, V[k], atol=1e-6)
                np.testing.assert_allclose(ddq, A[k], atol=1e-5)


def test_the_span_is_closed_a_trajectory_in_motion_starts_and_ends_in_motion() -> None:
    """At its first and last instants a trajectory gives its points' velocities and accelerations
    (not a hold at rest: that put a 1 ms dip to zero velocity at the start of every segment)."""
    t = np.array([0.0, 0.1, 0.2])
    P = np.array([[0.0], [0.1], [0.2]])
    V = np.array([[1.0], [1.0], [1.0]])
    A = np.zeros((3, 1))
    for r in (Reference(t, P, V, A), Reference(t, P, V, None)):
        q, dq, _ = r.sample(0.0)
        assert q[0] == 0.0 and dq[0] == pytest.approx(1.0)
        q, dq, _ = r.sample(0.2)
        assert q[0] == pytest.approx(0.2) and dq[0] == pytest.approx(1.0)
        q, dq, _ = r.sample(0.2 + 1e-9)       # past the end: held at rest
        assert q[0] == 0.2 and dq[0] == 0.0
        q, dq, _ = r.sample(-1e-9)            # before the start: at rest
        assert q[0] == 0.0 and dq[0] == 0.0


def test_preempting_in_motion_keeps_the_velocity_at_the_switch(sim) -> None:
    """A trajectory due now whose point 0 carries the current reference velocity, and one starting
    later (blended from the current reference state): the reference velocity does not step."""
    pl = sim.plant
    sim.reset("empty")
    qa0 = pl.home[pl.active_dofs]
    names = list(sim.cfg.active_joints)
    tr = minimum_jerk_points(qa0, qa0 + 0.3, 1.0, 101)
    tr.joint_names = names
    sim.ctrl.set_trajectory(tr, 0.0, 0.0)
    q, dq, ddq = sim.ctrl.reference(0.5)
    assert float(np.abs(dq).min()) > 0.1
    from sim_bridge.control import JointTrajectoryData
    ts = np.array([0.0, 0.01, 0.02])
    due = JointTrajectoryData(names, ts, np.vstack([q, q + 0.01 * dq, q + 0.02 * dq]), np.vstack([dq] * 3),
                              np.zeros((3, len(q))))
    sim.ctrl.set_trajectory(due, 0.5, 0.5)
    np.testing.assert_allclose(sim.ctrl.reference(0.5)[1], dq, atol=1e-12)
    q2, dq2, _ = sim.ctrl.reference(0.51)
    later = JointTrajectoryData(names, ts + 0.005, np.vstack([q2 + 0.01 * dq2] * 3) + ts[:, None] * dq2,
                                np.vstack([dq2] * 3), np.zeros((3, len(q))))
    sim.ctrl.set_trajectory(later, 0.51, 0.51)
    np.testing.assert_allclose(sim.ctrl.reference(0.51)[1], dq2, atol=1e-12)


def test_quintic_is_exact_on_minimum_jerk() -> None:
    q0, q1 = np.array([0.1, -0.2]), np.array([0.6, 0.4])
    tr = minimum_jerk_points(q0, q1, 2.0, 5)
    r = Reference(tr.times, tr.positions, tr.velocities, tr.accelerations)
    for t in np.linspace(0, 2, 37):
        for a, b in zip(r.sample(t), minimum_jerk(q0, q1, 2.0, t)):
            np.testing.assert_allclose(a, b, atol=1e-12)


def test_linear_and_cubic() -> None:
    t = np.array([0.0, 1.0])
    P = np.array([[0.0], [2.0]])
    q, dq, _ = Reference(t, P, None, None).sample(0.25)
    assert q[0] == pytest.approx(0.5) and dq[0] == pytest.approx(2.0)
    q, dq, _ = Reference(t, P, np.zeros((2, 1)), None).sample(0.5)
    assert q[0] == pytest.approx(1.0) and dq[0] == pytest.approx(3.0)
    q, dq, ddq = Reference(t, P, None, None).sample(5.0)   # held after the end
    assert q[0] == 2.0 and dq[0] == 0.0 and ddq[0] == 0.0


@pytest.mark.parametrize("kwargs, msg", [
    (dict(names=[]), "joint_names is empty"),
    (dict(names=["a", "x"]), "unknown joint(s) ['x']"),
    (dict(names=["a", "a"]), "duplicates"),
    (dict(positions=[]), "points is empty"),
    (dict(times=[0.0, 0.0]), "points[1].time_from_start = 0.0 s is not greater than"),
    (dict(times=[0.5, 0.2]), "points[1].time_from_start = 0.2 s"),
    (dict(times=[0.0, math.nan]), "points[1].time_from_start = nan"),
    (dict(positions=[[0.0, 0.0], [0.0]]), "points[1].positions has 1 values for 2 joint_names"),
    (dict(positions=[[0.0, math.nan], [0.0, 0.0]]), "points[0].positions[1] (b) = nan is not finite"),
    (dict(velocities=[[0.0, 0.0], []]), "points[1].velocities has 0 values"),
    (dict(velocities=[[0.0, math.inf], [0.0, 0.0]]), "points[0].velocities[1] (b) = inf"),
    (dict(accelerations=[[0.0, 0.0], [0.0, 0.0]], velocities=None), "accelerations given without velocities"),
])
def test_validation_names_the_culprit(kwargs, msg) -> None:
    args: dict[str, Any] = dict(names=J, times=[0.0, 1.0], positions=[[0.0, 0.0], [1.0, 1.0]], velocities=None,
                accelerations=None, known_joints=J + ["c"])
    args.update(kwargs)
    with pytest.raises(TrajectoryError) as e:
        validate_trajectory(**args)
    assert msg in str(e.value)


def test_computed_torque_tracks_minimum_jerk(sim) -> None:
    """7 joints, 30 deg each, 2 s minimum jerk at 1 kHz: max error < 1e-3 rad (measured ~4e-5)."""
    pl = sim.plant
    sim.reset("empty")
    qa0 = pl.home[pl.active_dofs]
    qa1 = qa0 + np.radians(30) * np.array([1, -1, 1, -1, 1, 1, 1])
    qa1 = np.clip(qa1, pl.cdmp_lower + 0.05, pl.cdmp_upper - 0.05)
    tr = minimum_jerk_points(qa0, qa1, 2.0, 101)
    tr.joint_names = list(sim.cfg.active_joints)
    sim.ctrl.set_trajectory(tr, 0.0, 0.0)
    worst = 0.0
    locked = np.setdiff1d(np.arange(pl.dof), pl.active_dofs)
    worst_locked = 0.0
    for _ in range(2300):
        sim.step()
        ref = minimum_jerk(qa0, qa1, 2.0, sim.t)[0]
        worst = max(worst, float(np.abs(sim.q[pl.active_dofs] - ref).max()))
        worst_locked = max(worst_locked, float(np.abs(sim.q[locked] - pl.home[locked]).max()))
    assert worst < 1e-3, worst
    assert worst_locked < 1e-3, worst_locked


def test_preemption_starts_from_current_reference(sim) -> None:
    pl = sim.plant
    sim.reset("empty")
    qa0 = pl.home[pl.active_dofs]
    tr = minimum_jerk_points(qa0, qa0 + 0.3, 1.0, 11)
    tr.joint_names = list(sim.cfg.active_joints)
    sim.ctrl.set_trajectory(tr, 0.0, 0.0)
    mid = sim.ctrl.reference(0.5)
    # new goal at t = 0.5 s, positions only, 1 s later
    from sim_bridge.control import JointTrajectoryData
    new = JointTrajectoryData(list(sim.cfg.active_joints), np.array([1.0]), np.array([qa0 - 0.1]))
    sim.ctrl.set_trajectory(new, 0.5, 0.5)
    q, dq, _ = sim.ctrl.reference(0.5)
    np.testing.assert_allclose(q, mid[0], atol=1e-12)   # continuous in position
    np.testing.assert_allclose(sim.ctrl.reference(1.5)[0], qa0 - 0.1, atol=1e-12)
    np.testing.assert_allclose(sim.ctrl.reference(3.0)[0], qa0 - 0.1, atol=1e-12)


def test_inverse_dynamics_equals_mass_matrix_form(sim) -> None:
    """Eq. 2 as computed (one RNEA pass at acceleration a) == M(q) a + h(q, dq)."""
    pl = sim.plant
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = pl.home + rng.normal(0, 0.2, pl.dof)
        dq, a = rng.normal(0, 1.0, pl.dof), rng.normal(0, 5.0, pl.dof)
        np.testing.assert_allclose(pl.inverse_dynamics(q, dq, a), pl.mass_matrix(q) @ a + pl.bias(q, dq),
                                   rtol=1e-9, atol=1e-9)


def test_future_start_moves_smoothly_and_past_points_are_dropped(sim) -> None:
    from sim_bridge.control import JointTrajectoryData

    pl = sim.plant
    sim.reset("empty")
    q0 = pl.home[pl.active_dofs]
    names = list(sim.cfg.active_joints)
    tr = JointTrajectoryData(names, np.array([0.0, 1.0]), np.array([q0 + 0.1, q0 + 0.2]))
    # starts 0.5 s in the future: from the current state to point 0 at t = 0.5 s, no jump now
    sim.ctrl.set_trajectory(tr, 0.5, 0.0)
    np.testing.assert_allclose(sim.ctrl.reference(0.0)[0], q0, atol=1e-12)
    np.testing.assert_allclose(sim.ctrl.reference(0.5)[0], q0 + 0.1, atol=1e-12)
    np.testing.assert_allclose(sim.ctrl.reference(1.5)[0], q0 + 0.2, atol=1e-12)
    # started 0.5 s ago: point 0 is past, the trajectory is sampled at the present between its
    # own points (linear without velocities: half way), whatever the reference was before
    sim.ctrl.hold_at(q0 - 0.3)
    sim.ctrl.set_trajectory(tr, 0.0, 0.5)
    np.testing.assert_allclose(sim.ctrl.reference(0.5)[0], q0 + 0.15, atol=1e-12)
    np.testing.assert_allclose(sim.ctrl.reference(0.75)[0], q0 + 0.175, atol=1e-12)
    np.testing.assert_allclose(sim.ctrl.reference(1.0)[0], q0 + 0.2, atol=1e-12)
    # entirely in the past: refused, the current reference stays
    from sim_bridge.control import TrajectoryError

    sim.ctrl.hold_at(q0 - 0.1)
    with pytest.raises(TrajectoryError, match="ended 4.000 s ago"):
        sim.ctrl.set_trajectory(tr, 0.0, 5.0)
    np.testing.assert_allclose(sim.ctrl.reference(5.0)[0], q0 - 0.1, atol=1e-12)


def test_a_trajectory_replaces_the_reference_of_the_joints_it_names_only(sim) -> None:
    """Per-joint reference (as one joint_trajectory_controller per joint set): a trajectory for
    joints 3-6 arriving while joints 0-2 move leaves joints 0-2 on their own trajectory, exactly;
    a later one for joint 0 alone takes over joint 0 from its current reference state, and 1-2
    go on; once over, every joint holds its last point."""
    from sim_bridge.control import JointTrajectoryData

    pl = sim.plant
    sim.reset("empty")
    names = list(sim.cfg.active_joints)
    q0 = pl.home[pl.active_dofs]
    a = minimum_jerk_points(q0[:3], q0[:3] + 0.2, 1.5, 31)
    a.joint_names = names[:3]
    b = minimum_jerk_points(q0[3:], q0[3:] - 0.1, 1.5, 31)
    b.joint_names = names[3:]
    ctrl = sim.ctrl
    ctrl.set_trajectory(a, 0.0, 0.0)
    alone = [ctrl.reference(t) for t in (0.1, 0.3, 0.8, 1.4, 2.0)]
    ctrl.set_trajectory(b, 0.2, 0.2)
    for t, ref in zip((0.1, 0.3, 0.8, 1.4, 2.0), alone):
        q, dq, ddq = ctrl.reference(t)
        if t >= 0.2:
            np.testing.assert_array_equal(q[:3], ref[0][:3])        # bit for bit
            np.testing.assert_array_equal(dq[:3], ref[1][:3])
            np.testing.assert_array_equal(ddq[:3], ref[2][:3])
    for t in (0.3, 0.8, 1.4):
        np.testing.assert_allclose(ctrl.reference(t)[0][3:], minimum_jerk(q0[3:], q0[3:] - 0.1, 1.5, t - 0.2)[0],
                                   atol=1e-12)
    # joint 0 alone, positions only, 0.5 s from t = 0.6: starts at joint 0's reference then
    mid = ctrl.reference(0.6)
    c = JointTrajectoryData([names[0]], np.array([0.5]), np.array([[q0[0] - 0.05]]))
    ctrl.set_trajectory(c, 0.6, 0.6)
    q, _, _ = ctrl.reference(0.6)
    np.testing.assert_allclose(q, mid[0], atol=1e-12)
    np.testing.assert_allclose(ctrl.reference(1.1)[0][0], q0[0] - 0.05, atol=1e-12)
    np.testing.assert_array_equal(ctrl.reference(0.8)[0][1:3], alone[2][0][1:3])   # joints 1-2 go on
    assert not ctrl.finished(1.6) and ctrl.finished(1.7)
    q_end = ctrl.reference(5.0)[0]
    np.testing.assert_allclose(q_end, np.concatenate([[q0[0] - 0.05], q0[1:3] + 0.2, q0[3:] - 0.1]), atol=1e-12)
    # a trajectory for all joints after everything is over: one segment again
    d = JointTrajectoryData(names, np.array([1.0]), np.array([q0]))
    ctrl.set_trajectory(d, 5.0, 5.0)
    assert len(ctrl.segments) == 1
    np.testing.assert_allclose(ctrl.reference(5.0)[0], q_end, atol=1e-12)


def test_a_refused_trajectory_changes_no_joint(sim) -> None:
    from sim_bridge.control import JointTrajectoryData, TrajectoryError

    pl = sim.plant
    sim.reset("empty")
    names = list(sim.cfg.active_joints)
    q0 = pl.home[pl.active_dofs]
    a = minimum_jerk_points(q0[:3], q0[:3] + 0.2, 1.5, 31)
    a.joint_names = names[:3]
    sim.ctrl.set_trajectory(a, 0.0, 0.0)
    before = [sim.ctrl.reference(t)[0] for t in (0.5, 1.0, 2.0)]
    old = JointTrajectoryData(names[:4], np.array([0.0, 0.1]), np.tile(q0[:4] + 0.3, (2, 1)))
    with pytest.raises(TrajectoryError, match="ended"):
        sim.ctrl.set_trajectory(old, 0.0, 0.5)
    for t, q in zip((0.5, 1.0, 2.0), before):
        np.testing.assert_array_equal(sim.ctrl.reference(t)[0], q)
