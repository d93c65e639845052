#!/usr/bin/env python3
"""Reaching with link obstacle avoidance (paper IV-B, Fig. 4a-b) end to end, measured in the simulator.

    python launch_scripts/reach_e2e.py --out DIR [--domain-id N] [--board sim|scene]

(after `source launch_scripts/env.sh`; `launch_scripts/reach.sh --out DIR` does both). Starts the sim
bridge (`python -m sim_bridge.node`, live scene "empty") and the cdmp node (`cdmp node`, plan mode) on
one private ROS_DOMAIN_ID, then:

1. Sends the Cartesian goal (0.350, 0.091, 0.853) m on /cdmp/goal_point with no obstacle: the node's
   uncoupled plan T0 (IK inside the limits, CDMP).
2. Places ONE board for node and bridge: by default (`--board sim`) a 12 x 12 x 1 cm board at the
   final pose of the upper arm of T0, perpendicular to the arm's final motion and penetrated by
   1.37 cm by the arm's convex hull *in pybullet* (sim_bridge.scenegen.reaching_board, the procedure
   of config/scenes.toml's reaching board, applied to the node's IK posture; the scene's own board is
   calibrated for the bridge's IK posture, which differs). `--board scene` uses the scene's board as
   it is. The board goes to both on /cdmp/obstacles (one marker).
3. Replays T0 in the live simulation and records /cdmp/link_distances (l_upper_arm): the distance
   without coupling; snapshot (Fig. 4a).
4. Sends the goal again: the node couples its upper-arm capsule model to the board (Eq. 8-12);
   the bridge tracks T1 live; distance with coupling; snapshot (Fig. 4b).
5. T0 and T1 through /sim/execute_rollout (fresh pybullet world, board mirrored): measured joint
   positions, end-effector path, smallest distance over all monitored links, limit violations.
6. A very strong field (`--strong-factor`, default 500 x the link strength): the node restarted with
   `link_field_factor` = that factor plans T2 (CDMP); `cdmp reach-model --board <the same board>
   --strong-factor F --dump-trajectories` gives the plain DMP under the same field (the node never
   publishes an unbounded trajectory). Both run through /sim/execute_rollout, whose hard stops are the
   CDMP limits widened by 0.5 rad: the measured limit violations (physics steps at 1 kHz with a joint
   outside the CDMP limits). At config/robot.toml's `strong_factor` (1000) the CDMP reference is still
   inside the limits but moves at ~110 rad/s and ~7e4 rad/s^2, which computed torque cannot track: the
   measured joints then leave the limits too; that pair (reach-model CDMP and DMP) is executed and
   reported under `strong_field_at_config_factor`.
7. With `--online`: the node restarted in online mode (link coupling from the bridge's live
   /cdmp/link_distances instead of the capsule model), same goal: keys `*_online`.

Writes DIR/summary.json (keys `paper_<name>` next to `<name>` for launch_scripts/report.py),
DIR/reach_sim_link_distance.png, DIR/reach_sim_strong_field.png, DIR/snapshot_*.png (start, end
without coupling = Fig. 4a, end with coupling = Fig. 4b), DIR/reach_model_distance_same_board.png
(the capsule model's distances to the same board) and DIR/logs/ (process logs, node configs,
reach-model output).
Exit code 0 when everything ran (the numbers are judged by tests/test_reach_e2e.py), 1 otherwise.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sim_bridge.testing import Processes, WaitTimeout, bridge_argv, wait_for  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

# the one definition of the reaching goal: [reaching] goal_ee of config/scenes.toml
GOAL = tuple(tomllib.loads((ROOT / "config" / "scenes.toml").read_text())["reaching"]["goal_ee"])
PAPER = {
    # the headline: the online closed loop (link coupling from the bridge's measured distances)
    "link_distance_with_m_online": 0.0103,
    "ee_final_online": [0.354, 0.083, 0.848],
    # plan mode (the node's capsule model) and the rest
    "link_distance_without_m": -0.0137,
    "link_distance_with_m": 0.0103,
    "ee_final": [0.354, 0.083, 0.848],
    "strong_field_cdmp_violations": 0,
    "strong_field_dmp_violations": "> 0",
}
LINK = "l_upper_arm"
BOARD_NS, BOARD_ID = "reach_board", 0
BOARD_OID = f"{BOARD_NS}/{BOARD_ID}"
# plan period of the strong-field node: the node integrates its plan at the trajectory period, and
# at 10 ms a x500 field makes the CDMP chatter between its limits faster than the plant can follow
STRONG_DT = 0.001


def _node_limits() -> tuple[list[str], list[float], list[float]]:
    """The node's joints and limits: robot.toml's active joints with the URDF limits."""
    from sim_bridge.config import load_robot

    r = load_robot(ROOT / "config" / "robot.toml")
    names = list(r.active_joints)
    return names, [r.limits[j][0] for j in names], [r.limits[j][1] for j in names]


def LOWER_OF(names: list[str]) -> list[float]:  # noqa: N802 - reads like a constant
    n, lo, _ = _node_limits()
    return [lo[n.index(x)] for x in names]


def UPPER_OF(names: list[str]) -> list[float]:  # noqa: N802
    n, _, hi = _node_limits()
    return [hi[n.index(x)] for x in names]


class Failure(RuntimeError):
    """A step of the experiment failed (message says which and why)."""


def log(msg: str) -> None:
    print(f"[reach {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def wait(pred: Callable[[], Any], timeout: float, what: str, interval: float = 0.02) -> Any:
    """``sim_bridge.testing.wait_for``, failing the experiment with a Failure."""
    try:
        return wait_for(pred, timeout, what, interval)
    except WaitTimeout as e:
        raise Failure(str(e)) from None


class Procs(Processes):
    """``sim_bridge.testing.Processes`` whose ``check`` fails the experiment with a Failure."""

    def check(self) -> None:
        try:
            super().check()
        except RuntimeError as e:
            raise Failure(str(e)) from None


def node_config(path: Path, field_factor: float | None = None, dt_s: float | None = None,
                mode: str | None = None, keys: dict[str, str] | None = None) -> Path:
    """config/node.toml with an absolute robot path (and a link field factor, a plan period, a mode,
    and any `key = value` lines of `keys` replaced, e.g. {"latency_compensation": "false"})."""
    text = (ROOT / "config" / "node.toml").read_text()
    keys = dict(keys or {})
    out = []
    for line in text.splitlines():
        key = line.split("=")[0].strip() if "=" in line and not line.startswith("#") else None
        if line.startswith("robot = "):
            line = f'robot = "{ROOT / "config" / "robot.toml"}"'
        elif field_factor is not None and line.startswith("link_field_factor"):
            line = f"link_field_factor = {field_factor!r}"
        elif mode is not None and line.startswith("mode = "):
            line = f'mode = "{mode}"'
        elif dt_s is not None and line.startswith("dt_s"):
            line = f"dt_s = {dt_s!r}"
        elif key in keys:
            line = f"{key} = {keys.pop(key)}"
        out.append(line)
    if keys:
        raise ValueError(f"node_config: keys not in config/node.toml: {sorted(keys)}")
    path.write_text("\n".join(out) + "\n")
    return path


def strong_factor() -> float:
    import tomllib

    cfg = tomllib.loads((ROOT / "config" / "robot.toml").read_text())
    return float(cfg.get("coupling", {}).get("strong_factor", 1000.0))


# -- board -------------------------------------------------------------------------------------------
def board_in_sim(q_goal: list[float], penetration: float) -> dict[str, Any]:
    """The board at the final upper-arm pose of ``q_goal`` (active joints), penetrated by
    ``penetration`` by the arm's convex hull in pybullet, and the link distances there."""
    from sim_bridge.config import load_robot
    from sim_bridge.plant import Plant
    from sim_bridge.scene import Scene
    from sim_bridge.scenegen import reaching_board

    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    plant = Plant(cfg)
    try:
        scene = Scene(plant)
        q = plant.home.copy()
        q[plant.active_dofs] = q_goal
        spec = reaching_board(plant, scene, q, link=LINK, penetration=penetration)
        scene.add_obstacle(spec)
        plant.reset(q)
        d = {x.link_name: x.distance for x in scene.link_distances(list(cfg.monitored_links), 0.5)}
        return {"source": f"sim: calibrated in pybullet at the node's uncoupled final pose "
                          f"(-{penetration * 100:.2f} cm, {LINK} convex hull)",
                "position": list(spec.position), "orientation": list(spec.orientation), "size": list(spec.size),
                "link_distances_at_goal_m": d}
    finally:
        plant.close()


