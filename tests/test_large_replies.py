"""Large samples from the Rust node into rclpy (Fast DDS) over real DDS: service replies that
need DATA_FRAG fragmentation (from just above one datagram to over 64 KB), the LearnPI2 reply with
the full learned trajectory, and a long JointTrajectory on a topic.

Run with `source launch_scripts/env.sh; pytest tests/test_large_replies.py` (needs target/release/cdmp).
"""
from __future__ import annotations

import signal
import time
from collections.abc import Callable
from typing import Any

import pytest

from sim_bridge.testing import wait_for

from node_helpers import check_trajectory, node_config, ready_client, start_node

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: source launch_scripts/env.sh")
pytest.importorskip("cdmp_msgs")

from cdmp_msgs.srv import LearnPI2  # noqa: E402
from rcl_interfaces.srv import GetParameters, ListParameters  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from test_learn_e2e import learn_config, start_bridge, wait_bridge_up  # noqa: E402

from sim_bridge.client import CdmpClient  # noqa: E402

NODE = "/cdmp/cdmp"  # the node's name in config/node.toml


class Caller:
    """rclpy service clients in a context of their own, spun on the calling thread."""

    def __init__(self, domain_id: int):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("large_reply_client", context=self.ctx)
        self.exe = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.exe.add_node(self.node)

    def call(self, srv_type: Any, name: str, request: Any, timeout: float) -> Any:
        """The reply of one call, or None when none came within `timeout` s."""
        cli = self.node.create_client(srv_type, name)
        deadline = time.monotonic() + 20.0
        while not cli.service_is_ready():
            assert time.monotonic() < deadline, f"{name} not available within 20 s"
            self.exe.spin_once(timeout_sec=0.1)
        fut = cli.call_async(request)
        self.spin_until(fut.done, timeout)
        return fut.result() if fut.done() else None

    def spin_until(self, pred: Callable[[], bool], timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not pred() and time.monotonic() < deadline:
            self.exe.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.exe.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def caller(domain_id):
    c = Caller(domain_id)
    try:
        yield c
    finally:
        c.close()


def test_fragmented_parameter_replies_reach_rclpy(processes, cdmp_bin, tmp_path, caller):
    """get_parameters (served by ros2-client in the node) for 30 names (~1.9 KB, just past one
    datagram) and 2000 names (over 64 KB): every reply arrives whole and in request order."""
    node = start_node(processes, cdmp_bin, tmp_path)
    listed = caller.call(ListParameters, f"{NODE}/list_parameters", ListParameters.Request(), 10.0)
    assert listed is not None, node.output()
    names = list(listed.result.names)
    assert len(names) >= 10, names
    for n in (30, 2000):
        req = GetParameters.Request()
        req.names = [names[i % len(names)] for i in range(n)]
        reply = caller.call(GetParameters, f"{NODE}/get_parameters", req, 15.0)
        assert reply is not None, f"no reply to get_parameters of {n} names\n{node.output()}"
        assert len(reply.values) == n
        size = len(serialize_message(reply))
        assert size > (64 * 1024 if n == 2000 else 1500), size
        # a repeated name has the same value every time (no fragment lost or misplaced)
        first: dict[str, Any] = {}
        for name, value in zip(req.names, reply.values):
            assert first.setdefault(name, value) == value, name
        assert all(v.type != 0 for v in first.values()), "a declared parameter came back NOT_SET"
    assert node.alive()


def test_learn_reply_carries_the_full_trajectory_over_64_kb(processes, cdmp_bin, tmp_path, caller):
    """/cdmp/learn of a 4 s ball-drop movement: the reply holds all 401 points of the learned
    trajectory (positions, velocities, accelerations: over 64 KB), the same as the latched topic."""
    bridge = start_bridge(processes, "large")
    cfg = learn_config(tmp_path, ["large"])
    cfg.write_text(cfg.read_text().replace("\nduration = 2.0 ", "\nduration = 4.0 "))
    assert "duration = 4.0" in cfg.read_text()
    node = processes.start("cdmp_node", [cdmp_bin, "node", "--config", node_config(tmp_path),
                                         "--learn-config", cfg])
    wait_bridge_up(bridge)
    req = LearnPI2.Request(task="ball_drop", updates=1, rollouts_per_update=2, seed=3)
    reply = caller.call(LearnPI2, "/cdmp/learn", req, 120.0)
    assert reply is not None, f"no LearnPI2 reply\n{node.output()}"
    assert reply.success, reply.message
    assert len(serialize_message(reply)) > 64 * 1024
    points = reply.trajectory.points
    assert len(points) == 401 and len(reply.trajectory.joint_names) == 7
    assert all(len(p.positions) == len(p.velocities) == len(p.accelerations) == 7 for p in points)
    assert "decimated" not in reply.message
    assert node.stop(signal.SIGINT) == 0, node.output()


def test_long_trajectory_reaches_rclpy_subscribers(processes, cdmp_bin, tmp_path, domain_id):
    """A 5 s plan at 1 kHz (5001 points, ~1 MB) on /cdmp/trajectory arrives whole."""
    node = start_node(processes, cdmp_bin, tmp_path, dt_s=0.001, duration_s=5.0)
    client = CdmpClient(domain_id=domain_id, name="long_trajectory_client")
    try:
        ready_client(client, node)
        n0 = len(client.trajectories)
        st = client.wait_status(client.publish_goal(["l_elbow"], [1.2]), timeout=10.0)
        assert st is not None and st.accepted and st.values["points"] == "5001", st
        wait_for(lambda: len(client.trajectories) > n0, 15.0, "the 5001-point trajectory")
        traj = client.trajectories[-1][1]
        assert len(traj.points) == 5001
        check_trajectory(traj)
    finally:
        client.close()
