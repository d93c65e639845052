"""Helpers of the cdmp node's end-to-end tests (tests/test_node_*.py)."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

from sim_bridge.config import load_robot
from sim_bridge.testing import NODE_TOML, REPO, node_config, wait_for
from sim_bridge.trajchecks import jtc_rejects
from sim_bridge.values import seconds

__all__ = ["CONFIG", "HOME", "JOINTS", "LOWER", "NODE_TOML", "REPO", "UPPER", "check_trajectory", "connect",
           "jtc_rejects", "node_config", "ready_client", "seconds", "start_node"]

CONFIG = tomllib.loads(NODE_TOML.read_text())
# the node's joints and limits come from robot.toml and its URDF (node.toml has no [joints])
_ROBOT = load_robot(REPO / "config" / "robot.toml")
JOINTS = list(_ROBOT.active_joints)
LOWER = [_ROBOT.limits[j][0] for j in JOINTS]
UPPER = [_ROBOT.limits[j][1] for j in JOINTS]
HOME = [0.0, 0.0, 0.0, -0.5236, 0.5236, 0.0, 0.7854]


def start_node(processes, cdmp_bin, tmp: Path, name="cdmp_node", **overrides):
    cfg = node_config(tmp, **overrides)
    return processes.start(name, [cdmp_bin, "node", "--config", cfg])


def check_trajectory(traj, lower=LOWER, upper=UPPER, names=JOINTS, accelerations=True):
    """Asserts the guarantees of /cdmp/trajectory; returns the final positions. Without
    `accelerations` (output.fields = "positions_velocities") every point has none."""
    assert list(traj.joint_names) == list(names)
    assert len(traj.points) >= 2
    prev = -1.0
    for k, p in enumerate(traj.points):
        if not accelerations:
            assert len(p.accelerations) == 0, f"point {k} has accelerations"
        for arr in (p.positions, p.velocities, *((p.accelerations,) if accelerations else ())):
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
