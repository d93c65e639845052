"""End to end over real DDS: the cdmp node binary and an rclpy client on a private domain id."""
from __future__ import annotations

import math
import signal
import subprocess
import time

import pytest

from sim_bridge.testing import REPO, new_domain_id, ros_env_for, wait_for

from node_helpers import (
    HOME,
    JOINTS,
    LOWER,
    UPPER,
    check_trajectory,
    connect,
    node_config,
    ready_client,
    seconds,
    start_node,
)

cdmp_client = pytest.importorskip("sim_bridge.client", reason="rclpy missing: source launch_scripts/env.sh")


@pytest.fixture
def client(domain_id):
    c = cdmp_client.CdmpClient(domain_id=domain_id, name="test_client")
    try:
        yield c
    finally:
        c.close()


def test_joint_goal_gives_bounded_trajectory(processes, cdmp_bin, tmp_path, client):
    node = start_node(processes, cdmp_bin, tmp_path)
    ready_client(client, node)
    n0 = len(client.trajectories)
    goal = [0.2, 0.1, -0.3, -1.0, 1.0, 0.4, 1.2]
    st = client.wait_status(client.publish_goal(JOINTS, goal), timeout=5.0)
    assert st is not None and st.accepted, st
    assert st.level == 0 and st.values["points"] == "201"
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    final = check_trajectory(client.trajectories[-1][1])
    assert final == pytest.approx(goal, abs=2e-3)  # the DMP's tail at t = tau
    traj = client.trajectories[-1][1]
    assert traj.points[0].positions == pytest.approx(HOME, abs=1e-9)
    assert seconds(traj.points[-1].time_from_start) == pytest.approx(2.0)
    assert node.alive()


def test_partial_goal_holds_other_joints(processes, cdmp_bin, tmp_path, client):
    node = start_node(processes, cdmp_bin, tmp_path)
    ready_client(client, node)
    n0 = len(client.trajectories)
    st = client.wait_status(client.publish_goal(["l_elbow"], [1.5]), timeout=5.0)
    assert st is not None and st.accepted, st
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    final = check_trajectory(client.trajectories[-1][1])
    assert final == pytest.approx(HOME[:6] + [1.5], abs=2e-3)


def test_limits_narrow_the_plan_and_reject_goals_outside(processes, cdmp_bin, tmp_path, client):
    node = start_node(processes, cdmp_bin, tmp_path)
    ready_client(client, node)
    st = client.wait_status(client.publish_limits(["l_elbow"], [0.5], [1.3]), timeout=5.0)
    assert st is not None and st.accepted, st
    st = client.wait_status(client.publish_goal(["l_elbow"], [1.5]), timeout=5.0)
    assert st is not None and not st.accepted
    assert "position[0] (l_elbow) = 1.5 is not strictly inside the active limits [0.5, 1.3]" in st.message
    n0 = len(client.trajectories)
    st = client.wait_status(client.publish_goal(["l_elbow"], [1.29]), timeout=5.0)
    assert st is not None and st.accepted, st
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    lower, upper = list(LOWER), list(UPPER)
    lower[6], upper[6] = 0.5, 1.3
    check_trajectory(client.trajectories[-1][1], lower, upper)


def test_1khz_plan(processes, cdmp_bin, tmp_path, client):
    node = start_node(processes, cdmp_bin, tmp_path, dt_s=0.001)
    ready_client(client, node)
    n0 = len(client.trajectories)
    st = client.wait_status(client.publish_goal(["l_shoulder_pitch"], [-1.2]), timeout=5.0)
    assert st is not None and st.accepted and st.values["points"] == "2001", st
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    check_trajectory(client.trajectories[-1][1])


def test_goal_before_joint_states_is_rejected(processes, cdmp_bin, tmp_path, client):
    node = start_node(processes, cdmp_bin, tmp_path)
    connect(client, node)
    st = client.wait_status(client.publish_goal(["l_elbow"], [1.0]), timeout=5.0)
    assert st is not None and not st.accepted
    assert "no valid /joint_states received yet" in st.message


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_cleanly(processes, cdmp_bin, tmp_path, client, sig):
    node = start_node(processes, cdmp_bin, tmp_path)
    connect(client, node)
    # a generous deadline: on loaded cores the stop (spinner, participant) takes seconds
    assert node.stop(sig, timeout=20.0) == 0, node.output()
    out = node.output()
    assert "cdmp node stopping" in out and "ERROR" not in out, out
    # the node's participant dispose reached the client: it leaves the graph at once, not at lease
    # expiry (many cycles: tests/test_clean_stop.py)
    wait_for(lambda: ("cdmp", "/cdmp") not in client.node.get_node_names_and_namespaces(), 10.0,
             "the node to leave the client's graph")


