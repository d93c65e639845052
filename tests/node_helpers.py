"""Helpers of the cdmp node's end-to-end tests (tests/test_node_*.py)."""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from sim_bridge.config import load_robot
from sim_bridge.testing import REPO, wait_for

NODE_TOML = REPO / "config" / "node.toml"
CONFIG = tomllib.loads(NODE_TOML.read_text())
# the node's joints and limits come from robot.toml and its URDF (node.toml has no [joints])
_ROBOT = load_robot(REPO / "config" / "robot.toml")
JOINTS = list(_ROBOT.active_joints)
LOWER = [_ROBOT.limits[j][0] for j in JOINTS]
UPPER = [_ROBOT.limits[j][1] for j in JOINTS]
HOME = [0.0, 0.0, 0.0, -0.5236, 0.5236, 0.0, 0.7854]


def node_config(tmp: Path, **overrides) -> Path:
    """config/node.toml with `key = value` lines replaced (`dt_s=0.001`), written to `tmp`."""
    text = NODE_TOML.read_text()
    for key, value in overrides.items():
        if key == "joints":  # node.toml has no [joints] (robot.toml by reference): add one
            text = text.replace("[plan]", f"[joints]\n{value}\n\n[plan]", 1)
            continue
        text, n = re.subn(rf"(?m)^{key}\s*=.*$", f"{key} = {value}", text)
        assert n == 1, f"no unique key {key} in node.toml"
    text = text.replace('robot = "robot.toml"', f'robot = "{REPO / "config" / "robot.toml"}"')
    path = tmp / "node.toml"
    path.write_text(text)
    return path


def start_node(processes, cdmp_bin, tmp: Path, name="cdmp_node", **overrides):
    cfg = node_config(tmp, **overrides)
    return processes.start(name, [cdmp_bin, "node", "--config", cfg])


def seconds(d) -> float:
    return d.sec + d.nanosec * 1e-9


def check_trajectory(traj, lower=LOWER, upper=UPPER, names=JOINTS):
    """Asserts the guarantees of /cdmp/trajectory; returns the final positions."""
    assert list(traj.joint_names) == list(names)
    assert len(traj.points) >= 2
    prev = -1.0
    for k, p in enumerate(traj.points):
        for arr in (p.positions, p.velocities, p.accelerations):
            assert len(arr) == len(names), f"point {k}"
            assert all(math.isfinite(v) for v in arr), f"point {k} not finite"
        for j, q in enumerate(p.positions):
            assert lower[j] <= q <= upper[j], f"point {k} joint {names[j]} = {q} outside [{lower[j]}, {upper[j]}]"
        t = seconds(p.time_from_start)
        assert t > prev, f"time_from_start of point {k} does not increase"
        prev = t
    assert all(v == 0.0 for v in traj.points[-1].velocities)
    assert all(v == 0.0 for v in traj.points[-1].accelerations)
    return list(traj.points[-1].positions)


def connect(client, node_proc, timeout=20.0):
    ok = client.wait_connected(timeout=timeout)
    assert ok, f"node not matched; node alive={node_proc.alive()}\n{node_proc.output()}"


def ready_client(client, node_proc, positions=HOME):
    """Connects and streams /joint_states until the node has taken one (a goal is answered)."""
    client.start_joint_states(JOINTS, positions, rate=50.0)
    connect(client, node_proc)
    # the node answers goals only once it has a start state: probe with an invalid goal
    def probe():
        st = client.wait_status(client.publish_goal(["no_such_joint"], [0.0]), timeout=1.0)
        return st is not None and "no valid /joint_states" not in st.message
    wait_for(probe, 15.0, "the node to receive /joint_states")
