"""The cdmp node on another URDF arm, end to end in the simulator (`node_demo.sh --robot panda|iiwa`).

Starts the sim bridge with `config/robots/<robot>.toml` (scene "empty") and the node with
`config/nodes/<robot>.toml` on a private ROS_DOMAIN_ID, then, as a ROS user would:

1. a joint goal (all 7 joints);
2. a Cartesian goal on /cdmp/goal_point (solved by the node's IK inside the limits); the measured
   end-effector error is `ee_error_m`;
3. an obstacle (/cdmp/obstacles, also taken by the bridge): a box placed where the plain plan of the
   next goal passes `--obstacle-clearance` from it (computed here in a kinematic copy of the scene),
   the goal planned once with the link field off (`kinematics.link_field_factor` = 0, set over the
   parameter service: the contrast) and once with it on;
4. new limits narrowing joint 1, a goal outside them (refused) and one inside.

Every trajectory received is checked (joint names, finite values, inside the URDF limits and the
active ones, velocity limits between points, the joint_trajectory_controller rules) and the
measured joint states and link distances are recorded. Writes `DIR/summary.json`,
`DIR/trajectories.json` and `DIR/snapshot.png` (pybullet's renderer, at the Cartesian goal, with
the obstacle).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import threading
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.config import ObstacleSpec, RobotConfig, load_robot, repo_root
from sim_bridge.robots import urdf_limits
from sim_bridge.testing import Processes, bridge_argv, new_domain_id, ros_env_for, wait_for
from sim_bridge.trajchecks import trajectory_violations

ROOT = repo_root()
CAMERA: dict[str, dict[str, Any]] = {
    "panda": dict(target=(0.35, 0.0, 0.35), distance=1.6, yaw=50.0, pitch=-25.0),
    "iiwa": dict(target=(0.35, 0.0, 0.5), distance=1.9, yaw=50.0, pitch=-25.0)}


def log(msg: str) -> None:
    print(f"[robot_demo] {msg}", flush=True)


class Recorder:
    """/joint_states and /cdmp/link_distances as the bridge publishes them."""

    def __init__(self, joints: list[str]) -> None:
        self.joints = joints
        self.lock = threading.Lock()
        self.q: np.ndarray | None = None
        self.min_distance = math.inf
        self.q_at_min: np.ndarray | None = None
        self.recording = False

    def subscribe(self, node: Any) -> None:
        """On the client's node, before it spins."""
        from cdmp_msgs.msg import LinkDistanceArray
        from sensor_msgs.msg import JointState

        node.create_subscription(JointState, "/joint_states", self._js, 50)
        node.create_subscription(LinkDistanceArray, "/cdmp/link_distances", self._ld, 50)

    def _js(self, m: Any) -> None:
        idx = {n: i for i, n in enumerate(m.name)}
        if all(j in idx for j in self.joints):
            with self.lock:
                self.q = np.array([m.position[idx[j]] for j in self.joints])

    def _ld(self, m: Any) -> None:
        if self.recording and m.distances:
            d = min(x.distance for x in m.distances)
            with self.lock:
                if d < self.min_distance:
                    self.min_distance, self.q_at_min = d, None if self.q is None else self.q.copy()

    def positions(self) -> np.ndarray:
        with self.lock:
            assert self.q is not None
            return self.q.copy()


