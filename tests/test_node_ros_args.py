"""The node as any ROS 2 node: --ros-args (remaps, namespace, node name, -p, --params-file), the
parameter services from rclpy (list, get, set), and output a joint_trajectory_controller accepts.
Each test starts its own node on a private ROS_DOMAIN_ID (fixtures in conftest.py)."""
from __future__ import annotations

import subprocess
import time

import pytest

from sim_bridge.testing import wait_for
from sim_bridge.values import seconds

from node_helpers import JOINTS, check_trajectory, jtc_rejects, node_config, ready_client

cdmp_client = pytest.importorskip("sim_bridge.client", reason="rclpy missing: source launch_scripts/env.sh")

from trajectory_msgs.msg import JointTrajectory  # noqa: E402

JTC_TOPIC = "/joint_trajectory_controller/joint_trajectory"


def start(processes, cdmp_bin, tmp_path, ros_args: list[str], name: str = "cdmp_node", **overrides):
    cfg = node_config(tmp_path, **overrides)
    return processes.start(name, [cdmp_bin, "node", "--config", cfg, "--ros-args", *ros_args])


def plan(client, node, names, positions):
    n0 = len(client.trajectories)
    st = client.wait_status(client.publish_goal(names, positions), timeout=5.0)
    assert st is not None and st.accepted, (st, node.output())
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    return client.trajectories[-1][1]


def test_remapped_trajectory_goes_to_the_controller_topic_only(processes, cdmp_bin, tmp_path, domain_id):
    node = start(processes, cdmp_bin, tmp_path, ["-r", f"trajectory:={JTC_TOPIC}"])
    c = cdmp_client.CdmpClient(domain_id=domain_id, name="remap_client", trajectory_topic=JTC_TOPIC)
    try:
        on_default: list = []
        c.node.create_subscription(JointTrajectory, "/cdmp/trajectory", on_default.append, 10)
        ready_client(c, node)
        assert c.node.count_publishers("/cdmp/trajectory") == 0
        traj = plan(c, node, ["l_elbow", "l_shoulder_pitch"], [1.2, -0.8])
        check_trajectory(traj)
        # stamped with the instant of its first point (the node's clock, one lead ahead of planning)
        assert abs(traj.header.stamp.sec + traj.header.stamp.nanosec * 1e-9 - time.time()) < 5.0
        assert jtc_rejects(traj, JOINTS) is None
        time.sleep(0.3)  # the client spins in its own thread: any stray message has arrived by now
        assert on_default == []
    finally:
        c.close()


def test_namespace_node_name_and_the_toml_remap(processes, cdmp_bin, tmp_path, domain_id):
    node = start(processes, cdmp_bin, tmp_path, ["-r", "__ns:=/left", "-r", "__node:=planner"])
    c = cdmp_client.CdmpClient(domain_id=domain_id, name="ns_client", ns="/left")
    try:
        ready_client(c, node)  # goals on /left/goal; joint states on /joint_states (node.remaps)
        names = c.node.get_node_names_and_namespaces()
        assert ("planner", "/left") in names, names
        traj = plan(c, node, ["l_elbow"], [1.0])
        check_trajectory(traj)
        assert c.statuses[-1].input == "/left/goal"
    finally:
        c.close()


def test_parameters_list_get_set_with_ros_args_and_params_file(processes, cdmp_bin, tmp_path, domain_id):
    pf = tmp_path / "params.yaml"
    pf.write_text("/**:\n  ros__parameters:\n    plan:\n      dt_s: 0.02\n"
                  "/other/node:\n  ros__parameters:\n    plan.dt_s: 0.05\n")
    node = start(processes, cdmp_bin, tmp_path,
                 ["--params-file", str(pf), "-p", "plan.duration_s:=1.5", "-p", "output.fields:=positions_velocities"])
    c = cdmp_client.CdmpClient(domain_id=domain_id, name="param_client")
    try:
        ready_client(c, node)
        p = cdmp_client.Params(c, "/cdmp/cdmp")
        names = p.names()
        for n in ("plan.duration_s", "plan.dt_s", "plan.planner", "kinematics.link_field_factor",
                  "online.period_s", "inputs.frames", "joints.names", "joints.lower", "node.mode",
                  "plan.goal_policy.kind", "output.fields"):
            assert n in names, (n, names)
        # -p over the params file over the TOML
        assert p.get("plan.duration_s", "plan.dt_s", "plan.planner", "joints.names") == \
            [1.5, 0.02, "cdmp", JOINTS]
        traj = plan(c, node, ["l_elbow"], [1.1])
        assert seconds(traj.points[-1].time_from_start) == pytest.approx(1.5)
        assert len(traj.points) == 76 and all(len(pt.accelerations) == 0 for pt in traj.points)
        assert all(len(pt.velocities) == len(JOINTS) for pt in traj.points)
        assert jtc_rejects(traj, JOINTS) is None
        # settable at run time, validated; the next plan uses them
        r = p.set("plan.duration_s", 3.0)
        assert r.successful, r.reason
        assert p.set("plan.planner", "cdmp_cached").successful
        assert p.get("plan.duration_s", "plan.planner") == [3.0, "cdmp_cached"]
        traj = plan(c, node, ["l_elbow"], [0.9])
        # 3 s of plan; when it preempts the first plan still moving, the first plan's points of
        # up to 0.1 s before the planning instant and up to the lead after come first (the
        # handover, docs/guarantee.md; the lead is at most plan.lead_max_s = 0.15 s)
        prefix = len(traj.points) - 151
        assert 0 <= prefix <= 14, len(traj.points)
        assert seconds(traj.points[-1].time_from_start) == pytest.approx(3.0 + 0.02 * prefix)
        assert p.set("kinematics.link_field_factor", 2.0).successful
        # refused: invalid values, read-only parameters, wrong types; the old values stay
        r = p.set("plan.dt_s", -0.01)
        assert not r.successful and "plan.dt_s = -0.01" in r.reason, r.reason
        r = p.set("plan.planner", "warp")
        assert not r.successful and "warp" in r.reason, r.reason
        r = p.set("online.period_s", 0.05)
        assert not r.successful and "read-only" in r.reason and "-p online.period_s" in r.reason, r.reason
        r = p.set("plan.duration_s", "long")
        assert not r.successful, r.reason
        assert p.get("plan.dt_s", "online.period_s", "plan.duration_s") == [0.02, 0.02, 3.0]
        check_trajectory(plan(c, node, ["l_elbow"], [1.0]), accelerations=False)
        assert node.alive()
    finally:
        c.close()


@pytest.mark.parametrize("args, needle", [
    (["-r", "__ns:=left"], "'left' must start with '/'"),
    (["-p", "plan.duration_s:=fast"], "plan.duration_s"),
    (["-p", "plan.no_such:=1"], "plan.no_such"),
    (["-p", "plan.dt_s:=-1"], "plan.dt_s = -1"),
    (["--params-file", "/no/such/file.yaml"], "/no/such/file.yaml"),
    (["--enclave", "/x"], "--enclave"),
])
def test_bad_ros_args_stop_the_node_with_the_value(cdmp_bin, tmp_path, ros_env, args, needle):
    cfg = node_config(tmp_path)
    r = subprocess.run([cdmp_bin, "node", "--config", cfg, "--ros-args", *args], env=ros_env,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode != 0
    assert needle in r.stderr, r.stderr
