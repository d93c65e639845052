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


def jtc_rejects(traj, controller_joints, allow_partial: bool = False,
                allow_nonzero_velocity_at_trajectory_end: bool = False, now_ns: int | None = None) -> str | None:
    """Why ros2_controllers' joint_trajectory_controller (validate_trajectory_msg) with the joints
    `controller_joints` would refuse `traj`, or None; plus the rules it leaves to the sender
    (unique names, finite values). Written from its documented checks, independently of the
    node's Rust `checks::jtc_accepts`."""
    names = list(traj.joint_names)
    if not names:
        return "empty joint_names"
    if not allow_partial and len(names) != len(controller_joints):
        return f"{len(names)} joints, controller has {len(controller_joints)}"
    if len(set(names)) != len(names):
        return f"duplicate joint names {names}"
    unknown = [n for n in names if n not in controller_joints]
    if unknown:
        return f"joints {unknown} are not the controller's"
    if not traj.points:
        return "no points"
    last = traj.points[-1]
    if not allow_nonzero_velocity_at_trajectory_end and any(abs(v) > 1.1920929e-07 for v in last.velocities):
        return f"nonzero final velocity {list(last.velocities)}"
    stamp = traj.header.stamp.sec * 10**9 + traj.header.stamp.nanosec
    if now_ns is not None and stamp != 0:
        end = stamp + last.time_from_start.sec * 10**9 + last.time_from_start.nanosec
        if end < now_ns:
            return "ends in the past"
    prev = None
    for k, p in enumerate(traj.points):
        t = p.time_from_start.sec * 10**9 + p.time_from_start.nanosec
        if prev is not None and t <= prev:
            return f"time_from_start of point {k} not strictly increasing"
        prev = t
        if len(p.positions) != len(names):
            return f"point {k}: {len(p.positions)} positions for {len(names)} joints"
        for what in ("velocities", "accelerations"):
            arr = getattr(p, what)
            if len(arr) not in (0, len(names)):
                return f"point {k}: {len(arr)} {what} for {len(names)} joints"
        if len(p.effort):
            return f"point {k}: effort given"
        if not all(math.isfinite(v) for v in [*p.positions, *p.velocities, *p.accelerations]):
            return f"point {k}: not finite"
    return None
