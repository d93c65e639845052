"""The node on other URDF arms, with the sim bridge, over DDS on private domain ids:

* the Franka Panda end to end (launch_scripts/robot_demo.py, the `node_demo.sh --robot panda` run):
  a joint goal, a Cartesian goal, an obstacle with the link field off and on, new limits; every
  trajectory re-checked here against the URDF read independently;
* two cdmp nodes in two namespaces driving the iCub's left and right arms in one bridge at once.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sim_bridge.robots import urdf_limits
from sim_bridge.testing import REPO, bridge_argv, wait_for
from sim_bridge.trajchecks import jtc_rejects

cdmp_client = pytest.importorskip("sim_bridge.client", reason="rclpy missing: source launch_scripts/env.sh")


def test_panda_joint_cartesian_obstacle_and_limits(tmp_path, ros_env, cdmp_bin):
    out = tmp_path / "panda"
    r = subprocess.run([sys.executable, str(REPO / "launch_scripts" / "robot_demo.py"), "--robot", "panda",
                        "--out", str(out)], env={**ros_env, "CDMP_BIN": str(cdmp_bin)}, capture_output=True,
                       text=True, timeout=400)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["ee_error_m"] < 0.01, s
    assert s["violations"] == [] and s["outside_new_limits_refused"] and s["node_alive"] and s["bridge_alive"]
    assert s["trajectories_checked"] > 100  # online mode: segments of every motion
    ob = s["obstacle"]
    # the contrast: the plain plan enters the box, the link field keeps the links outside it
    assert ob["plain"]["measured_min_link_distance_m"] < 0.0, ob
    assert ob["coupled"]["measured_min_link_distance_m"] > 0.0, ob
    assert (out / "snapshot.png").stat().st_size > 10_000
    # every point of every motion inside the URDF limits, read here from the prepared URDF
    from sim_bridge.config import load_robot
    cfg = load_robot(REPO / "config" / "robots" / "panda.toml")
    lo, hi, _ = urdf_limits(cfg.urdf, list(cfg.active_joints))
    steps = json.loads((out / "trajectories.json").read_text())
    moved = [st for st in steps if "positions" in st]
    assert len(moved) == 7, [st["step"] for st in steps]
    for st in moved:
        q = np.asarray(st["positions"])
        assert np.all(np.isfinite(q)) and np.all(q >= lo) and np.all(q <= hi), st["step"]
        assert st["tracking_error_rad"] < 2e-3, st["step"]


def test_two_nodes_in_two_namespaces_drive_both_icub_arms(processes, cdmp_bin, domain_id):
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    processes.start("bridge", bridge_argv(config="config/robots/icub_two_arms.toml"))
    for side in ("left", "right"):
        processes.start(f"node_{side}", [cdmp_bin, "node", "--config",
                                         REPO / "config" / "nodes" / f"icub_{side}_arm.toml",
                                         "--ros-args", "-r", f"__ns:=/{side}"])
    js: list[JointState] = []
    clients = {side: cdmp_client.CdmpClient(
        domain_id=domain_id, name=f"{side}_client", ns=f"/{side}", trajectory_topic="/cdmp/trajectory",
        link_distances_topic="/cdmp/link_distances",
        setup=(lambda n: n.create_subscription(JointState, "/joint_states", js.append, 50)) if side == "left" else None)
        for side in ("left", "right")}
    try:
        for side, c in clients.items():
            # the node answers a probe goal once it has the bridge's /joint_states
            assert c.wait_ready(timeout=90.0), (processes.get(f"node_{side}").output(),
                                                processes.get("bridge").output()[-3000:])

        wait_for(lambda: len(js) > 0, 20.0, "/joint_states from the bridge")

        def q_of(names):
            m = js[-1]
            idx = {n: i for i, n in enumerate(m.name)}
            return np.array([m.position[idx[n]] for n in names])

        arms = {s: [f"{s[0]}_shoulder_pitch", f"{s[0]}_shoulder_roll", f"{s[0]}_shoulder_yaw", f"{s[0]}_elbow"]
                for s in ("left", "right")}
        goals = {"left": [-0.9, 0.7, 0.2, 1.2], "right": [-0.3, 0.35, -0.2, 0.5]}
        starts = {s: q_of(arms[s]) for s in arms}
        trajs: dict[str, JointTrajectory] = {}
        for side in ("left", "right"):  # the right arm's goal arrives while the left arm moves
            c = clients[side]
            n0 = len(c.trajectories)
            st = c.wait_status(c.publish_goal(arms[side], goals[side]), timeout=10.0)
            assert st is not None and st.accepted and st.input == f"/{side}/goal", st
            wait_for(lambda: any(list(t.joint_names) == arms[side] for _, t in c.trajectories[n0:]), 10.0,
                     f"the {side} trajectory")
            trajs[side] = next(t for _, t in c.trajectories[n0:] if list(t.joint_names) == arms[side])
            if side == "left":
                wait_for(lambda: np.max(np.abs(q_of(arms["left"]) - starts["left"])) > 0.02, 5.0, "the left arm moving")
        for side, t in trajs.items():
            assert jtc_rejects(t, arms[side]) is None
            assert np.allclose(t.points[0].positions, starts[side], atol=2e-3)
            final = np.asarray(t.points[-1].positions)
            assert np.allclose(final, goals[side], atol=2e-3)
        # both arms reach their goals: the right arm's trajectory (its 4 joints only) does not
        # freeze the left arm, which was mid-motion when it arrived
        wait_for(lambda: all(np.max(np.abs(q_of(arms[s]) - goals[s])) < 3e-3 for s in arms), 10.0,
                 "both arms at their goals")
        torso = q_of(["torso_pitch", "torso_roll", "torso_yaw"])
        assert np.max(np.abs(torso)) < 1e-3  # locked at home
        for side in arms:
            assert processes.get(f"node_{side}").alive()
        assert math.isfinite(float(q_of(arms["left"]).sum()))
    finally:
        for c in clients.values():
            c.close()