def planning_limits(robot_toml: Path, cfg: RobotConfig, joints: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The URDF's position limits of `joints` and the velocity limits the node plans with
    (`[kinematic_limits]`: velocity.<joint>, else the URDF's below the placeholder, else the default)."""
    kin = tomllib.loads(robot_toml.read_text())["kinematic_limits"]
    lo, hi, urdf_v = urdf_limits(cfg.urdf, joints)
    v = []
    for j, uv in zip(joints, urdf_v):
        dflt = uv if uv < kin.get("urdf_velocity_placeholder", 1000.0) else kin["default_velocity"]
        v.append(float(kin.get("velocity", {}).get(j, dflt)))
    return lo, hi, np.array(v)


def last_status_float(statuses: list[Any], key: str) -> float | None:
    """The value ``key`` of the latest status that has it, as a float (None: none has it, or not a number)."""
    for s in reversed(statuses):
        if key in s.values:
            try:
                return float(s.values[key])
            except ValueError:
                return None
    return None


def place_box(sim: Any, cfg: RobotConfig, q_start: np.ndarray, q_goal: np.ndarray, clearance: float) -> ObstacleSpec:
    """A 6 cm box whose nearest face is `clearance` from the monitored links along the plain plan
    (the straight joint-space line the planner imitates, checked every 2 %), beside the link that
    comes closest to a point 10 cm off the path's midpoint posture."""
    pl = sim.plant
    q_mid = 0.5 * (q_start + q_goal)
    pl.reset(pl.full_from_active(q_mid))
    # the forearm-ish monitored link at mid path, pushed sideways (horizontally, away from the base)
    link = cfg.monitored_links[len(cfg.monitored_links) // 2]
    p = np.asarray(pl.link_pose(pl.link_index[link])[0])
    d = np.array([p[0], p[1], 0.0])
    d = d / (np.linalg.norm(d) + 1e-12)
    size = (0.06, 0.06, 0.06)

    def clearance_at(offset: float) -> float:
        sim.scene.delete_all()
        spec = ObstacleSpec(id="demo/1", shape="box", size=size, position=tuple((p + offset * d).tolist()))
        sim.scene.add_obstacle(spec)
        best = math.inf
        for s in np.linspace(0.0, 1.0, 51):
            sm = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
            pl.reset(pl.full_from_active(q_start + sm * (q_goal - q_start)))
            best = min(best, sim.scene.min_link_distance([pl.link_index[l] for l in cfg.monitored_links], 1.0))
        return best

    lo, hi = 0.0, 0.5
    for _ in range(30):  # bisection on the offset: clearance grows with it
        mid = 0.5 * (lo + hi)
        if clearance_at(mid) < clearance:
            lo = mid
        else:
            hi = mid
    clearance_at(hi)
    sim.scene.delete_all()
    return ObstacleSpec(id="demo/1", shape="box", size=size, position=tuple((p + hi * d).tolist()))


@dataclass
class Limits:
    """The limits every received trajectory is checked against (``lower``/``upper``: the active
    ones, narrowed by step 4)."""

    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray
    urdf_lower: np.ndarray
    urdf_upper: np.ndarray


@dataclass
class Demo:
    """The running demo: the client, the recorder, the mode, the limits and what was recorded."""

    client: Any                     # sim_bridge.client.CdmpClient
    rec: Recorder
    joints: list[str]
    mode: str
    limits: Limits
    records: list[dict[str, Any]] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)

    def goal(self, kind: str, send: Callable[[], Any], expect_ok: bool = True, settle: float = 0.6) -> dict[str, Any]:
        """Publishes a goal (``send()`` returns its stamp), waits for the node's answer and, when
        accepted, for the motion's end; checks every trajectory received and records the step."""
        client, rec = self.client, self.rec
        n0 = len(client.trajectories)
        q0 = rec.positions()
        stamp = send()
        st = client.wait_status(stamp, timeout=10.0)
        r: dict[str, Any] = {"step": kind, "accepted": bool(st and st.accepted), "message": st.message if st else None}
        if not expect_ok:
            log(f"{kind}: {'refused' if not r['accepted'] else 'ACCEPTED'}: {r['message']}")
            self.records.append(r)
            return r
        if not r["accepted"]:
            raise RuntimeError(f"{kind} refused: {r['message']}")
        if self.mode == "online":  # segments until the motion's 'finished' status
            key = f"{stamp.sec}.{stamp.nanosec:09d}"

            def done() -> bool:
                return any(x.values.get("stamp") == key and x.values.get("online") == "finished"
                           for x in list(client.statuses))

            wait_for(done, 30.0, f"the end of the online motion of {kind}")
            time.sleep(0.1)
        else:
            wait_for(lambda: len(client.trajectories) > n0, 10.0, f"the trajectory of {kind}")
        segs = [t for _, t in client.trajectories[n0:]]
        bad = []
        lim = self.limits
        for i, traj in enumerate(segs):
            last = i == len(segs) - 1
            bad += [f"segment {i}: {b}" for b in trajectory_violations(
                traj, self.joints, lim.lower, lim.upper, lim.vmax, lim.urdf_lower, lim.urdf_upper, rest_at_end=last)]
        first = np.asarray(segs[0].points[0].positions)
        if np.max(np.abs(first - q0)) > 2e-3:
            bad.append(f"first point {np.max(np.abs(first - q0)):.4f} rad from the measured state")
        self.violations.extend(f"{kind}: {b}" for b in bad)
        final = np.asarray(segs[-1].points[-1].positions)
        wait_for(lambda: np.max(np.abs(rec.positions() - final)) < 2e-3, 10.0, f"the robot at the end of {kind}")
        time.sleep(settle)
        q = rec.positions()
        pts = [list(p.positions) for t in segs for p in t.points]
        r.update(trajectories=len(segs), points=len(pts), final=final.tolist(), measured=q.tolist(),
                 tracking_error_rad=float(np.max(np.abs(q - final))), violations=bad, positions=pts)
        self.records.append(r)
        log(f"{kind}: {len(segs)} trajector{'y' if len(segs) == 1 else 'ies'}, {len(pts)} points, "
            f"measured final within {r['tracking_error_rad'] * 1e3:.2f} mrad, {len(bad)} violations")
        return r


def cartesian_goal(demo: Demo, target: np.ndarray, fk: Callable[[np.ndarray], np.ndarray],
                   summary: dict[str, Any]) -> None:
    """2. A Cartesian goal: the measured end effector's distance from ``target``."""
    demo.goal("cartesian goal", lambda: demo.client.publish_goal_point(*target.tolist()))
    ee = fk(demo.rec.positions())
    summary["cartesian_goal_m"] = target.tolist()
    summary["ee_measured_m"] = ee.tolist()
    summary["ee_error_m"] = float(np.linalg.norm(ee - target))
    log(f"cartesian goal {np.round(target, 4).tolist()}: measured end effector "
        f"{summary['ee_error_m'] * 100:.2f} cm away")


def obstacle_contrast(demo: Demo, params: Any, box: ObstacleSpec, q_start: np.ndarray,
                      q_goal: np.ndarray) -> tuple[dict[str, Any], dict[str, np.ndarray | None]]:
    """3. The goal past the box planned with the link field off (the contrast) and on: the smallest
    measured and model link distances of each, and the measured posture closest to the box."""
    from sim_bridge.client import marker

    client, rec, joints = demo.client, demo.rec, demo.joints
    st = client.wait_status(client.publish_markers([marker("demo", 1, "cube", box.position, box.size)]), 10.0)
    if not (st and st.accepted):
        raise RuntimeError(f"obstacle refused: {st.message if st else None}")
    factor = params.get("kinematics.link_field_factor")[0]
    res: dict[str, Any] = {}
    closest: dict[str, np.ndarray | None] = {}
    for label, f in (("plain", 0.0), ("coupled", factor)):
        ok = params.set("kinematics.link_field_factor", float(f))
        if not ok.successful:
            raise RuntimeError(ok.reason)
        demo.goal(f"back to the start ({label})", lambda: client.publish_goal(joints, q_start.tolist()))
        rec.min_distance, rec.recording = math.inf, True
        demo.goal(f"goal past the obstacle ({label})", lambda: client.publish_goal(joints, q_goal.tolist()))
        rec.recording = False
        closest[label] = rec.q_at_min
        res[label] = {"measured_min_link_distance_m": rec.min_distance,
                      "model_min_link_distance_m": last_status_float(client.statuses, "link_distance_min_m")}
        log(f"{label} (link_field_factor {f}): smallest measured link distance {rec.min_distance * 100:.2f} cm")
    return res, closest


def new_limits(demo: Demo, summary: dict[str, Any]) -> None:
    """4. New limits narrowing joint 1: a goal outside them (refused), one inside."""
    client, lim = demo.client, demo.limits
    j1 = demo.joints[0]
    lo, hi = float(demo.rec.positions()[0] - 0.3), float(demo.rec.positions()[0] + 0.3)
    lo, hi = max(lo, lim.lower[0] + 0.01), min(hi, lim.upper[0] - 0.01)
    st = client.wait_status(client.publish_limits([j1], [lo], [hi]), 10.0)
    if not (st and st.accepted):
        raise RuntimeError(f"limits refused: {st.message if st else None}")
    lim.lower[0], lim.upper[0] = lo, hi
    r = demo.goal("goal outside the new limits", lambda: client.publish_goal([j1], [hi + 0.2]), expect_ok=False)
    summary["outside_new_limits_refused"] = not r["accepted"]
    demo.goal("goal inside the new limits", lambda: client.publish_goal([j1], [hi - 0.05]))


def run(robot: str, out: Path, mode: str, clearance: float) -> int:
    """The demo on ``robot`` ("panda" | "iiwa"); writes ``out``/summary.json, trajectories.json,
    snapshot.png; 0 when the end effector, the checks and the refusal came out right."""
    from sim_bridge.client import CdmpClient, Params
    from sim_bridge.rollout import Simulation
    from sim_bridge.snapshot import render, write_png

    out.mkdir(parents=True, exist_ok=True)
    robot_toml = ROOT / "config" / "robots" / f"{robot}.toml"
    node_toml = ROOT / "config" / "nodes" / f"{robot}.toml"
    cfg = load_robot(robot_toml)
    joints = list(cfg.active_joints)
    lower = np.array([cfg.limits[j][0] for j in joints])
    upper = np.array([cfg.limits[j][1] for j in joints])
    urdf_lower, urdf_upper, vmax = planning_limits(robot_toml, cfg, joints)
    home = np.array([cfg.home_of(j) for j in joints])

    domain = int(os.environ.get("ROS_DOMAIN_ID", new_domain_id()))
    env = ros_env_for(domain)
    procs = Processes(out, env)
    summary: dict[str, Any] = {"robot": robot, "mode": mode, "ros_domain_id": domain, "joints": joints}
    demo: Demo | None = None
    kin_sim = Simulation(cfg)  # a kinematic copy: FK, obstacle placement, the snapshot
    pl = kin_sim.plant

    def fk(q: np.ndarray) -> np.ndarray:
        return np.asarray(pl.fk(pl.full_from_active(q))[0])

    cbin = os.environ.get("CDMP_BIN", str(ROOT / "target" / "release" / "cdmp"))
    client = None
    try:
        log(f"ROS_DOMAIN_ID={domain}; bridge {robot_toml.name}, node {node_toml.name}; logs in {out}")
        bridge = procs.start("bridge", bridge_argv(config=str(robot_toml)))
        node = procs.start("node", [cbin, "node", "--config", str(node_toml), "--ros-args", "-p", f"node.mode:={mode}"])
        rec = Recorder(joints)
        client = CdmpClient(domain_id=domain, name="robot_demo", setup=rec.subscribe)
        if not client.wait_connected(timeout=60.0) or not client.wait_ready(timeout=60.0):
            raise RuntimeError("the node or the bridge did not come up\n" + node.output() + bridge.output())
        wait_for(lambda: rec.q is not None, 30.0, "/joint_states of the bridge")
        params = Params(client, "/cdmp/cdmp")
        demo = Demo(client, rec, joints, mode, Limits(lower.copy(), upper.copy(), vmax, urdf_lower, urdf_upper))
        # 1. a joint goal
        qj = np.clip(home + np.array([0.6, 0.3, -0.4, 0.35, 0.3, -0.3, 0.5]), lower + 0.05, upper - 0.05)
        demo.goal("joint goal", lambda: client.publish_goal(joints, qj.tolist()))
        # 2. a Cartesian goal: a point the arm reaches at a posture inside the limits
        qc = np.clip(home + np.array([-0.5, 0.25, 0.3, 0.3, -0.2, -0.2, 0.0]), lower + 0.05, upper - 0.05)
        target = fk(qc)
        cartesian_goal(demo, target, fk, summary)
        # 3. an obstacle near the plain path of the next goal, and the contrast without the field
        q_start = rec.positions()
        q_goal = qj
        box = place_box(kin_sim, cfg, q_start, q_goal, clearance)
        summary["obstacle"] = {"centre_m": box.position, "size_m": box.size,
                               "plain_path_clearance_m_in_kinematic_copy": clearance}
        res, closest = obstacle_contrast(demo, params, box, q_start, q_goal)
        summary["obstacle"].update(res)
        # the snapshot: the coupled pass at its closest approach to the box; the Cartesian goal in green
        kin_sim.scene.add_obstacle(box)
        t = target.tolist()
        kin_sim.scene.add_obstacle(ObstacleSpec(id="demo/goal", shape="sphere", size=(0.03, 0.03, 0.03),
                                                position=(t[0], t[1], t[2]), color=(0.1, 0.8, 0.2, 1.0)))
        q_snap = closest.get("coupled")
        pl.reset(pl.full_from_active(q_goal if q_snap is None else q_snap))
        write_png(out / "snapshot.png", render(pl.cid, **CAMERA[robot]))
        # 4. new limits on joint 1
        new_limits(demo, summary)
        summary["trajectories_checked"] = sum(r.get("trajectories", 0) for r in demo.records)
        summary["violations"] = demo.violations
        summary["node_alive"] = node.alive()
        summary["bridge_alive"] = bridge.alive()
        log(f"{summary['trajectories_checked']} trajectories checked, {len(demo.violations)} violations; "
            f"ee_error_m {summary['ee_error_m']:.4f}")
    finally:
        if client is not None:
            client.close()
        procs.stop_all()
        kin_sim.plant.close()
        records = demo.records if demo is not None else []
        (out / "trajectories.json").write_text(json.dumps(records, indent=1))
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
    violations = demo.violations if demo is not None else []
    ok = summary.get("ee_error_m", 1.0) < 0.01 and not violations and summary.get("outside_new_limits_refused")
    log(f"summary: {out / 'summary.json'}, snapshot: {out / 'snapshot.png'}: {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    """robot_demo.py's command line."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", choices=["panda", "iiwa"], required=True)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--mode", choices=["online", "plan"], default="online",
                    help="online (default): the link coupling from the bridge's measured link distances; "
                         "plan: from the capsule model of config/nodes/<robot>.toml")
    ap.add_argument("--obstacle-clearance", type=float, default=-0.01,
                    help="signed distance [m] of the closest link from the box along the straight joint-space "
                         "line of the plain plan, in the kinematic copy (default -0.01: 1 cm inside it)")
    a = ap.parse_args(argv)
    return run(a.robot, a.out, a.mode, a.obstacle_clearance)