def test_domain_id_is_honoured(processes, cdmp_bin, tmp_path, domain_id):
    node = start_node(processes, cdmp_bin, tmp_path)
    other = cdmp_client.CdmpClient(domain_id=(domain_id + 1 - 100) % 120 + 100, name="other_domain")
    try:
        assert not other.wait_connected(timeout=3.0)
    finally:
        other.close()
    wait_for(lambda: "ROS_DOMAIN_ID " + str(domain_id) in node.output(), 5.0, "the node's start line")


@pytest.mark.parametrize("override, expected", [
    ({"dt_s": "-0.01"}, "plan.dt_s = -0.01 must be finite and > 0"),
    ({"joints": "upper = [1.2217, 0.5236, 0.8727, 0.1745, 2.8065, 1.3963, 0.1]"}, "DoF 6"),
    ({"joints": 'names = ["torso_pitch", "l_elbow"]'}, "differ from robot.active_joints"),
    ({"mode": '"fast"'}, "unknown variant `fast`"),
    ({"goal_policy": '{ kind = "pull_inside", margin = 1.5 }'}, "margin = 1.5"),
])
def test_bad_config_fails_with_clear_error(cdmp_bin, tmp_path, override, expected):
    cfg = node_config(tmp_path, **override)
    r = subprocess.run([cdmp_bin, "node", "--config", cfg], capture_output=True, text=True, timeout=20,
                       env=ros_env_for(new_domain_id()), cwd=REPO)
    assert r.returncode != 0
    assert expected in r.stderr, r.stderr


def test_bad_domain_id_fails_with_clear_error(cdmp_bin):
    env = ros_env_for(0)
    env["ROS_DOMAIN_ID"] = "banana"
    r = subprocess.run([cdmp_bin, "node", "--config", REPO / "config" / "node.toml"], capture_output=True,
                       text=True, timeout=20, env=env, cwd=REPO)
    assert r.returncode != 0 and "ROS_DOMAIN_ID = 'banana'" in r.stderr, r.stderr


def test_online_mode_streams_bounded_segments(processes, cdmp_bin, tmp_path, client):
    node = start_node(processes, cdmp_bin, tmp_path, mode='"online"')
    ready_client(client, node)
    n0 = len(client.trajectories)
    goal = [0.1, 0.0, 0.2, -0.9, 0.9, 0.3, 1.1]
    stamp = client.publish_goal(JOINTS, goal)
    wait_for(lambda: any(s.values.get("online") == "finished" and s.values.get("stamp") == cdmp_client.stamp_text(stamp)
                         for s in client.statuses), 10.0, "the online motion to finish")
    segs = [t for _, t in client.trajectories[n0:]]
    assert len(segs) >= 40, len(segs)  # 2 s in segments every 20 ms (fewer if the machine is busy)
    for t in segs:
        for p in t.points:
            assert all(lo <= q <= hi for q, lo, hi in zip(p.positions, LOWER, UPPER))
            assert all(map(math.isfinite, list(p.positions) + list(p.velocities) + list(p.accelerations)))
    final = check_trajectory(segs[-1])
    assert final == pytest.approx(goal, abs=2e-3)


def test_link_distances_stale_switch_coupling_off(processes, cdmp_bin, tmp_path, client):
    from cdmp_msgs.msg import LinkDistance
    node = start_node(processes, cdmp_bin, tmp_path, mode='"online"')
    connect(client, node)
    ld = LinkDistance(link_name="l_upper_arm", obstacle_id="board/1", distance=0.05)
    ld.normal.z = 1.0
    sent: list[float] = []

    def coupling_on() -> bool:
        # a stream of samples, as a bridge sends them (best effort: the first ones after matching
        # can be dropped before the node's reader knows this writer)
        if any(s.input == "/cdmp/link_distances" and s.values.get("coupling") == "on" for s in client.statuses):
            return True
        sent.append(time.monotonic())
        client.publish_link_distances([ld])
        return False

    wait_for(coupling_on, 5.0, "coupling on", interval=0.05)
    t_last = sent[-1]
    st = wait_for(lambda: next((s for s in client.statuses if s.values.get("coupling") == "off"), None),
                  5.0, "coupling off once the distances are stale")
    assert "older than inputs.link_distance_timeout_s = 0.2 s: link coupling off" in st.message
    # off only once the last sample is older than the timeout
    assert st.received - t_last >= 0.2


