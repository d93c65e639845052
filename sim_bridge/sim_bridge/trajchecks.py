"""Checks of a published ``trajectory_msgs/JointTrajectory``, written independently of the node's
Rust checks (no rclpy: any object with the message's fields will do). Used by the end-to-end tests
(tests/) and the robot demo (cdmp_experiments.robot_demo)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .values import nanoseconds, seconds


def jtc_rejects(traj: Any, controller_joints: list[str], allow_partial: bool = False,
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
    stamp = nanoseconds(traj.header.stamp)
    if now_ns is not None and stamp != 0:
        end = stamp + nanoseconds(last.time_from_start)
        if end < now_ns:
            return "ends in the past"
    prev = None
    for k, p in enumerate(traj.points):
        t = nanoseconds(p.time_from_start)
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


def trajectory_violations(traj: Any, joints: list[str], lower: np.ndarray, upper: np.ndarray, vmax: np.ndarray,
                          urdf_lower: np.ndarray, urdf_upper: np.ndarray, rest_at_end: bool = True) -> list[str]:
    """Every guarantee of a published trajectory (a streamed segment ends in motion unless it is the
    last): the controller's rules, the joint names, finite values inside the active and the URDF
    limits, no step faster than ``vmax``; returns the violations (empty = none)."""
    bad: list[str] = []
    why = jtc_rejects(traj, joints, allow_nonzero_velocity_at_trajectory_end=not rest_at_end)
    if why:
        bad.append(f"joint_trajectory_controller would refuse it: {why}")
    if list(traj.joint_names) != joints:
        bad.append(f"joint_names {list(traj.joint_names)}")
        return bad
    prev: tuple[float, np.ndarray] | None = None
    for k, p in enumerate(traj.points):
        q = np.asarray(p.positions)
        if not np.all(np.isfinite(q)):
            bad.append(f"point {k} not finite")
        if np.any(q < lower) or np.any(q > upper):
            bad.append(f"point {k} outside the active limits")
        if np.any(q < urdf_lower) or np.any(q > urdf_upper):
            bad.append(f"point {k} outside the URDF limits")
        t = seconds(p.time_from_start)
        if prev is not None:
            dq = np.abs(q - prev[1])
            if np.any(dq > vmax * (t - prev[0]) * (1 + 1e-6) + 1e-9):
                bad.append(f"point {k} faster than the velocity limits")
        prev = (t, q)
    return bad
