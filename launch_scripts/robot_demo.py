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
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from sim_bridge.config import ObstacleSpec, load_robot  # noqa: E402
from sim_bridge.testing import Processes, bridge_argv, new_domain_id, ros_env_for, wait_for  # noqa: E402

CAMERA = {"panda": dict(target=(0.35, 0.0, 0.35), distance=1.6, yaw=50.0, pitch=-25.0),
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

    def subscribe(self, node) -> None:
        """On the client's node, before it spins."""
        from cdmp_msgs.msg import LinkDistanceArray
        from sensor_msgs.msg import JointState

        node.create_subscription(JointState, "/joint_states", self._js, 50)
        node.create_subscription(LinkDistanceArray, "/cdmp/link_distances", self._ld, 50)

    def _js(self, m) -> None:
        idx = {n: i for i, n in enumerate(m.name)}
        if all(j in idx for j in self.joints):
            with self.lock:
                self.q = np.array([m.position[idx[j]] for j in self.joints])

    def _ld(self, m) -> None:
        if self.recording and m.distances:
            d = min(x.distance for x in m.distances)
            with self.lock:
                if d < self.min_distance:
                    self.min_distance, self.q_at_min = d, None if self.q is None else self.q.copy()

    def positions(self) -> np.ndarray:
        with self.lock:
            assert self.q is not None
            return self.q.copy()


def urdf_limits(robot_toml: Path, cfg, joints: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The URDF's position limits of `joints` and the velocity limits the node plans with
    (`[kinematic_limits]`: velocity.<joint>, else the URDF's below the placeholder, else the default)."""
    import tomllib
    import xml.etree.ElementTree as ET

    kin = tomllib.loads(robot_toml.read_text())["kinematic_limits"]
    lim = {j.get("name"): j.find("limit") for j in ET.parse(cfg.urdf).getroot().iter("joint")}
    lo, hi, v = [], [], []
    for j in joints:
        el = lim[j]
        lo.append(float(el.get("lower")))
        hi.append(float(el.get("upper")))
        uv = float(el.get("velocity", "inf"))
        dflt = uv if uv < kin.get("urdf_velocity_placeholder", 1000.0) else kin["default_velocity"]
        v.append(float(kin.get("velocity", {}).get(j, dflt)))
    return np.array(lo), np.array(hi), np.array(v)


def check(traj, joints: list[str], lower, upper, vmax, urdf_lower, urdf_upper, rest_at_end: bool = True) -> list[str]:
    """Every guarantee of a published trajectory (a streamed segment ends in motion unless it is the
    last); returns the violations (empty = none)."""
    from node_helpers import jtc_rejects

    bad: list[str] = []
    why = jtc_rejects(traj, joints, allow_nonzero_velocity_at_trajectory_end=not rest_at_end)
    if why:
        bad.append(f"joint_trajectory_controller would refuse it: {why}")
    if list(traj.joint_names) != joints:
        bad.append(f"joint_names {list(traj.joint_names)}")
        return bad
    prev = None
    for k, p in enumerate(traj.points):
        q = np.asarray(p.positions)
        if not np.all(np.isfinite(q)):
            bad.append(f"point {k} not finite")
        if np.any(q < lower) or np.any(q > upper):
            bad.append(f"point {k} outside the active limits")
        if np.any(q < urdf_lower) or np.any(q > urdf_upper):
            bad.append(f"point {k} outside the URDF limits")
        t = p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
        if prev is not None:
            dq = np.abs(q - prev[1])
            if np.any(dq > vmax * (t - prev[0]) * (1 + 1e-6) + 1e-9):
                bad.append(f"point {k} faster than the velocity limits")
        prev = (t, q)
    return bad


def main(argv: list[str] | None = None) -> int:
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
    out: Path = a.out
    out.mkdir(parents=True, exist_ok=True)
    robot_toml = ROOT / "config" / "robots" / f"{a.robot}.toml"
    node_toml = ROOT / "config" / "nodes" / f"{a.robot}.toml"
    cfg = load_robot(robot_toml)
    joints = list(cfg.active_joints)
    lower = np.array([cfg.limits[j][0] for j in joints])
    upper = np.array([cfg.limits[j][1] for j in joints])
    urdf_lower, urdf_upper, vmax = urdf_limits(robot_toml, cfg, joints)
    home = np.array([cfg.home_of(j) for j in joints])

    domain = int(os.environ.get("ROS_DOMAIN_ID", new_domain_id()))
    env = ros_env_for(domain)
    procs = Processes(out, env)
    summary: dict = {"robot": a.robot, "mode": a.mode, "ros_domain_id": domain, "joints": joints}
    records: list[dict] = []
    violations: list[str] = []
    from sim_bridge.client import CdmpClient, marker
    from test_node_ros_args import Params  # the rclpy parameter calls of the tests

    from sim_bridge.rollout import Simulation
    kin_sim = Simulation(cfg)  # a kinematic copy: FK, obstacle placement, the snapshot
    pl = kin_sim.plant

    def fk(q: np.ndarray) -> np.ndarray:
        return np.asarray(pl.fk(pl.full_from_active(q))[0])

    cbin = os.environ.get("CDMP_BIN", str(ROOT / "target" / "release" / "cdmp"))
    client = None
    try:
        log(f"ROS_DOMAIN_ID={domain}; bridge {robot_toml.name}, node {node_toml.name}; logs in {out}")
        procs.start("bridge", bridge_argv(config=str(robot_toml)))
        procs.start("node", [cbin, "node", "--config", str(node_toml), "--ros-args", "-p", f"node.mode:={a.mode}"])
        rec = Recorder(joints)
        client = CdmpClient(domain_id=domain, name="robot_demo", setup=rec.subscribe)
        if not client.wait_connected(timeout=60.0) or not client.wait_ready(timeout=60.0):
            raise RuntimeError("the node or the bridge did not come up\n" + procs.get("node").output()
                               + procs.get("bridge").output())
        wait_for(lambda: rec.q is not None, 30.0, "/joint_states of the bridge")
        params = Params(client, "/cdmp/cdmp")

        def goal(kind: str, send, expect_ok: bool = True, settle: float = 0.6) -> dict:
            n0 = len(client.trajectories)
            q0 = rec.positions()
            stamp = send()
            st = client.wait_status(stamp, timeout=10.0)
            r = {"step": kind, "accepted": bool(st and st.accepted), "message": st.message if st else None}
            if not expect_ok:
                log(f"{kind}: {'refused' if not r['accepted'] else 'ACCEPTED'}: {r['message']}")
                records.append(r)
                return r
            if not r["accepted"]:
                raise RuntimeError(f"{kind} refused: {r['message']}")
            if a.mode == "online":  # segments until the motion's 'finished' status
                key = f"{stamp.sec}.{stamp.nanosec:09d}"
                done = lambda: any(x.values.get("stamp") == key and x.values.get("online") == "finished"  # noqa: E731
                                   for x in list(client.statuses))
                wait_for(done, 30.0, f"the end of the online motion of {kind}")
                time.sleep(0.1)
            else:
                wait_for(lambda: len(client.trajectories) > n0, 10.0, f"the trajectory of {kind}")
            segs = [t for _, t in client.trajectories[n0:]]
            bad = []
            for i, traj in enumerate(segs):
                last = i == len(segs) - 1
                bad += [f"segment {i}: {b}" for b in check(traj, joints, *current_limits, vmax, urdf_lower,
                                                           urdf_upper, rest_at_end=last)]
            first = np.asarray(segs[0].points[0].positions)
            if np.max(np.abs(first - q0)) > 2e-3:
                bad.append(f"first point {np.max(np.abs(first - q0)):.4f} rad from the measured state")
            violations.extend(f"{kind}: {b}" for b in bad)
            final = np.asarray(segs[-1].points[-1].positions)
            wait_for(lambda: np.max(np.abs(rec.positions() - final)) < 2e-3, 10.0, f"the robot at the end of {kind}")
            time.sleep(settle)
            q = rec.positions()
            pts = [list(p.positions) for t in segs for p in t.points]
            r.update(trajectories=len(segs), points=len(pts), final=final.tolist(), measured=q.tolist(),
                     tracking_error_rad=float(np.max(np.abs(q - final))), violations=bad, positions=pts)
            records.append(r)
            log(f"{kind}: {len(segs)} trajector{'y' if len(segs) == 1 else 'ies'}, {len(pts)} points, "
                f"measured final within {r['tracking_error_rad'] * 1e3:.2f} mrad, {len(bad)} violations")
            return r

        current_limits = [lower.copy(), upper.copy()]
        # 1. a joint goal
        qj = np.clip(home + np.array([0.6, 0.3, -0.4, 0.35, 0.3, -0.3, 0.5]), lower + 0.05, upper - 0.05)
        goal("joint goal", lambda: client.publish_goal(joints, qj.tolist()))
        # 2. a Cartesian goal: a point the arm reaches at a posture inside the limits
        qc = np.clip(home + np.array([-0.5, 0.25, 0.3, 0.3, -0.2, -0.2, 0.0]), lower + 0.05, upper - 0.05)
        target = fk(qc)
        r = goal("cartesian goal", lambda: client.publish_goal_point(*target.tolist()))
        ee = fk(rec.positions())
        summary["cartesian_goal_m"] = target.tolist()
        summary["ee_measured_m"] = ee.tolist()
        summary["ee_error_m"] = float(np.linalg.norm(ee - target))
        log(f"cartesian goal {np.round(target, 4).tolist()}: measured end effector {summary['ee_error_m'] * 100:.2f} cm away")
        # 3. an obstacle near the plain path of the next goal, and the contrast without the field
        q_start = rec.positions()
        q_goal = qj
        box = place_box(kin_sim, cfg, q_start, q_goal, a.obstacle_clearance)
        summary["obstacle"] = {"centre_m": box.position, "size_m": box.size,
                               "plain_path_clearance_m_in_kinematic_copy": a.obstacle_clearance}
        st = client.wait_status(client.publish_markers([marker("demo", 1, "cube", box.position, box.size)]), 10.0)
        if not (st and st.accepted):
            raise RuntimeError(f"obstacle refused: {st.message if st else None}")
        factor = params.get("kinematics.link_field_factor")[0]
        res: dict = {}
        closest: dict = {}
        for label, f in (("plain", 0.0), ("coupled", factor)):
            ok = params.set("kinematics.link_field_factor", float(f))
            if not ok.successful:
                raise RuntimeError(ok.reason)
            goal(f"back to the start ({label})", lambda: client.publish_goal(joints, q_start.tolist()))
            rec.min_distance, rec.recording = math.inf, True
            r = goal(f"goal past the obstacle ({label})", lambda: client.publish_goal(joints, q_goal.tolist()))
            rec.recording = False
            closest[label] = rec.q_at_min
            res[label] = {"measured_min_link_distance_m": rec.min_distance,
                          "model_min_link_distance_m": _float(client.statuses, "link_distance_min_m")}
            log(f"{label} (link_field_factor {f}): smallest measured link distance {rec.min_distance * 100:.2f} cm")
        summary["obstacle"].update(res)
        # the snapshot: the coupled pass at its closest approach to the box; the Cartesian goal in green
        kin_sim.scene.add_obstacle(box)
        kin_sim.scene.add_obstacle(ObstacleSpec(id="demo/goal", shape="sphere", size=(0.03, 0.03, 0.03),
                                                position=tuple(target.tolist()), color=(0.1, 0.8, 0.2, 1.0)))
        q_snap = closest.get("coupled")
        pl.reset(pl.full_from_active(q_goal if q_snap is None else q_snap))
        from sim_bridge.snapshot import write_png, render
        write_png(out / "snapshot.png", render(pl.cid, **CAMERA[a.robot]))
        # 4. new limits on joint 1
        j1 = joints[0]
        lo, hi = float(rec.positions()[0] - 0.3), float(rec.positions()[0] + 0.3)
        lo, hi = max(lo, lower[0] + 0.01), min(hi, upper[0] - 0.01)
        st = client.wait_status(client.publish_limits([j1], [lo], [hi]), 10.0)
        if not (st and st.accepted):
            raise RuntimeError(f"limits refused: {st.message if st else None}")
        current_limits[0][0], current_limits[1][0] = lo, hi
        r = goal("goal outside the new limits", lambda: client.publish_goal([j1], [hi + 0.2]), expect_ok=False)
        summary["outside_new_limits_refused"] = not r["accepted"]
        goal("goal inside the new limits", lambda: client.publish_goal([j1], [hi - 0.05]))
        summary["trajectories_checked"] = sum(r.get("trajectories", 0) for r in records)
        summary["violations"] = violations
        summary["node_alive"] = procs.get("node").alive()
        summary["bridge_alive"] = procs.get("bridge").alive()
        log(f"{summary['trajectories_checked']} trajectories checked, {len(violations)} violations; "
            f"ee_error_m {summary['ee_error_m']:.4f}")
    finally:
        if client is not None:
            client.close()
        procs.stop_all()
        kin_sim.plant.close()
        (out / "trajectories.json").write_text(json.dumps(records, indent=1))
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
    ok = summary.get("ee_error_m", 1.0) < 0.01 and not violations and summary.get("outside_new_limits_refused")
    log(f"summary: {out / 'summary.json'}, snapshot: {out / 'snapshot.png'}: {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


def _float(statuses, key: str) -> float | None:
    for s in reversed(statuses):
        if key in s.values:
            try:
                return float(s.values[key])
            except ValueError:
                return None
    return None


def place_box(sim, cfg, q_start: np.ndarray, q_goal: np.ndarray, clearance: float) -> ObstacleSpec:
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


if __name__ == "__main__":
    raise SystemExit(main())
