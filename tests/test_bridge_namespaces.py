"""Two bridges side by side in their own namespaces (parallel rollouts), on a private domain id."""

from __future__ import annotations

import signal
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.testing import BridgeProcess, RosClient, private_domain_id

pytest.importorskip("rclpy")
pytest.importorskip("cdmp_msgs")

from builtin_interfaces.msg import Duration  # noqa: E402
from cdmp_msgs.srv import ExecuteRollout  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ACTIVE = ["torso_pitch", "torso_roll", "torso_yaw", "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow"]


def _line(q0, q1, T: float, n: int) -> JointTrajectory:
    t = JointTrajectory(joint_names=ACTIVE)
    for s in np.linspace(0.0, 1.0, n):
        p = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        tt = s * T
        t.points.append(JointTrajectoryPoint(
            positions=(np.asarray(q0) + p * (np.asarray(q1) - np.asarray(q0))).tolist(),
            time_from_start=Duration(sec=int(tt), nanosec=int(round((tt - int(tt)) * 1e9)))))
    return t


def test_two_bridges_in_namespaces() -> None:
    dom = private_domain_id(1)
    bridges = {ns: BridgeProcess(dom, namespace=ns) for ns in ("ns_a", "ns_b")}
    c = RosClient(dom, "ns_test_client")
    codes: dict[str, int] = {}
    try:
        js: dict[str, list[JointState]] = {ns: [] for ns in bridges}
        for ns in bridges:
            c.node.create_subscription(JointState, f"/{ns}/joint_states", js[ns].append, 20)
        try:
            c.wait_for(lambda: all(len(v) > 5 for v in js.values()), 60.0, "both bridges publishing")
        except TimeoutError as e:
            raise RuntimeError("\n".join(b.output() for b in bridges.values())) from e
        # a trajectory to ns_a only moves ns_a
        pub = c.node.create_publisher(JointTrajectory, "/ns_a/cdmp/trajectory", 10)
        c.wait_for(lambda: pub.get_subscription_count() > 0, 20.0, "ns_a trajectory subscription")
        c.spin_for(0.5)
        t = JointTrajectory(joint_names=["l_elbow"])
        t.points.append(JointTrajectoryPoint(positions=[1.1], time_from_start=Duration(sec=0, nanosec=300_000_000)))
        pub.publish(t)

        def elbow(ns: str) -> float:
            m = js[ns][-1]
            return m.position[list(m.name).index("l_elbow")]

        c.wait_for(lambda: abs(elbow("ns_a") - 1.1) < 1e-3, 10.0, "ns_a elbow at 1.1")
        assert abs(elbow("ns_b") - 0.7854) < 1e-3

        # concurrent rollouts, same request: both succeed with identical (deterministic) results
        sc = tomllib.loads((ROOT / "config" / "scenes.toml").read_text())["ball_drop"]
        req = ExecuteRollout.Request(scene="ball_drop", trajectory=_line([sc["start"][j] for j in ACTIVE],
                                                                         [sc["above_cup"][j] for j in ACTIVE], 1.0, 21),
                                     settle_time=0.6, sample_stride=20, release_ball=True)
        clients = {ns: c.node.create_client(ExecuteRollout, f"/{ns}/sim/execute_rollout") for ns in bridges}
        for cl in clients.values():
            assert cl.wait_for_service(timeout_sec=20.0)
        futs = {ns: cl.call_async(req) for ns, cl in clients.items()}
        c.wait_for(lambda: all(f.done() for f in futs.values()), 60.0, "both rollout replies")
        ra, rb = futs["ns_a"].result(), futs["ns_b"].result()
        assert ra.success and rb.success, (ra.message, rb.message)
        assert ra.task_success and rb.task_success
        assert list(ra.torque_sq) == list(rb.torque_sq) and list(ra.positions) == list(rb.positions)
    finally:
        c.close()
        codes["ns_a"] = bridges["ns_a"].stop(signal.SIGINT)
        codes["ns_b"] = bridges["ns_b"].stop(signal.SIGTERM)
    for ns, b in bridges.items():
        out = b.output()
        assert codes[ns] == 0, f"{ns} exit code {codes[ns]}:\n{out}"
        assert "Traceback" not in out, out
