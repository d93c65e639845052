"""Two controllers driving disjoint joint sets of one robot (in process, no ROS): the iCub of
config/robots/icub_two_arms.toml, a left-arm trajectory, the right arm's 0.2 s later. The right's
arrival does not disturb the left arm's motion (per-joint reference, control.Controller)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim_bridge.config import load_robot
from sim_bridge.control import minimum_jerk, minimum_jerk_points

ROOT = Path(__file__).resolve().parents[2]
LEFT = ["l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow"]
RIGHT = ["r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow"]
DELTA_L = np.array([-0.3, 0.25, 0.2, 0.3])
DELTA_R = np.array([-0.4, 0.3, 0.3, 0.25])


@pytest.fixture(scope="module")
def sim2():
    from sim_bridge.rollout import Simulation

    s = Simulation(load_robot(ROOT / "config" / "robots" / "icub_two_arms.toml"))
    yield s
    s.close()


def test_arm_configs_share_the_two_arm_robot() -> None:
    two = load_robot(ROOT / "config" / "robots" / "icub_two_arms.toml")
    left = load_robot(ROOT / "config" / "robots" / "icub_left_arm.toml")
    right = load_robot(ROOT / "config" / "robots" / "icub_right_arm.toml")
    assert list(two.active_joints) == LEFT + RIGHT
    assert list(left.active_joints) == LEFT and list(right.active_joints) == RIGHT
    assert left.end_effector == "l_hand_dh_frame" and right.end_effector == "r_hand_dh_frame"
    assert set(left.monitored_links) | set(right.monitored_links) == set(two.monitored_links)
    for c in (left, right):
        assert c.urdf == two.urdf and c.base_position == two.base_position and c.base_yaw == two.base_yaw
        assert c.home == two.home and c.limits == {j: two.limits[j] for j in c.active_joints}


def _run(sim, with_right: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, left-arm q, right-arm q) of 2.2 s: left from t = 0, right from t = 0.2 s."""
    pl = sim.plant
    sim.reset("empty")
    q0 = pl.home[pl.active_dofs]
    left = minimum_jerk_points(q0[:4], q0[:4] + DELTA_L, 1.5, 31)
    left.joint_names = LEFT
    right = minimum_jerk_points(q0[4:], q0[4:] + DELTA_R, 1.5, 31)
    right.joint_names = RIGHT
    sim.ctrl.set_trajectory(left, 0.0, 0.0)
    ts, ql, qr = [], [], []
    for k in range(2200):
        if with_right and k == 200:
            sim.ctrl.set_trajectory(right, sim.t, sim.t)
        sim.step()
        ts.append(sim.t)
        ql.append(sim.q[pl.active_dofs[:4]])
        qr.append(sim.q[pl.active_dofs[4:]])
    return np.array(ts), np.array(ql), np.array(qr)


def test_the_right_arms_trajectory_does_not_disturb_the_left_arm(sim2) -> None:
    q0 = sim2.plant.home[sim2.plant.active_dofs]
    t, left_alone, right_still = _run(sim2, with_right=False)
    _, left, right = _run(sim2, with_right=True)
    dev = float(np.abs(left - left_alone).max())
    print(f"two arms in process: left arm deviation from alone {dev:.2e} rad")
    assert dev < 1e-3, dev
    # measured: ~1e-6 (computed torque compensates the coupling through the locked torso)
    assert dev < 1e-4, dev
    ref_l = np.array([minimum_jerk(q0[:4], q0[:4] + DELTA_L, 1.5, x)[0] for x in t])
    ref_r = np.array([minimum_jerk(q0[4:], q0[4:] + DELTA_R, 1.5, x - 0.2)[0] for x in t])
    assert float(np.abs(left - ref_l).max()) < 1e-3
    assert float(np.abs(right - ref_r).max()) < 1e-3
    np.testing.assert_allclose(left[-1], q0[:4] + DELTA_L, atol=1e-3)
    np.testing.assert_allclose(right[-1], q0[4:] + DELTA_R, atol=1e-3)
    np.testing.assert_allclose(right_still, np.tile(q0[4:], (len(t), 1)), atol=1e-3)   # alone: right holds
    # the torso (locked) stays at home
    pl = sim2.plant
    torso = [pl.dof_of[j] for j in ("torso_pitch", "torso_roll", "torso_yaw")]
    np.testing.assert_allclose(sim2.q[torso], pl.home[torso], atol=1e-3)
