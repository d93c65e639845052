"""execute_rollout: arrays, outcomes, limit violations, the scenes of the paper."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.control import minimum_jerk_points
from sim_bridge.rollout import execute_rollout


def _traj(sim, q0, q1, T=1.5, n=31):
    tr = minimum_jerk_points(np.asarray(q0), np.asarray(q1), T, n)
    tr.joint_names = list(sim.cfg.active_joints)
    return tr


def test_ball_drop_rollout_into_the_cup(sim) -> None:
    pl = sim.plant
    qs = sim.start_posture("ball_drop")
    cup = sim.scenes["ball_drop"].cup.position
    qc, err = pl.ik((cup[0], cup[1], cup[2] + 0.075), qs)
    assert err < 1e-4
    r = execute_rollout(sim, "ball_drop", _traj(sim, qs[pl.active_dofs], qc[pl.active_dofs]),
                        settle_time=0.8, sample_stride=10)
    assert r.success, r.message
    n = len(r.torque_sq)
    assert n == 1500 // 10 + 80 + 1 == len(r.qdd_sq) == len(r.ee_path) == r.positions.shape[0]
    assert r.positions.shape[1] == 7 and r.dt == pytest.approx(0.01)
    np.testing.assert_allclose(r.ee_path[0], sim.scenes["ball_drop"].start_ee, atol=1e-3)
    assert r.task_success, r.ball_final
    assert r.tracking_rmse < 1e-3
    assert r.limit_violations == 0
    assert np.all(np.isfinite(r.torque_sq)) and r.torque_sq.min() > 0
    assert r.min_link_distance > 0     # the hand stays clear of the board


def test_ball_drop_rollout_missing_the_cup(sim) -> None:
    pl = sim.plant
    qs = sim.start_posture("ball_drop")
    cup = sim.scenes["ball_drop"].cup.position
    qc, _ = pl.ik((cup[0], cup[1] + 0.07, cup[2] + 0.075), qs)
    r = execute_rollout(sim, "ball_drop", _traj(sim, qs[pl.active_dofs], qc[pl.active_dofs]),
                        settle_time=0.8, sample_stride=50)
    assert r.success and not r.task_success


def test_reaching_penetrates_the_board_without_coupling(sim, scenes) -> None:
    pl = sim.plant
    goal = scenes["reaching"].extra["goal"]
    qg = np.array([goal[j] for j in sim.cfg.active_joints])
    r = execute_rollout(sim, "reaching", _traj(sim, pl.home[pl.active_dofs], qg, T=2.0), sample_stride=100)
    assert r.success
    np.testing.assert_allclose(r.ee_path[-1], scenes["reaching"].goal_ee, atol=2e-3)
    assert r.min_link_distance == pytest.approx(-0.0137, abs=1.5e-3)
    assert not r.task_success


def test_limit_violations_are_measured_not_clipped(sim) -> None:
    """A reference 0.2 rad beyond the elbow's CDMP upper limit (inside the widened stop)."""
    pl = sim.plant
    q0 = pl.home[pl.active_dofs]
    q1 = q0.copy()
    k = sim.cfg.active_joints.index("l_elbow")
    q1[k] = pl.cdmp_upper[k] + 0.2
    r = execute_rollout(sim, "empty", _traj(sim, q0, q1, T=1.0), settle_time=0.2, sample_stride=20)
    assert r.success
    assert r.limit_violations > 100
    assert r.max_limit_violation == pytest.approx(0.2, abs=5e-3)
    assert r.positions[-1, k] == pytest.approx(q1[k], abs=5e-3)


def test_rollout_rejects_unknown_scene_and_bad_settle(sim) -> None:
    pl = sim.plant
    q0 = pl.home[pl.active_dofs]
    tr = _traj(sim, q0, q0, T=0.1, n=3)
    r = execute_rollout(sim, "kitchen", tr)
    assert not r.success and "kitchen" in r.message
    r = execute_rollout(sim, "empty", tr, settle_time=-1.0)
    assert not r.success and "settle_time" in r.message