def board_of_scene() -> dict[str, Any]:
    from sim_bridge.config import load_scenes

    o = load_scenes(str(ROOT / "config" / "scenes.toml"))["reaching"].obstacles[0]
    return {"source": "scene: config/scenes.toml [[reaching.obstacles]] (calibrated for the bridge's IK posture)",
            "position": list(o.position), "orientation": list(o.orientation), "size": list(o.size)}


def board_marker(board: dict[str, Any]) -> Any:
    from visualization_msgs.msg import Marker

    m = Marker()
    m.header.frame_id = "world"
    m.ns, m.id, m.action, m.type = BOARD_NS, BOARD_ID, Marker.ADD, Marker.CUBE
    p, o, s = board["position"], board["orientation"], board["size"]
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (float(v) for v in o)
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in s)
    m.color.r, m.color.g, m.color.b, m.color.a = 0.2, 0.6, 0.9, 0.6
    return m


# -- ROS side ----------------------------------------------------------------------------------------
class Rig:
    """The cdmp_client plus what the experiment needs from the bridge."""

    def __init__(self, domain_id: int) -> None:
        from sim_bridge.client import CdmpClient
        from cdmp_msgs.msg import LinkDistanceArray
        from cdmp_msgs.srv import ExecuteRollout
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory

        self.c = CdmpClient(domain_id=domain_id, name="reach_e2e")
        n = self.c.node
        # every sample: (receive time [monotonic s], header stamp [ns, system clock], {link: distance})
        self.samples: list[tuple[float, int, dict[str, float]]] = []
        self.q: dict[str, float] = {}
        self.q_time = 0.0
        n.create_subscription(LinkDistanceArray, "/cdmp/link_distances", self._on_ld, 50)
        n.create_subscription(JointState, "/joint_states", self._on_js, 10)
        self.pub_traj = n.create_publisher(JointTrajectory, "/cdmp/trajectory",
                                           QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.srv_reset = n.create_client(Trigger, "/sim/reset")
        self.srv_snapshot = n.create_client(Trigger, "/sim/snapshot")
        self.srv_rollout = n.create_client(ExecuteRollout, "/sim/execute_rollout")
        self.Trigger, self.ExecuteRollout = Trigger, ExecuteRollout

    def _on_ld(self, msg: Any) -> None:
        now = time.monotonic()
        d = {x.link_name: float(x.distance) for x in msg.distances if x.obstacle_id == BOARD_OID}
        self.samples.append((now, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, d))

    def _on_js(self, msg: Any) -> None:
        self.q = dict(zip(msg.name, msg.position))
        self.q_time = time.monotonic()

    def close(self) -> None:
        self.c.close()

    def call(self, client: Any, req: Any, timeout: float) -> Any:
        if not client.wait_for_service(timeout_sec=timeout):
            raise Failure(f"service {client.srv_name} not available within {timeout} s")
        fut = client.call_async(req)
        wait(fut.done, timeout, f"reply of {client.srv_name}")
        return fut.result()

    def active_q(self, names: list[str]) -> np.ndarray | None:
        if not self.q or time.monotonic() - self.q_time > 0.5:
            return None
        return np.array([self.q.get(j, math.nan) for j in names])

    def reset_home(self, names: list[str], home: list[float], settle: float = 0.3) -> None:
        r = self.call(self.srv_reset, self.Trigger.Request(), 20.0)
        if not r.success:
            raise Failure(f"/sim/reset: {r.message}")
        h = np.array(home)

        def at_home() -> bool:
            q = self.active_q(names)
            return q is not None and bool(np.all(np.abs(q - h) < 1e-3))

        wait(at_home, 10.0, "/joint_states at home after /sim/reset")
        time.sleep(settle)  # the node's start state: fresh joint states at home

    def snapshot(self, dest: Path) -> Path:
        r = self.call(self.srv_snapshot, self.Trigger.Request(), 30.0)
        if not r.success:
            raise Failure(f"/sim/snapshot: {r.message}")
        shutil.copyfile(r.message, dest)
        return dest

    def publish_board(self, board: dict[str, Any], timeout: float = 15.0) -> dict[str, str]:
        st = self.c.wait_status(self.c.publish_markers([board_marker(board)]), timeout=timeout)
        if st is None or not st.accepted:
            raise Failure(f"node did not accept the board marker: {st}")
        n0 = len(self.samples)
        wait(lambda: any(LINK in d for _, _, d in self.samples[n0:]), timeout,
             f"the bridge's /cdmp/link_distances for {BOARD_OID}")
        return st.values

    def plan(self, timeout: float = 20.0) -> tuple[Any, dict[str, str], float]:
        """Goal point -> (trajectory, status values, receive time)."""
        n0 = len(self.c.trajectories)
        st = self.c.wait_status(self.c.publish_goal_point(*GOAL), timeout=timeout)
        if st is None or not st.accepted:
            raise Failure(f"goal point {GOAL} not accepted: {st}")
        if not self.c.wait_until(lambda: len(self.c.trajectories) > n0, timeout):
            raise Failure("no /cdmp/trajectory after the accepted goal point")
        t_rx, msg = self.c.trajectories[n0]
        return msg, st.values, t_rx

    def record_live(self, t0: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """(times since t0, l_upper_arm distances) of /cdmp/link_distances between t0 and t0 + duration
        (monotonic s), each sample at the instant it was taken in the bridge (its header stamp on the
        system clock, same host), not when this process got to it."""
        end = t0 + duration
        wait(lambda: time.monotonic() >= end, duration + 5.0, "the end of the live motion")
        off = time.time_ns() - time.monotonic_ns()
        rows = [(t, d[LINK]) for t, d in (((stamp - off) / 1e9 - t0, d) for _, stamp, d in list(self.samples))
                if 0.0 <= t <= duration and LINK in d]
        if len(rows) < 10:
            raise Failure(f"only {len(rows)} /cdmp/link_distances samples of {LINK} during the live motion")
        a = np.array(rows)
        return a[:, 0], a[:, 1]

    def rollout(self, traj: Any, settle: float, stride: int = 10) -> dict[str, Any]:
        req = self.ExecuteRollout.Request()
        req.scene, req.trajectory, req.settle_time = "empty", traj, float(settle)
        req.sample_stride, req.release_ball = stride, False
        r = self.call(self.srv_rollout, req, 120.0)
        if not r.success:
            raise Failure(f"/sim/execute_rollout: {r.message}")
        n = len(r.joint_names)
        return {"dt": r.dt, "joints": list(r.joint_names),
                "positions": np.array(r.positions).reshape(-1, n),
                "ee_path": np.array([[p.x, p.y, p.z] for p in r.ee_path]),
                "min_link_distance": r.min_link_distance, "limit_violations": int(r.limit_violations),
                "max_limit_violation": r.max_limit_violation, "tracking_rmse": r.tracking_rmse,
                "wall_time": r.wall_time, "sim_time": r.sim_time}


def trajectory_msg(names: list[str], d: dict[str, Any]) -> Any:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    m = JointTrajectory()
    m.joint_names = list(names)
    for t, p, v, a in zip(d["times"], d["positions"], d["velocities"], d["accelerations"]):
        ns = int(round(t * 1e9))
        m.points.append(JointTrajectoryPoint(positions=[float(x) for x in p], velocities=[float(x) for x in v],
                                             accelerations=[float(x) for x in a],
                                             time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
    return m


def traj_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    return t, np.array([list(p.positions) for p in msg.points])


def floats(s: str) -> list[float]:
    return [float(x) for x in s.strip("[]() ").split(",")]


# -- replay of measured postures in pybullet: per-link distance along a rollout ------------------------
def hull_distances(board: dict[str, Any], names: list[str], positions: np.ndarray) -> np.ndarray:
    """l_upper_arm convex-hull distance to the board at each measured posture (rollout samples)."""
    from sim_bridge.config import ObstacleSpec, load_robot
    from sim_bridge.plant import Plant
    from sim_bridge.scene import Scene

    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    plant = Plant(cfg)
    try:
        scene = Scene(plant)
        scene.add_obstacle(ObstacleSpec(BOARD_OID, "box", tuple(board["size"]), tuple(board["position"]),  # type: ignore[arg-type]
                                        tuple(board["orientation"]), (0.2, 0.6, 0.9, 0.6)))  # type: ignore[arg-type]
        idx = [list(cfg.active_joints).index(j) for j in names]
        out = np.empty(len(positions))
        for k, qa in enumerate(positions):
            q = plant.home.copy()
            q[plant.active_dofs[idx]] = qa
            plant.reset(q)
            out[k] = scene.link_distances([LINK], 0.5)[0].distance
        return out
    finally:
        plant.close()


def ee_of(names: list[str], q_active: np.ndarray) -> list[float]:
    """End-effector position (pybullet FK) at the active-joint posture ``q_active``."""
    from sim_bridge.config import load_robot
    from sim_bridge.plant import Plant

    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    plant = Plant(cfg)
    try:
        q = plant.home.copy()
        q[plant.active_dofs[[list(cfg.active_joints).index(j) for j in names]]] = q_active
        plant.reset(q)
        return [float(v) for v in plant.ee_position()]
    finally:
        plant.close()


# -- plots ---------------------------------------------------------------------------------------------
ONLINE = "online closed loop (bridge distances, compensated)"
ONLINE_RAW = "online, distances as measured, 50 Hz (contrast)"


def plot_distances(path: Path, live: dict[str, tuple[np.ndarray, np.ndarray]],
                   replay: dict[str, tuple[np.ndarray, np.ndarray]], factor: float) -> None:
    """Left: every live distance record (and replays); right: the same around the influence
    distance after contact, where ripple and chatter show."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, az) = plt.subplots(1, 2, figsize=(13, 4.8), dpi=110, gridspec_kw={"width_ratios": [1.4, 1]})
    colors = {"without coupling": "tab:blue", "with link coupling (Eq. 12)": "tab:red",
              f"field x{factor:g} (CDMP)": "tab:orange", ONLINE: "tab:green", ONLINE_RAW: "tab:purple"}
    for k, (t, d) in live.items():
        ax.plot(t, d * 100, color=colors.get(k, "k"), lw=2, label=f"{k}: live /cdmp/link_distances")
    for k, (t, d) in replay.items():
        ax.plot(t, d * 100, color=colors.get(k, "k"), lw=1, ls="--", label=f"{k}: execute_rollout, replayed")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.axhline(-1.37, color="tab:blue", lw=0.6, ls=":", label="paper, without: -1.37 cm")
    ax.axhline(1.03, color="tab:red", lw=0.6, ls=":", label="paper, with: +1.03 cm")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{LINK} to board, signed [cm]")
    ax.set_title("Reaching with link avoidance in pybullet: upper arm (convex hull) to board", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6.5, loc="upper right")
    influence = link_influence()
    for k in (ONLINE, ONLINE_RAW, "with link coupling (Eq. 12)"):
        if k not in live:
            continue
        t, d = live[k]
        p2p, t_c = ripple(t, d, influence)
        rip, _ = ripple(t, d, influence, SETTLE_S)
        if t_c is None:
            continue
        sel = t >= t_c - 0.2
        az.plot(t[sel], d[sel] * 1000, color=colors[k], lw=1.6, marker=".", ms=2.5,
                label=f"{k}: ripple {rip * 1000:.2f} mm (from {SETTLE_S:g} s after contact), "
                      f"{p2p * 1000:.2f} mm from contact")
        az.axvline(t_c + SETTLE_S, color=colors[k], lw=0.6, ls=":")
    az.axhline(influence * 1000, color="k", lw=0.8, ls="--", label=f"influence distance {influence * 1000:g} mm")
    az.set_xlabel("time [s]")
    az.set_ylabel("distance [mm]")
    az.set_title("After first contact with the influence zone (100 Hz samples; dotted: ripple window)", fontsize=10)
    az.grid(alpha=0.3)
    az.legend(fontsize=6.5, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_strong(path: Path, joint: str, dt: float, cdmp: np.ndarray, dmp: np.ndarray,
                lo: float, hi: float, stop: float, t_ref: tuple[np.ndarray, np.ndarray] | None,
                factor: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    ax.plot(np.arange(len(dmp)) * dt, dmp, color="tab:blue", lw=2, label="plain DMP, measured in pybullet")
    ax.plot(np.arange(len(cdmp)) * dt, cdmp, color="tab:red", lw=2, label="CDMP (node), measured in pybullet")
    if t_ref is not None:
        ax.plot(t_ref[0], t_ref[1], color="tab:red", lw=0.8, ls="--", label="CDMP (node), reference")
    for v, lab in ((lo, "CDMP limits"), (hi, None)):
        ax.axhline(v, color="k", ls="--", lw=1, label=lab)
    for v, lab in ((lo - stop, f"hard stops (limits +- {stop:g} rad)"), (hi + stop, None)):
        ax.axhline(v, color="grey", ls=":", lw=1, label=lab)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{joint} [rad]")
    ax.set_title(f"Field x{factor:g}: {joint}, CDMP vs plain DMP (simulator)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# -- the online closed loop -----------------------------------------------------------------------------
def link_influence() -> float:
    """[coupling] link_influence_m of config/robot.toml: the link field acts below this distance."""
    cfg = tomllib.loads((ROOT / "config" / "robot.toml").read_text())
    return float(cfg.get("coupling", {}).get("link_influence_m", 0.01))


# the ripple is measured once the distance has settled: from this long after the first entry
# into the influence zone (the first bounce off the zone is a transient, reported separately)
SETTLE_S = 0.25


def ripple(t: np.ndarray, d: np.ndarray, influence: float,
           settle: float = 0.0) -> tuple[float | None, float | None]:
    """(peak-to-peak of the distance from ``settle`` s after its first entry into the influence
    zone to the end of the record, time of that entry); (None, None) when the link never entered
    the zone."""
    inside = np.nonzero(d < influence)[0]
    if len(inside) == 0:
        return None, None
    k = int(inside[0])
    sel = t >= t[k] + settle
    if not sel.any():
        return None, float(t[k])
    return float(d[sel].max() - d[sel].min()), float(t[k])


class CpuLoad:
    """``n`` CPU-bound processes (``while True: pass``) for the lifetime of the context."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> "CpuLoad":
        for _ in range(self.n):
            self.procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        return self

    def __exit__(self, *exc: Any) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait(5.0)


def board_near_home(clearance: float) -> dict[str, Any]:
    """A board ``clearance`` m from the upper arm's convex hull at home (the latency stimulus)."""
    from sim_bridge.client import ARM_JOINTS, HOME

    b = board_in_sim([HOME[ARM_JOINTS.index(j)] for j in ARM_JOINTS], -clearance)
    b["source"] = f"sim: {clearance * 100:.1f} cm from the {LINK} convex hull at home"
    return b


def start_online_node(procs: Procs, rig: Rig, cdmp_bin: str, logs: Path, tag: str, keys: dict[str, str]) -> str:
    name = f"node_{tag}"
    procs.start(name, [cdmp_bin, "node", "--config",
                       str(node_config(logs / f"{name}.toml", mode="online", keys=keys))])
    if not rig.c.wait_connected(60.0) or not rig.c.wait_ready(60.0):
        procs.check()
        raise Failure(f"the online-mode node ({tag}) did not come up")
    return name


def online_reach(rig: Rig, procs: Procs, cdmp_bin: str, logs: Path, board: dict[str, Any], names: list[str],
                 duration: float, settle: float, tag: str, keys: dict[str, str]) -> dict[str, Any]:
    """The node in online mode (link coupling from the bridge's live distances), the reaching goal:
    what the bridge measured, the node's counts and every streamed point checked."""
    from sim_bridge.client import ARM_JOINTS, HOME

    c = rig.c
    node = start_online_node(procs, rig, cdmp_bin, logs, tag, keys)
    try:
        rig.reset_home(ARM_JOINTS, HOME)
        rig.publish_board(board)
        n_st = len(c.statuses)
        n_tr = len(c.trajectories)
        st_on = c.wait_status(c.publish_goal_point(*GOAL), timeout=10.0, final=False)
        if st_on is None or not st_on.accepted:
            raise Failure(f"online goal point not accepted: {st_on}")
        if st_on.values.get("link_coupling") != "on":
            raise Failure(f"the online motion started without link coupling (no fresh bridge distances): {st_on}")
        # the motion starts with its first segment (a new node's first sample can come late)
        wait(lambda: len(c.trajectories) > n_tr, 10.0, "the first segment of the online motion")
        t_go = c.trajectories[n_tr][0]
        fin = wait(lambda: next((x for x in c.statuses[n_st:] if x.values.get("online") == "finished"), None),
                   duration + 15.0, "the online motion to finish")
        t_on, d_on = rig.record_live(t_go, max(time.monotonic() - t_go, duration) + settle)
        wait(lambda: rig.active_q(names) is not None, 5.0, "final /joint_states")
        qf = rig.active_q(names)
        assert qf is not None
        segs = [(t, m) for t, m in c.trajectories[n_tr:]]
        # every streamed segment (receive time, stamp, points) and the live distances, for diagnostics
        (logs / f"{tag}_segments.json").write_text(json.dumps({
            "t_go": t_go, "offset_ns": time.time_ns() - time.monotonic_ns(),
            "segments": [{"rx": t, "stamp_ns": m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                          "t": [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in m.points],
                          "q": [list(p.positions) for p in m.points]} for t, m in segs],
            "distances": [[float(x), float(y)] for x, y in zip(t_on, d_on)]}))
        pts = np.array([list(p.positions) for _, m in segs for p in m.points])
        lo_c, hi_c = np.array(LOWER_OF(names)), np.array(UPPER_OF(names))
        rip, t_contact = ripple(t_on, d_on, link_influence(), SETTLE_S)
        p2p, _ = ripple(t_on, d_on, link_influence())
        gaps = np.diff([t for t, _ in segs]) if len(segs) > 1 else np.zeros(1)
        ee = ee_of(names, qf)
        return {
            "trace": (t_on, d_on),
            "link_distance_m": float(np.median(d_on[-10:])),
            "link_distance_min_m": float(d_on.min()),
            "ripple_m": rip,
            "peak_to_peak_after_contact_m": p2p,
            "contact_s": t_contact,
            "stale_events": int(fin.values.get("stale_events", -1)),
            "segments": len(segs),
            "segments_matched_to_joint_states": int(fin.values.get("segments_matched_to_joint_states", -1)),
            "segment_interval_max_ms": float(gaps.max() * 1e3),
            "points": int(len(pts)),
            "points_outside_limits": int(np.sum(np.any((pts < lo_c) | (pts > hi_c), axis=1))) if len(pts) else 0,
            "points_finite": bool(np.all(np.isfinite(pts))),
            "ee_final": [round(v, 5) for v in ee],
            "ee_error_m": float(np.linalg.norm(np.array(ee) - np.array(GOAL))),
            "node_config": {k: v for k, v in keys.items()},
        }
    finally:
        procs.stop(node)


def measure_loop_latency(rig: Rig, procs: Procs, cdmp_bin: str, logs: Path, trials: int,
                         clearance: float = 0.005) -> dict[str, Any]:
    """Loop latency, stimulus to response: the arm at rest at home under a running online motion
    (goal = home, so its segments are constant); a board appears ``clearance`` inside the link's
    influence zone. From the stamp of the bridge's first distance sample with the board in the zone
    (the simulated instant, on the system clock) to the arrival of the first segment whose points
    react to it (a nonzero acceleration), received here on the same host as the bridge."""
    from sim_bridge.client import ARM_JOINTS, HOME
    from visualization_msgs.msg import Marker

    c = rig.c
    influence = link_influence()
    board = board_near_home(clearance)
    node = start_online_node(procs, rig, cdmp_bin, logs, "latency", {"duration_s": "0.5"})
    off = time.time_ns() - time.monotonic_ns()     # system clock - monotonic clock [ns]
    lat: list[float] = []
    missed = 0
    try:
        for i in range(trials):
            # every trial from home at rest, so that the board is `clearance` away and the
            # segments before the stimulus are constant (zero accelerations)
            rig.reset_home(ARM_JOINTS, HOME, settle=0.05)
            n_st, n_tr = len(c.statuses), len(c.trajectories)
            st = c.wait_status(c.publish_goal(ARM_JOINTS, list(HOME)), timeout=5.0, final=False)
            if st is None or not st.accepted:
                raise Failure(f"latency trial {i}: goal not accepted: {st}")
            wait(lambda: len(c.trajectories) > n_tr, 5.0, "the first segment of the latency trial")
            n_s = len(rig.samples)
            rig.publish_board(board)
            (k_s,) = wait(lambda: next(((k,) for k in range(n_s, len(rig.samples))
                                        if rig.samples[k][2].get(LINK, math.inf) < influence), None),
                          5.0, "a distance sample with the board inside the influence zone")
            stamp = rig.samples[k_s][1]

            def response() -> tuple[float] | None:
                for t_rx, m in c.trajectories[n_tr:]:
                    rx_ns = int(t_rx * 1e9) + off
                    if rx_ns > stamp and any(abs(a) > 1e-9 for p in m.points for a in p.accelerations):
                        return ((rx_ns - stamp) / 1e6,)
                return None

            (ms,) = wait(response, 5.0, "a segment reacting to the board")
            lat.append(ms)
            m = board_marker(board)
            m.action = Marker.DELETE
            st = c.wait_status(c.publish_markers([m]), timeout=5.0)
            if st is None or not st.accepted:
                raise Failure(f"latency trial {i}: board delete not accepted: {st}")
            if not c.wait_until(lambda: any(x.values.get("online") == "finished" for x in c.statuses[n_st:]), 5.0):
                missed += 1
    finally:
        procs.stop(node)
    a = np.array(lat)
    return {"loop_latency_p50_ms": float(np.percentile(a, 50)), "loop_latency_p99_ms": float(np.percentile(a, 99)),
            "loop_latency_max_ms": float(a.max()), "loop_latency_trials": len(a),
            "loop_latency_samples_ms": [round(v, 3) for v in lat],
            "loop_latency_unfinished_motions": missed,
            "loop_latency_stimulus": board["source"]}


# -- the experiment ------------------------------------------------------------------------------------
def run(out: Path, domain_id: int, board_kind: str, settle: float, sf: float, only: str = "all",
        cpu_load: int = 0, contrast: bool = True, latency_trials: int = 30,
        online_keys: dict[str, str] | None = None) -> dict[str, Any]:
    t_start = time.monotonic()
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    snaps = out / "logs" / "snapshots"
    snaps.mkdir(exist_ok=True)
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    cdmp_bin = os.environ.get("CDMP_BIN", str(ROOT / "target" / "release" / "cdmp"))
    if not Path(cdmp_bin).exists():
        raise Failure(f"{cdmp_bin} missing: run launch_scripts/setup.sh (cargo build --release)")
    from sim_bridge.client import ARM_JOINTS, HOME

    procs = Procs(logs, env)
    rig: Rig | None = None
    s: dict[str, Any] = {"experiment": "reaching with link obstacle avoidance (paper IV-B, Fig. 4a-b), "
                                       "node + pybullet bridge over DDS",
                         "goal_m": list(GOAL), "ros_domain_id": domain_id}
    try:
        log(f"starting the bridge and the node on ROS_DOMAIN_ID={domain_id} (logs in {logs})")
        procs.start("bridge", bridge_argv(scene="empty", extra_args=["--ros-args", "-p", f"snapshot_dir:={snaps}"]))
        procs.start("node", [cdmp_bin, "node", "--config", str(node_config(logs / "node.toml"))])
        rig = Rig(domain_id)
        c = rig.c
        if not c.wait_connected(60.0):
            procs.check()
            raise Failure("the node's topics did not match within 60 s")
        if not c.wait_ready(90.0):
            procs.check()
            raise Failure("the node did not get the bridge's /joint_states within 90 s")
        procs.check()
        log("node ready; bridge publishing /joint_states")
        if only == "latency":
            procs.stop("node")
            with CpuLoad(cpu_load):
                lat = measure_loop_latency(rig, procs, cdmp_bin, logs, latency_trials)
            s.update(lat)
            s["online_cpu_load_processes"] = cpu_load
            log(f"loop latency: p50 {lat['loop_latency_p50_ms']:.1f} ms, p99 {lat['loop_latency_p99_ms']:.1f} ms, "
                f"max {lat['loop_latency_max_ms']:.1f} ms over {lat['loop_latency_trials']} trials")
            s["wall_time_s"] = round(time.monotonic() - t_start, 1)
            return s

        # 1. uncoupled plan
        rig.reset_home(ARM_JOINTS, HOME)
        t0_msg, st0, _ = rig.plan()
        names = list(t0_msg.joint_names)
        tt0, P0 = traj_arrays(t0_msg)
        duration = float(tt0[-1])
        s["node_status_without"] = st0
        s["node_ee_final_without"] = floats(st0["ee_final"]) if "ee_final" in st0 else None
        s["q_goal_rad"] = P0[-1].tolist()
        s["joints"] = names
        log(f"uncoupled plan: {len(t0_msg.points)} points over {duration:.2f} s, status {st0.get('link_coupling')}")
        time.sleep(duration + 0.5)  # the live bridge tracks it (no board yet)

        # 2. one board for node and bridge
        board = board_in_sim(P0[-1].tolist(), 0.0137) if board_kind == "sim" else board_of_scene()
        s["board"] = board
        log(f"board: {board['source']}: position {np.round(board['position'], 4).tolist()}")

        def online_part() -> tuple[dict[str, Any], dict[str, tuple[np.ndarray, np.ndarray]]]:
            """7. The headline: the node in online mode, its link coupling from the bridge's live
            distances (closed loop), the contrast without latency compensation, the loop latency;
            all next to ``cpu_load`` CPU-bound processes."""
            for name in ("node", "node_strong"):
                procs.stop(name)
            res: dict[str, Any] = {"online_cpu_load_processes": cpu_load}
            traces: dict[str, tuple[np.ndarray, np.ndarray]] = {}
            runs = [("online", ONLINE, dict(online_keys or {}))]
            if contrast:
                runs.append(("online_uncompensated", ONLINE_RAW,
                             {"latency_compensation": "false", "react_to_distances": "false",
                              "stamp_segments": "false"}))
            with CpuLoad(cpu_load):
                for tag, label, keys in runs:
                    r = online_reach(rig, procs, cdmp_bin, logs, board, names, duration, settle, tag, keys)
                    traces[label] = r.pop("trace")
                    res[tag] = r
                    log(f"{label}: final {r['link_distance_m']:+.4f} m, min {r['link_distance_min_m']:+.4f} m, "
                        f"ripple {r['ripple_m']}, stale events {r['stale_events']}, ee error {r['ee_error_m']:.4f} m, "
                        f"{r['points_outside_limits']} of {r['points']} points outside")
                if latency_trials > 0:
                    lat = measure_loop_latency(rig, procs, cdmp_bin, logs, latency_trials)
                    res.update(lat)
                    log(f"loop latency: p50 {lat['loop_latency_p50_ms']:.1f} ms, p99 "
                        f"{lat['loop_latency_p99_ms']:.1f} ms over {lat['loop_latency_trials']} trials")
            o = res["online"]
            res.update({
                "link_distance_with_m_online": o["link_distance_m"],
                "link_distance_min_with_m_online": o["link_distance_min_m"],
                "online_ripple_m": o["ripple_m"],
                "online_ripple_definition": f"peak-to-peak of the live distance from {SETTLE_S} s after the first "
                                            "entry into the influence zone to the end of the record",
                "online_peak_to_peak_after_contact_m": o["peak_to_peak_after_contact_m"],
                "online_stale_events": o["stale_events"],
                "online_points_outside_limits": o["points_outside_limits"],
                "ee_final_online": o["ee_final"],
                "ee_error_online_m": o["ee_error_m"],
                "online_segments": o["segments"],
            })
            if contrast:
                u = res["online_uncompensated"]
                res.update({"link_distance_with_m_online_uncompensated": u["link_distance_m"],
                            "online_ripple_m_uncompensated": u["ripple_m"],
                            "online_peak_to_peak_after_contact_m_uncompensated": u["peak_to_peak_after_contact_m"],
                            "online_stale_events_uncompensated": u["stale_events"]})
            return res, traces

        if only == "online":
            online, traces = online_part()
            s.update(online)
            for k in ("link_distance_with_m_online", "ee_final_online"):
                s[f"paper_{k}"] = PAPER[k]
            s["measured_in"] = ("pybullet (sim bridge): live /cdmp/link_distances of l_upper_arm (convex hull), "
                                "100 Hz; ripple = peak-to-peak after the first entry into the influence zone")
            plot_distances(out / "reach_sim_link_distance.png", traces, {}, sf)
            s["files"] = sorted(p.name for p in out.glob("*.png"))
            s["wall_time_s"] = round(time.monotonic() - t_start, 1)
            return s
        rig.reset_home(ARM_JOINTS, HOME)
        st_obs = rig.publish_board(board)
        s["node_status_obstacles"] = st_obs
        rig.snapshot(out / "snapshot_start.png")

        # 3. live replay of T0 with the board (distance without coupling)
        t0_msg.header.stamp.sec, t0_msg.header.stamp.nanosec = 0, 0
        t_send = time.monotonic()
        rig.pub_traj.publish(t0_msg)
        live: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        live["without coupling"] = rig.record_live(t_send, duration + settle)
        rig.snapshot(out / "snapshot_without_coupling.png")

        # 4. coupled plan, tracked live
        rig.reset_home(ARM_JOINTS, HOME)
        t1_msg, st1, t_rx = rig.plan()
        tt1, P1 = traj_arrays(t1_msg)
        s["node_status_with"] = st1
        log(f"coupled plan: link_coupling={st1.get('link_coupling')}, model distance final "
            f"{st1.get('link_distance_final_m')} m, ee_final {st1.get('ee_final')}")
        live["with link coupling (Eq. 12)"] = rig.record_live(t_rx, float(tt1[-1]) + settle)
        rig.snapshot(out / "snapshot_with_coupling.png")

        def final(tr: tuple[np.ndarray, np.ndarray]) -> float:
            return float(np.median(tr[1][-10:]))

        # 5. rollouts of T0 and T1 in a fresh world
        r0 = rig.rollout(t0_msg, settle)
        r1 = rig.rollout(t1_msg, settle)
        log(f"rollouts: min link distance without {r0['min_link_distance']:+.4f}, with {r1['min_link_distance']:+.4f} m")

        # 6. strong field: node (CDMP) and reach-model (plain DMP), same board
        sf_config = strong_factor()
        procs.stop("node")
        procs.start("node_strong", [cdmp_bin, "node", "--config", str(node_config(logs / "node_strong.toml", sf, STRONG_DT))])
        if not c.wait_connected(60.0) or not c.wait_ready(60.0):
            procs.check()
            raise Failure("the strong-field node did not come up")
        rig.reset_home(ARM_JOINTS, HOME)
        rig.publish_board(board)
        t2_msg, st2, t2_rx = rig.plan()
        tt2, P2 = traj_arrays(t2_msg)
        s["node_status_strong"] = st2
        live[f"field x{sf:g} (CDMP)"] = rig.record_live(t2_rx, float(tt2[-1]) + settle)
        r2 = rig.rollout(t2_msg, settle)
        b = board
        # 7. online mode (the headline): online_part(), after the rollouts below (its latency trials
        # replace the board)
        def reach_model(factor: float, d: Path) -> tuple[dict[str, Any], dict[str, Any]]:
            subprocess.run([cdmp_bin, "reach-model", "--out", str(d), "--config", str(ROOT / "config/robot.toml"),
                            "--board", *[f"{v:.9g}" for v in (*b["position"], *b["orientation"], *b["size"])],
                            "--strong-factor", f"{factor:g}", "--dump-trajectories", "--dump-dt", f"{STRONG_DT:g}",
                            "--duration", f"{duration:g}", "--settle", "1"],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, timeout=120, cwd=str(ROOT))
            return json.loads((d / "summary.json").read_text()), json.loads((d / "trajectories.json").read_text())

        rm, dumps = reach_model(sf, logs / "reach_model")
        r_dmp = rig.rollout(trajectory_msg(dumps["joints"], dumps["strong_dmp"]), settle)
        r_cdmp_model = rig.rollout(trajectory_msg(dumps["joints"], dumps["strong_cdmp"]), settle)
        extreme: dict[str, Any] = {}
        if sf_config != sf:
            # the config's factor (x1000): the CDMP reference is bounded, the plant cannot follow it
            rmx, dx = reach_model(sf_config, logs / f"reach_model_x{sf_config:g}")
            rx_c = rig.rollout(trajectory_msg(dx["joints"], dx["strong_cdmp"]), settle)
            rx_d = rig.rollout(trajectory_msg(dx["joints"], dx["strong_dmp"]), settle)
            Pc_ref = np.array(dx["strong_cdmp"]["positions"])
            lo_, hi_ = np.array(dx["lower"]), np.array(dx["upper"])
            extreme = {
                "factor": sf_config,
                "cdmp_reference_samples_outside_limits": int(np.sum(np.any((Pc_ref < lo_) | (Pc_ref > hi_), axis=1))),
                "dmp_reference_samples_outside_limits": rmx["strong_field_dmp_violations"],
                "cdmp_reference_max_speed_rad_s": float(np.abs(np.array(dx["strong_cdmp"]["velocities"])).max()),
                "cdmp_reference_max_acceleration_rad_s2": float(np.abs(np.array(dx["strong_cdmp"]["accelerations"])).max()),
                "cdmp_reference_max_velocity_ratio": rmx.get("strong_field_max_velocity_ratio"),
                "cdmp_reference_max_acceleration_ratio": rmx.get("strong_field_max_acceleration_ratio"),
                "dmp_reference_max_velocity_ratio": rmx.get("strong_field_dmp_max_velocity_ratio"),
                "cdmp_measured_violations": rx_c["limit_violations"],
                "cdmp_measured_max_violation_rad": rx_c["max_limit_violation"],
                "cdmp_tracking_rmse_rad": rx_c["tracking_rmse"],
                "dmp_measured_violations": rx_d["limit_violations"],
                "dmp_measured_max_violation_rad": rx_d["max_limit_violation"],
            }
        log(f"strong field: violations CDMP (node) {r2['limit_violations']}, CDMP (reach-model) "
            f"{r_cdmp_model['limit_violations']}, plain DMP {r_dmp['limit_violations']}")
        online, traces = online_part()
        live.update(traces)

        # replayed per-link distances along the measured rollouts
        replay = {}
        for k, r in (("without coupling", r0), ("with link coupling (Eq. 12)", r1)):
            replay[k] = (np.arange(len(r["positions"])) * r["dt"], hull_distances(board, r["joints"], r["positions"]))

        # -- summary
        lo, hi = np.array(dumps["lower"]), np.array(dumps["upper"])
        ee1, ee0 = r1["ee_path"][-1], r0["ee_path"][-1]
        goal = np.array(GOAL)
        s.update({
            "link": LINK,
            "link_distance_without_m": final(live["without coupling"]),
            "link_distance_with_m": final(live["with link coupling (Eq. 12)"]),
            "ee_final": ee1.round(5).tolist(),
            "strong_field_cdmp_violations": r2["limit_violations"],
            "strong_field_dmp_violations": r_dmp["limit_violations"],
        })
        s.update({f"paper_{k}": v for k, v in PAPER.items()})
        s.update({
            "measured_in": "pybullet (sim bridge): distances = live /cdmp/link_distances of l_upper_arm "
                           "(convex hull) at the end of the motion (median of the last 10 samples, 50 Hz); "
                           "ee_final and violations from /sim/execute_rollout",
            "link_distance_min_with_m_live": float(live["with link coupling (Eq. 12)"][1].min()),
            "link_distance_without_m_replayed": float(replay["without coupling"][1][-1]),
            "link_distance_with_m_replayed": float(replay["with link coupling (Eq. 12)"][1][-1]),
            "rollout_min_link_distance_all_links_without_m": r0["min_link_distance"],
            "rollout_min_link_distance_all_links_with_m": r1["min_link_distance"],
            "ee_final_without": ee0.round(5).tolist(),
            "ee_error_m": float(np.linalg.norm(ee1 - goal)),
            "ee_error_without_m": float(np.linalg.norm(ee0 - goal)),
            "paper_ee_error_m": float(np.linalg.norm(np.array(PAPER["ee_final"]) - goal)),
            "tracking_rmse_rad": {"without": r0["tracking_rmse"], "with": r1["tracking_rmse"],
                                  "strong_cdmp": r2["tracking_rmse"], "strong_dmp": r_dmp["tracking_rmse"]},
            "model_link_distance_with_m": float(st1["link_distance_final_m"]) if "link_distance_final_m" in st1 else None,
            "model_link_distance_min_with_m": float(st1["link_distance_min_m"]) if "link_distance_min_m" in st1 else None,
            "model_link_distance_without_m": rm["distance_without_m"],
            "model_ee_final_with": floats(st1["ee_final"]) if "ee_final" in st1 else None,
            "model_note": "node/reach-model kinematic model: the upper arm as a capsule of radius 3 cm between "
                          "l_shoulder_3 and l_elbow_1; the simulator measures the link's convex hull",
            "strong_factor": sf,
            "strong_factor_config": sf_config,
            "strong_field_at_config_factor": extreme or None,
            # issue 12: the x1000 CDMP reference within v_max and a_max, measured in the simulator
            "strong_field_max_velocity_ratio": extreme.get("cdmp_reference_max_velocity_ratio"),
            "strong_field_max_acceleration_ratio": extreme.get("cdmp_reference_max_acceleration_ratio"),
            "strong_field_measured_violations": extreme.get("cdmp_measured_violations"),
            "strong_field_measured_max_violation_rad": extreme.get("cdmp_measured_max_violation_rad"),
            "strong_field_tracking_error_rad": extreme.get("cdmp_tracking_rmse_rad"),
            "strong_field_unit": "physics steps (1 kHz) with a measured joint outside the CDMP limits",
            "strong_field_cdmp_max_violation_rad": r2["max_limit_violation"],
            "strong_field_dmp_max_violation_rad": r_dmp["max_limit_violation"],
            "strong_field_cdmp_reach_model_violations": r_cdmp_model["limit_violations"],
            "strong_field_cdmp_reference_min_margin_rad": float(np.min(np.minimum(P2 - lo, hi - P2))),
            "strong_field_dmp_model_violations_samples": rm["strong_field_dmp_violations"],
            "strong_field_cdmp_model_violations_samples": rm["strong_field_cdmp_violations"],
            "strong_field_model_link_distance_m": float(st2["link_distance_final_m"]) if "link_distance_final_m" in st2 else None,
            "strong_field_link_distance_live_m": final(live[f"field x{sf:g} (CDMP)"]),
            **online,
            "ik_q_node_minus_reach_model_rad": float(np.max(np.abs(P0[-1] - np.array(rm["ik_q_rad"])))),
        })
        # plots
        plot_distances(out / "reach_sim_link_distance.png", live, replay, sf)
        Pd, Pc = r_dmp["positions"], r2["positions"]
        ex = [max(float(np.max(lo[i] - Pd[:, i])), float(np.max(Pd[:, i] - hi[i]))) for i in range(len(lo))]
        w = int(np.argmax(ex))
        s["strong_field_plot_joint"] = names[w]
        plot_strong(out / "reach_sim_strong_field.png", names[w], r_dmp["dt"], Pc[:, w], Pd[:, w],
                    float(lo[w]), float(hi[w]), 0.5, (tt2, P2[:, w]), sf)
        # the kinematic model's view of the same board (capsule model; cdmp reach-model --board)
        shutil.copyfile(logs / "reach_model" / "reach_model_distance.png", out / "reach_model_distance_same_board.png")
        s["files"] = sorted(p.name for p in out.glob("*.png"))
        s["wall_time_s"] = round(time.monotonic() - t_start, 1)
        return s
    finally:
        if rig is not None:
            try:
                rig.close()
            except Exception as e:  # noqa: BLE001
                log(f"closing the client: {e}")
        procs.stop_all()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: env, else 100 + pid %% 100)")
    ap.add_argument("--board", choices=("sim", "scene"), default="sim")
    ap.add_argument("--settle", type=float, default=1.0, help="time after the motion before measuring [s]")
    ap.add_argument("--online", action="store_true", help="(kept for old command lines: the online loop always runs)")
    ap.add_argument("--only", choices=("all", "online", "latency"), default="all",
                    help="online: only the online closed loop (with its contrast and latency trials); "
                         "latency: only the loop-latency trials (launch_scripts/bench_loop_latency.sh)")
    ap.add_argument("--cpu-load", type=int, default=0, metavar="N",
                    help="run the online part next to N CPU-bound processes (robustness under load)")
    ap.add_argument("--no-contrast", action="store_true",
                    help="skip the online contrast run without latency compensation")
    ap.add_argument("--online-keys", default="", metavar="K=V,...",
                    help="node.toml values for the online headline run, e.g. horizon_s=0.2 (experiments)")
    ap.add_argument("--latency-trials", type=int, default=30, metavar="N",
                    help="loop-latency trials (board appearing at rest; 0 = none)")
    ap.add_argument("--strong-factor", type=float, default=500.0,
                    help="factor of the very strong field in the simulator (default 500: at robot.toml's 1000 the "
                         "CDMP reference stays inside but is too fast for the plant; that case is reported too)")
    a = ap.parse_args(argv)
    domain = a.domain_id if a.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID") or 100 + os.getpid() % 100)
    out = a.out.resolve()
    out.mkdir(parents=True, exist_ok=True)

    def on_term(signum: int, _frame: Any) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, on_term)
    try:
        keys = dict(kv.split("=", 1) for kv in a.online_keys.split(",") if kv)
        s = run(out, domain, a.board, a.settle, a.strong_factor, a.only, a.cpu_load, not a.no_contrast,
                a.latency_trials, keys)
    except Failure as e:
        log(f"FAILED: {e}")
        return 1
    (out / "summary.json").write_text(json.dumps(s, indent=2) + "\n")
    keys = ("link_distance_without_m", "link_distance_with_m", "ee_final", "strong_field_cdmp_violations",
            "strong_field_dmp_violations") if a.only == "all" else ()
    if a.only != "latency":
        log(f"online closed loop: final distance {s['link_distance_with_m_online']:+.4f} m (paper "
            f"{PAPER['link_distance_with_m']:+.4f}), ripple {s['online_ripple_m']}, "
            f"stale events {s['online_stale_events']}")
    for k in keys:
        log(f"{k}: ours {s[k]}, paper {s['paper_' + k]}")
    log(f"wrote {out / 'summary.json'} ({s['wall_time_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