def test_goal_point_solved_inside_the_limits(processes, cdmp_bin, tmp_path, client):
    """The paper's reaching goal (Fig. 4a): IK inside the limits, then a bounded plan."""
    node = start_node(processes, cdmp_bin, tmp_path)
    ready_client(client, node)
    n0 = len(client.trajectories)
    st = client.wait_status(client.publish_goal_point(0.350, 0.091, 0.853), timeout=10.0)
    assert st is not None and st.accepted, st
    assert st.input == "/cdmp/goal_point" and "IK for (0.35, 0.091, 0.853)" in st.message
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    final = check_trajectory(client.trajectories[-1][1])
    assert all(lo < q < hi for q, lo, hi in zip(final, LOWER, UPPER))
    st = client.wait_status(client.publish_goal_point(3.0, 0.0, 0.8), timeout=10.0)
    assert st is not None and not st.accepted
    assert "point (3, 0, 0.8) has no joint solution" in st.message, st.message


def quaternion_z_to(n):
    """(x, y, z, w) of the rotation taking +z onto the unit vector n."""
    ax = (-n[1], n[0], 0.0)  # z x n
    s = math.sqrt(ax[0] ** 2 + ax[1] ** 2)
    angle = math.atan2(s, n[2])
    if s < 1e-12:
        return (0.0, 0.0, 0.0, 1.0) if n[2] > 0 else (1.0, 0.0, 0.0, 0.0)
    k = math.sin(angle / 2) / s
    return (ax[0] * k, ax[1] * k, 0.0, math.cos(angle / 2))


def test_plan_mode_link_coupling_with_a_board(processes, cdmp_bin, tmp_path, client):
    """The board of the reaching experiment (placed by `cdmp reach-model` where the uncoupled
    upper arm ends 1.37 cm inside it) as a /cdmp/obstacles cube: the node's plan is coupled
    (link_coupling = on) and ends elsewhere than the uncoupled one, inside the limits."""
    import json
    subprocess.run([cdmp_bin, "reach-model", "--out", tmp_path / "rm"], check=True, capture_output=True,
                   timeout=60, cwd=REPO)
    board = json.loads((tmp_path / "rm" / "summary.json").read_text())
    node = start_node(processes, cdmp_bin, tmp_path)
    ready_client(client, node)

    def plan_point():
        n0 = len(client.trajectories)
        st = client.wait_status(client.publish_goal_point(0.350, 0.091, 0.853), timeout=10.0)
        assert st is not None and st.accepted, st
        wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
        return st, check_trajectory(client.trajectories[-1][1])

    st, free = plan_point()
    assert st.values["link_coupling"] == "off"
    ee = json.loads(st.values["ee_final"])
    assert math.dist(ee, [0.350, 0.091, 0.853]) < 2e-3, ee  # the DMP's tail at t = tau
    mk = cdmp_client.marker("board", 1, "cube", board["board_centre_m"], [2 * h for h in board["board_half_extents_m"]])
    q = quaternion_z_to(board["board_normal"])
    mk.pose.orientation.x, mk.pose.orientation.y, mk.pose.orientation.z, mk.pose.orientation.w = q
    st = client.wait_status(client.publish_markers([mk]), timeout=5.0)
    assert st is not None and st.accepted and st.level == 0, st
    st, coupled = plan_point()
    assert st.values["link_coupling"] == "on"
    ee = json.loads(st.values["ee_final"])
    d_min, d_end = float(st.values["link_distance_min_m"]), float(st.values["link_distance_final_m"])
    print(f"coupled: ee_final {ee}, link distance min {d_min} m, final {d_end} m")
    # the uncoupled final posture penetrates the board by 1.37 cm (reach-model); coupled it does not
    assert d_end > 0.0 and d_min > -0.005, (d_min, d_end)
    assert math.dist(ee, [0.350, 0.091, 0.853]) < 0.02, ee
    diff = max(abs(a - b) for a, b in zip(free, coupled))
    print(f"final joints: free {free}, coupled {coupled}, max diff {diff}")
    assert diff > 1e-3, (free, coupled)


@pytest.mark.parametrize("planner", ["cdmp_cached", "min_jerk"])
def test_other_planners(processes, cdmp_bin, tmp_path, client, planner):
    node = start_node(processes, cdmp_bin, tmp_path, planner=f'"{planner}"')
    ready_client(client, node)
    n0 = len(client.trajectories)
    goal = [0.2, 0.1, -0.3, -1.0, 1.0, 0.4, 1.2]
    st = client.wait_status(client.publish_goal(JOINTS, goal), timeout=5.0)
    assert st is not None and st.accepted and planner in st.message, st
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    assert check_trajectory(client.trajectories[-1][1]) == pytest.approx(goal, abs=3e-3)
