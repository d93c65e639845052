"""End to end with the simulator: the cdmp node and the sim bridge over real DDS.

Node and bridge on one private domain id: the node plans from the bridge's /joint_states, the
bridge tracks the node's /cdmp/trajectory under computed-torque control, and the measured state
arrives at the goal, inside the limits all the way.
"""
from __future__ import annotations

import threading
from typing import Any

import pytest

from sim_bridge.testing import Processes, WaitTimeout, new_domain_id, ros_env_for, wait_for

from node_helpers import JOINTS, LOWER, UPPER, check_trajectory, connect, start_node

cdmp_client = pytest.importorskip("sim_bridge.client", reason="rclpy missing: source launch_scripts/env.sh")
testing = pytest.importorskip("sim_bridge.testing", reason="sim_bridge missing")
from sensor_msgs.msg import JointState  # noqa: E402


@pytest.fixture(scope="module")
def sim(tmp_path_factory, cdmp_bin):
    domain = new_domain_id()
    tmp = tmp_path_factory.mktemp("node_bridge")
    procs = Processes(tmp, ros_env_for(domain))
    bridge = testing.BridgeProcess(domain, scene="empty")
    client = None
    try:
        node = start_node(procs, cdmp_bin, tmp)
        client = cdmp_client.CdmpClient(domain_id=domain, name="node_bridge_client")
        measured: dict[str, Any] = {"q": None, "n": 0, "violations": 0}
        lock = threading.Lock()

        def on_js(msg: JointState):
            idx = {n: i for i, n in enumerate(msg.name)}
            if not all(j in idx for j in JOINTS):
                return
            q = [msg.position[idx[j]] for j in JOINTS]
            with lock:
                measured["q"], measured["n"] = q, measured["n"] + 1

        client.node.create_subscription(JointState, "/joint_states", on_js, 10)
        try:
            wait_for(lambda: measured["n"] >= 5, 60.0, "the bridge's /joint_states")
        except WaitTimeout:
            pytest.fail(f"bridge did not come up:\n{bridge.output()}")
        connect(client, node)
        yield node, bridge, client, measured
    finally:
        if client is not None:
            client.close()
        procs.stop_all()
        code = bridge.stop()
        assert code == 0, bridge.output()


def reach(sim, send, tol=0.03, timeout=15.0):
    node, bridge, client, measured = sim
    n0 = len(client.trajectories)
    st = client.wait_status(send(client), timeout=10.0)
    assert st is not None and st.accepted, st
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "the node's trajectory")
    final = check_trajectory(client.trajectories[-1][1])

    def arrived():
        q = measured["q"]
        return q is not None and max(abs(a - b) for a, b in zip(q, final)) < tol

    wait_for(arrived, timeout, f"the simulated arm at {final}; last measured {measured['q']}")
    assert all(lo <= q <= hi for q, lo, hi in zip(measured["q"], LOWER, UPPER))
    assert node.alive() and bridge.alive()
    return final


def test_joint_goal_executed_by_the_simulator(sim):
    final = reach(sim, lambda c: c.publish_goal(["l_shoulder_pitch", "l_elbow"], [-0.9, 1.3]))
    assert final[3] == pytest.approx(-0.9, abs=2e-3) and final[6] == pytest.approx(1.3, abs=2e-3)


def test_cartesian_goal_executed_by_the_simulator(sim):
    reach(sim, lambda c: c.publish_goal_point(0.350, 0.091, 0.853))


def test_online_mode_with_the_bridge_link_distances(tmp_path, cdmp_bin):
    """Online mode against the reaching scene: the bridge's link distances switch the link
    coupling on, the streamed segments move the simulated arm to the goal, inside the limits."""
    domain = new_domain_id()
    procs = Processes(tmp_path, ros_env_for(domain))
    bridge = testing.BridgeProcess(domain, scene="reaching")
    client = None
    try:
        node = start_node(procs, cdmp_bin, tmp_path, mode='"online"')
        client = cdmp_client.CdmpClient(domain_id=domain, name="online_bridge_client")
        connect(client, node, timeout=60.0)
        wait_for(lambda: any(s.values.get("coupling") == "on" for s in client.statuses), 30.0,
                 "the link coupling to switch on from the bridge's distances")
        on = next(s for s in client.statuses if s.values.get("coupling") == "on")
        assert on.message == "accepted: link distances fresh: link coupling on"
        stamp = client.publish_goal(["l_shoulder_pitch", "l_elbow"], [-0.8, 1.2])
        wait_for(lambda: any(s.values.get("online") == "finished"
                             and s.values.get("stamp") == cdmp_client.stamp_text(stamp)
                             for s in client.statuses), 15.0, "the online motion to finish")
        for _, t in client.trajectories:
            for p in t.points:
                assert all(lo <= q <= hi for q, lo, hi in zip(p.positions, LOWER, UPPER))
        assert node.alive() and bridge.alive()
    finally:
        if client is not None:
            client.close()
        procs.stop_all()
        assert bridge.stop() == 0, bridge.output()
