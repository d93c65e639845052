"""docs/robots.md, "Your robot: any URDF arm", as a script: a new user's two config files for an arm
of pybullet_data the repository ships no config for (the xArm 6 with its gripper: <transmission>s,
five mimic joints, fixed joints), written in a temporary folder, and the demo run on them
(launch_scripts/robot_demo.py, what `node_demo.sh --robot-config --node-config` runs); and the two
config mistakes of issue 29 (an unknown joint, a wrong end effector) named by their key in one line
by the demo, the bridge and the node.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sim_bridge.testing import REPO

pytest.importorskip("sim_bridge.client", reason="rclpy missing: source launch_scripts/env.sh")

URDF = "xarm/xarm6_with_gripper.urdf"

ROBOT = f'''# the xArm 6 of pybullet_data with its gripper, as a user would write it (docs/robots.md)
[robot]
model = "xarm6"
urdf = "build/robots/pybullet_data/{URDF}"
base_link = "link_base"
base_position = [0.0, 0.0, 0.0]
base_yaw = 0.0
active_joints = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]
end_effector = "xarm_gripper_base_link"
monitored_links = ["link2", "link3", "link4", "link5", "link6"]

[home]
joint2 = -0.3
joint3 = -1.2
joint5 = 1.3

[kinematic_limits]
default_velocity = 3.14
default_acceleration = 10.0
position_margin = 0.002
'''

NODE = '''[node]
name = "cdmp"
namespace = "/cdmp"
remaps = ["joint_states:=/joint_states"]

[plan]
duration_s = 2.0
dt_s = 0.01

[kinematics]
robot = "xarm6.toml"
'''


def user_configs(folder: Path, robot: str = ROBOT) -> tuple[Path, Path]:
    """The two files in `folder`/config (relative paths then resolve to `folder`, where the
    prepared URDF is written)."""
    d = folder / "config"
    d.mkdir(parents=True, exist_ok=True)
    (d / "xarm6.toml").write_text(robot)
    (d / "xarm6_node.toml").write_text(NODE)
    return d / "xarm6.toml", d / "xarm6_node.toml"


def demo(robot: Path, node: Path, out: Path, env: dict, timeout: float = 150.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO / "launch_scripts" / "robot_demo.py"), "--robot-config",
                           str(robot), "--node-config", str(node), "--out", str(out)],
                          env=env, capture_output=True, text=True, timeout=timeout)


def test_a_new_users_arm_runs_the_demo(tmp_path, ros_env, cdmp_bin):
    robot, node = user_configs(tmp_path)
    out = tmp_path / "out"
    r = demo(robot, node, out, {**ros_env, "CDMP_BIN": str(cdmp_bin)})
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["joints"] == [f"joint{i}" for i in range(1, 7)]
    assert s["ee_error_m"] < 0.01, s
    assert s["violations"] == [] and s["outside_new_limits_refused"] and s["node_alive"] and s["bridge_alive"]
    ob = s["obstacle"]
    assert ob["link"] in s["obstacle"]["null_space_mobility_m_per_rad"] and "null-space" in ob["rule"], ob
    # the contrast: the plain plan goes into the box; the link field moves the links farther out
    plain, coupled = ob["plain"]["measured_min_link_distance_m"], ob["coupled"]["measured_min_link_distance_m"]
    assert plain < 0.0 and coupled > plain, ob
    assert (out / "snapshot.png").stat().st_size > 10_000
    assert (tmp_path / "build" / "robots" / "pybullet_data" / URDF).is_file()   # prepared by the demo


def test_config_mistakes_are_one_line_naming_the_key(tmp_path, ros_env, cdmp_bin):
    cases = {
        "unknown joint": (ROBOT.replace('"joint6"]', '"joint7"]'),
                          "robot.active_joints[5] = 'joint7': no such joint in "),
        "end effector": (ROBOT.replace('end_effector = "xarm_gripper_base_link"', 'end_effector = "link_base"'),
                         "robot.end_effector = 'link_base' is not moved by any of robot.active_joints"),
    }
    env = {k: v for k, v in ros_env.items() if k != "RUST_BACKTRACE"}
    for name, (text, message) in cases.items():
        robot, node = user_configs(tmp_path / name.replace(" ", "_"), text)
        r = demo(robot, node, tmp_path / "out", env, timeout=60.0)
        assert r.returncode == 2 and message in r.stderr, (name, r.stdout[-2000:], r.stderr[-2000:])
        assert r.stderr.strip().count("\n") == 0, r.stderr
        # the bridge alone
        b = subprocess.run([sys.executable, "-m", "sim_bridge.node", "--config", str(robot)], env=env,
                           capture_output=True, text=True, timeout=60)
        assert b.returncode == 2 and message in b.stderr and b.stderr.strip().count("\n") == 0, b.stderr
        # the node alone (its URDF prepared above)
        n = subprocess.run([str(cdmp_bin), "node", "--config", str(node)], env=env, capture_output=True,
                           text=True, timeout=60)
        lines = [ln for ln in n.stderr.splitlines() if ln.strip()]
        assert n.returncode != 0 and message in n.stderr and len(lines) == 1, n.stderr
        assert "kinematics.robot" in lines[0] and os.fspath(robot.name) in lines[0], lines[0]
