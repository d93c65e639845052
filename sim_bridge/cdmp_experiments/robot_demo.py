"""The cdmp node on any URDF arm, end to end in the simulator:
`node_demo.sh --robot NAME` (a shipped robot: config/robots/NAME.toml, config/nodes/NAME.toml) or
`node_demo.sh --robot-config PATH --node-config PATH` (your own arm, docs/robots.md).

Checks both configs first (each mistake one line naming its key), then starts the sim bridge with
the robot config (scene "empty") and the node with the node config on a private ROS_DOMAIN_ID,
and, as a ROS user would:

1. a joint goal (every active joint);
2. a Cartesian goal on /cdmp/goal_point (solved by the node's IK inside the limits); the measured
   end-effector error is `ee_error_m`;
3. an obstacle (/cdmp/obstacles, also taken by the bridge): a box beside the monitored link with
   the most null-space mobility (or `[demo] obstacle_link` of the robot config; the rule:
   cdmp_experiments.robot_demo_scene), placed where the plain plan of the next goal passes
   `--obstacle-clearance` from it (computed here in a kinematic copy of the scene); the goal planned
   once with the link field off (`kinematics.link_field_factor` = 0, set over the parameter
   service: the contrast) and once with it on;
4. new limits narrowing the first joint, a goal outside them (refused) and one inside.

Every trajectory received is checked (joint names, finite values, inside the URDF limits and the
active ones, velocity limits between points, the joint_trajectory_controller rules) and the
measured joint states and link distances are recorded. Writes `DIR/summary.json`,
`DIR/trajectories.json` and `DIR/snapshot.png` (pybullet's renderer, the camera framed on the
bounding box of the arm's postures, the box and the Cartesian goal).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cdmp_experiments.robot_demo_scene import CARTESIAN_STEP, JOINT_GOAL_STEP, place_box, posture
from sim_bridge.config import ConfigError, ObstacleSpec, RobotConfig, load_robot, repo_root
from sim_bridge.robots import urdf_limits
from sim_bridge.testing import Processes, bridge_argv, new_domain_id, ros_env_for, wait_for
from sim_bridge.trajchecks import trajectory_violations

ROOT = repo_root()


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
    kin = tomllib.loads(robot_toml.read_text()).get("kinematic_limits", {})   # none: positions only
    lo, hi, urdf_v = urdf_limits(cfg.urdf, joints)
    v = []
    for j, uv in zip(joints, urdf_v):
        dflt = uv if uv < kin.get("urdf_velocity_placeholder", 1000.0) else kin.get("default_velocity", math.inf)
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
        # online: this client (rclpy on a loaded machine) may lose the motion's last segments, which
        # the bridge got; the last one received then ends in motion
        missed = self.mode == "online" and any(abs(v) > 1.2e-7 for v in segs[-1].points[-1].velocities)
        bad = []
        lim = self.limits
        for i, traj in enumerate(segs):
            last = i == len(segs) - 1 and not missed
            bad += [f"segment {i}: {b}" for b in trajectory_violations(
                traj, self.joints, lim.lower, lim.upper, lim.vmax, lim.urdf_lower, lim.urdf_upper, rest_at_end=last)]
        first = np.asarray(segs[0].points[0].positions)
        if np.max(np.abs(first - q0)) > 2e-3:
            bad.append(f"first point {np.max(np.abs(first - q0)):.4f} rad from the measured state")
        self.violations.extend(f"{kind}: {b}" for b in bad)
        final = np.asarray(segs[-1].points[-1].positions)
        if missed:
            r["final_segment_missed_by_this_client"] = True
            final = settled(rec)
        wait_for(lambda: np.max(np.abs(rec.positions() - final)) < 2e-3, 10.0,
                 f"the robot at the end of {kind} (still {np.max(np.abs(rec.positions() - final)):.4f} rad away at the "
                 f"timeout's start; {len(segs)} segments received)")
        time.sleep(settle)
        q = rec.positions()
        pts = [list(p.positions) for t in segs for p in t.points]
        r.update(trajectories=len(segs), points=len(pts), final=final.tolist(), measured=q.tolist(),
                 tracking_error_rad=float(np.max(np.abs(q - final))), violations=bad, positions=pts)
        self.records.append(r)
        log(f"{kind}: {len(segs)} trajector{'y' if len(segs) == 1 else 'ies'}, {len(pts)} points, "
            f"measured final within {r['tracking_error_rad'] * 1e3:.2f} mrad, {len(bad)} violations")
        return r


def settled(rec: Recorder, timeout: float = 10.0) -> np.ndarray:
    """The measured posture once it stops changing (by less than 1e-5 rad in 0.1 s)."""
    q = rec.positions()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        time.sleep(0.1)
        q_new = rec.positions()
        if np.max(np.abs(q_new - q)) < 1e-5:
            return q_new
        q = q_new
    raise RuntimeError(f"the robot did not come to rest within {timeout} s")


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


def capsule_links(node_toml: Path) -> list[str]:
    """The links of the node config's `[[kinematics.capsules]]`: in plan mode the link field acts on
    these only."""
    kin = tomllib.loads(node_toml.read_text()).get("kinematics", {})
    return [str(c.get("link")) for c in kin.get("capsules", [])]


def shipped_robots() -> list[str]:
    """Robots with both config/robots/NAME.toml and config/nodes/NAME.toml."""
    return sorted(p.stem for p in (ROOT / "config" / "robots").glob("*.toml")
                  if (ROOT / "config" / "nodes" / p.name).is_file())


def resolve_configs(robot: str | None, robot_config: Path | None, node_config: Path | None) -> tuple[Path, Path]:
    """The robot and node configs of the command line: a shipped robot's pair, or the user's; the
    node config's `kinematics.robot` must be the robot config (ConfigError naming the key)."""
    if robot is not None:
        if robot_config is not None or node_config is not None:
            raise ConfigError("--robot NAME takes no --robot-config/--node-config (give those two instead)")
        if robot not in shipped_robots():
            raise ConfigError(f"--robot {robot!r}: not a shipped robot ({', '.join(shipped_robots())}); for your own "
                              "arm give --robot-config PATH --node-config PATH (docs/robots.md)")
        return ROOT / "config" / "robots" / f"{robot}.toml", ROOT / "config" / "nodes" / f"{robot}.toml"
    if node_config is None:
        raise ConfigError("give --robot NAME, or --node-config PATH (with --robot-config PATH)")
    node_config = node_config.resolve()
    try:
        kin = tomllib.loads(node_config.read_text()).get("kinematics")
    except FileNotFoundError:
        raise ConfigError(f"--node-config {node_config}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"--node-config {node_config}: not valid TOML: {e}") from None
    if not isinstance(kin, dict) or not isinstance(kin.get("robot"), str):
        raise ConfigError(f"{node_config}: kinematics.robot must name the robot config (the demo needs the "
                          "node's kinematics: Cartesian goals, the link field)")
    named = Path(kin["robot"])
    named = (named if named.is_absolute() else node_config.parent / named).resolve()
    if robot_config is None:
        return named, node_config
    if robot_config.resolve() != named:
        raise ConfigError(f"{node_config}: kinematics.robot = {kin['robot']!r} is {named}, not --robot-config "
                          f"{robot_config.resolve()}: the node and the bridge must run the same robot")
    return named, node_config


def snapshot_png(sim: Any, path: Path, box: ObstacleSpec, target: np.ndarray, shown: np.ndarray) -> dict[str, Any]:
    """The kinematic copy at posture ``shown`` with the box and the Cartesian goal (green) to
    ``path``; the camera framed on the bounding box of the arm (its link AABBs), the box and the
    goal. Returns the camera."""
    from sim_bridge.snapshot import bounding_box, framing, render, write_png

    pl = sim.plant
    sim.scene.add_obstacle(box)
    t = target.tolist()
    sim.scene.add_obstacle(ObstacleSpec(id="demo/goal", shape="sphere", size=(0.03, 0.03, 0.03),
                                        position=(t[0], t[1], t[2]), color=(0.1, 0.8, 0.2, 1.0)))
    pl.reset(pl.full_from_active(shown))
    lo, hi = bounding_box(pl.cid, [pl.robot, *sim.scene.obstacles.values()])
    cam = framing(lo, hi)
    write_png(path, render(pl.cid, **cam))
    return {**cam, "bounding_box_m": [lo.round(4).tolist(), hi.round(4).tolist()]}


def run(robot_toml: Path, node_toml: Path, out: Path, mode: str, clearance: float) -> int:
    """The demo on the robot of ``robot_toml`` planned by the node of ``node_toml``; writes
    ``out``/summary.json, trajectories.json, snapshot.png; 0 when the end effector, the checks and
    the refusal came out right."""
    from sim_bridge.client import CdmpClient, Params
    from sim_bridge.rollout import Simulation

    out.mkdir(parents=True, exist_ok=True)
    cfg = load_robot(robot_toml)   # prepares a generated URDF; ConfigError names the key
    joints = list(cfg.active_joints)
    lower = np.array([cfg.limits[j][0] for j in joints])
    upper = np.array([cfg.limits[j][1] for j in joints])
    urdf_lower, urdf_upper, vmax = planning_limits(robot_toml, cfg, joints)
    home = np.array([cfg.home_of(j) for j in joints])

    domain = int(os.environ.get("ROS_DOMAIN_ID", new_domain_id()))
    env = ros_env_for(domain)
    procs = Processes(out, env)
    summary: dict[str, Any] = {"robot": cfg.model, "robot_config": str(robot_toml), "node_config": str(node_toml),
                               "mode": mode, "ros_domain_id": domain, "joints": joints,
                               "robot_config_notes": list(cfg.notes)}
    demo: Demo | None = None
    kin_sim = Simulation(cfg)  # a kinematic copy: FK, obstacle placement, the snapshot
    pl = kin_sim.plant

    def fk(q: np.ndarray) -> np.ndarray:
        return np.asarray(pl.fk(pl.full_from_active(q))[0])

    cbin = os.environ.get("CDMP_BIN", str(ROOT / "target" / "release" / "cdmp"))
    client = None
    try:
        log(f"ROS_DOMAIN_ID={domain}; bridge {robot_toml}, node {node_toml}; logs in {out}")
        bridge = procs.start("bridge", bridge_argv(config=str(robot_toml)))
        node = procs.start("node", [cbin, "node", "--config", str(node_toml), "--ros-args", "-p", f"node.mode:={mode}"])
        rec = Recorder(joints)
        client = CdmpClient(domain_id=domain, name="robot_demo", setup=rec.subscribe)
        deadline = time.monotonic() + 90.0
        while not client.wait_connected(timeout=1.0):
            for p in (node, bridge):
                if not p.alive():
                    raise RuntimeError(f"the {p.name} stopped: {p.output().strip().splitlines()[-1:]}")
            if time.monotonic() > deadline:
                raise RuntimeError("the node or the bridge did not come up\n" + node.output() + bridge.output())
        if not client.wait_ready(timeout=60.0):
            raise RuntimeError("the node did not get the bridge's /joint_states\n" + node.output() + bridge.output())
        wait_for(lambda: rec.q is not None, 30.0, "/joint_states of the bridge")
        params = Params(client, "/cdmp/cdmp")
        demo = Demo(client, rec, joints, mode, Limits(lower.copy(), upper.copy(), vmax, urdf_lower, urdf_upper))
        # 1. a joint goal
        qj = posture(home, lower, upper, JOINT_GOAL_STEP)
        demo.goal("joint goal", lambda: client.publish_goal(joints, qj.tolist()))
        # 2. a Cartesian goal: a point the arm reaches at a posture inside the limits
        qc = posture(home, lower, upper, CARTESIAN_STEP)
        target = fk(qc)
        cartesian_goal(demo, target, fk, summary)
        # 3. an obstacle near the plain path of the next goal, and the contrast without the field
        q_start = rec.positions()
        q_goal = qj
        influence = float(tomllib.loads(robot_toml.read_text()).get("coupling", {}).get("link_influence_m", 0.01))
        placed = place_box(kin_sim, cfg, q_start, q_goal, clearance,
                           capsule_links(node_toml) if mode == "plan" else None, influence)
        box = placed.box
        log(f"obstacle beside {placed.link} ({placed.rule}); closest link on the plain path: {placed.closest_link}")
        summary["obstacle"] = {"centre_m": box.position, "size_m": box.size,
                               "plain_path_clearance_m_in_kinematic_copy": clearance, **placed.summary()}
        res, closest = obstacle_contrast(demo, params, box, q_start, q_goal)
        summary["obstacle"].update(res)
        # the snapshot: the coupled pass at its closest approach to the box; the Cartesian goal in green
        q_snap = closest.get("coupled")
        summary["snapshot_camera"] = snapshot_png(kin_sim, out / "snapshot.png", box, target,
                                                  q_goal if q_snap is None else q_snap)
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
    ap.add_argument("--robot", default=None, help=f"a shipped robot: {', '.join(shipped_robots())}")
    ap.add_argument("--robot-config", type=Path, default=None,
                    help="your robot config (default: the node config's kinematics.robot)")
    ap.add_argument("--node-config", type=Path, default=None, help="your node config ([kinematics] robot = ...)")
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--mode", choices=["online", "plan"], default="online",
                    help="online (default): the link coupling from the bridge's measured link distances; "
                         "plan: from the capsule model of the node config ([[kinematics.capsules]])")
    ap.add_argument("--obstacle-clearance", type=float, default=-0.01,
                    help="signed distance [m] of the closest link from the box along the straight joint-space "
                         "line of the plain plan, in the kinematic copy (default -0.01: 1 cm inside it)")
    a = ap.parse_args(argv)
    try:
        robot_toml, node_toml = resolve_configs(a.robot, a.robot_config, a.node_config)
        load_robot(robot_toml)   # the robot config's mistakes before anything starts
        return run(robot_toml, node_toml, a.out, a.mode, a.obstacle_clearance)
    except ConfigError as e:
        print(f"robot_demo: {e}", file=sys.stderr)
        return 2
