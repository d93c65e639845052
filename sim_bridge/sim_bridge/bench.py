"""Measure the bridge: real-time factor of execute_rollout at 1 kHz physics, and the ROS rates.

    python -m sim_bridge.bench [--repeat 5]          # in-process rollouts of the three scenes
    python -m sim_bridge.bench --ros [--seconds 5]   # + a bridge subprocess on a private domain:
                                                     #   /joint_states and /cdmp/link_distances rates,
                                                     #   execute_rollout over DDS (wall time incl. reply)

Prints one table (markdown) and the machine's load average, since the numbers depend on it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import tomllib
from pathlib import Path

import numpy as np

from .config import load_robot, load_scenes, repo_root
from .control import JointTrajectoryData, minimum_jerk_points


def scene_trajectories(scenes_path: Path, active: list[str]) -> dict[str, tuple[JointTrajectoryData, float]]:
    """Per scene: a 2 s minimum-jerk trajectory (100 Hz points) and its settle time."""
    d = tomllib.loads(scenes_path.read_text())
    home = {j: v for j, v in tomllib.loads((scenes_path.parent / "robot.toml").read_text())["home"].items()}

    def q(table: dict[str, float]) -> np.ndarray:
        return np.array([float(table.get(j, home.get(j, 0.0))) for j in active])

    out = {}
    pairs = {"empty": (q({}), q({}) + np.array([0.2, -0.1, 0.2, -0.3, 0.3, 0.2, 0.3]), 0.0),
             "reaching": (q({}), q(d["reaching"]["goal"]), 0.0),
             "ball_drop": (q(d["ball_drop"]["start"]), q(d["ball_drop"]["above_cup"]), 1.0)}
    for name, (q0, q1, settle) in pairs.items():
        tr = minimum_jerk_points(q0, q1, 2.0, 201)
        tr.joint_names = list(active)
        out[name] = (tr, settle)
    return out


def bench_core(repeat: int) -> list[tuple[str, float, float, bool]]:
    from .rollout import Simulation, execute_rollout

    root = repo_root()
    cfg = load_robot(root / "config" / "robot.toml")
    sim = Simulation(cfg, load_scenes(root / "config" / "scenes.toml"))
    rows = []
    for name, (tr, settle) in scene_trajectories(root / "config" / "scenes.toml", list(cfg.active_joints)).items():
        rtf = []
        ok = False
        for _ in range(repeat):
            r = execute_rollout(sim, name, tr, settle_time=settle, sample_stride=10)
            rtf.append(r.sim_time / r.wall_time)
            ok = r.task_success
        rows.append((name, r.sim_time, statistics.median(rtf), ok))
    sim.close()
    return rows


def bench_ros(seconds: float) -> dict[str, float]:
    from builtin_interfaces.msg import Duration
    from cdmp_msgs.msg import LinkDistanceArray
    from cdmp_msgs.srv import ExecuteRollout
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from visualization_msgs.msg import Marker, MarkerArray

    from .testing import BridgeProcess, RosClient, private_domain_id

    dom = private_domain_id(57)
    b = BridgeProcess(dom, namespace="bench", scene="reaching")
    c = RosClient(dom, "bench_client")
    out: dict[str, float] = {}
    try:
        js: list[float] = []
        ld: list[int] = []
        ld_t: list[float] = []
        c.node.create_subscription(JointState, "/bench/joint_states", lambda m: js.append(time.monotonic()), 100)
        def on_ld(m: LinkDistanceArray) -> None:
            ld_t.append(time.monotonic())
            ld.append(len(m.distances))

        c.node.create_subscription(LinkDistanceArray, "/bench/cdmp/link_distances", on_ld, 100)
        pub = c.node.create_publisher(MarkerArray, "/bench/cdmp/obstacles", 10)
        c.wait_for(lambda: len(js) > 10 and pub.get_subscription_count() > 0, 60.0, "bridge up")
        # one extra obstacle from the topic: 4 links x 2 obstacles = 8 distances per message
        m = Marker(ns="bench", id=1, type=Marker.SPHERE, action=Marker.ADD)
        m.header.frame_id = "world"
        m.pose.position.x, m.pose.position.y, m.pose.position.z = 0.3, 0.25, 0.7
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 0.05
        pub.publish(MarkerArray(markers=[m]))
        c.spin_for(1.0)
        for lst in (js, ld, ld_t):
            lst.clear()
        c.spin_for(seconds)
        out["joint_states_hz"] = (len(js) - 1) / (js[-1] - js[0])
        out["link_distances_hz"] = (len(ld_t) - 1) / (ld_t[-1] - ld_t[0])
        out["distances_per_msg"] = float(statistics.median(ld))
        cli = c.node.create_client(ExecuteRollout, "/bench/sim/execute_rollout")
        scenes = scene_trajectories(repo_root() / "config" / "scenes.toml",
                                    list(load_robot(repo_root() / "config" / "robot.toml").active_joints))
        tr, settle = scenes["ball_drop"]
        msg = JointTrajectory(joint_names=tr.joint_names)
        for t, p, v, a in zip(tr.times, tr.positions, tr.velocities, tr.accelerations):  # type: ignore[arg-type]
            msg.points.append(JointTrajectoryPoint(
                positions=p.tolist(), velocities=v.tolist(), accelerations=a.tolist(),
                time_from_start=Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9)))))
        walls, inside = [], []
        for _ in range(3):
            t0 = time.monotonic()
            r = c.call(cli, ExecuteRollout.Request(scene="ball_drop", trajectory=msg, settle_time=settle,
                                                   sample_stride=10, release_ball=True), 60.0)
            walls.append(r.sim_time / (time.monotonic() - t0))
            inside.append(r.sim_time / r.wall_time)
        out["rollout_rtf_service_roundtrip"] = statistics.median(walls)
        out["rollout_rtf_in_worker"] = statistics.median(inside)
        out["rollout_task_success"] = float(r.task_success)
    finally:
        c.close()
        b.stop()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--ros", action="store_true")
    ap.add_argument("--seconds", type=float, default=5.0)
    a = ap.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f} (cores: {os.cpu_count()})")
    print(f"| scene | simulated [s] | real-time factor (median of {a.repeat}) | task success |")
    print("|---|---|---|---|")
    for name, sim_t, rtf, ok in bench_core(a.repeat):
        print(f"| {name} | {sim_t:.2f} | {rtf:.1f}x | {ok} |")
    if a.ros:
        for k, v in bench_ros(a.seconds).items():
            print(f"{k}: {v:.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
