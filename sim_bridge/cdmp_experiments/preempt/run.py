"""The ROS side of the preemption experiment: for each run, a sim bridge with its reference log and
a cdmp node on one private ROS_DOMAIN_ID, the seeded goal sequence with a limit change and a cancel
while the arm moves, everything stopped again (also on failure), the log read back."""

from __future__ import annotations

import json
import re
import threading
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.config import load_robot, repo_root
from sim_bridge.reflog import ReferenceLogData, load_reference_log
from sim_bridge.robots import urdf_limits
from sim_bridge.testing import NODE_TOML, Processes, WaitTimeout, bridge_argv, node_config, wait_for

from .metrics import JointLimits
from .schedule import EVENT_AFTER_S, Schedule, goal_in, narrowed_limits

ROOT = repo_root()
ROBOT_TOML = ROOT / "config" / "robot.toml"
CANCEL_TOPIC = "/cdmp/cancel"
START_VELOCITY_KEY = "start_velocity"


# the nodes of a run: the cdmp node, the bridge (two rclpy nodes) and this client
OWN_NODES = frozenset({"cdmp", "sim_bridge", "sim_bridge_rollouts", "preempt"})


def nodes_on(domain: int, window: float = 1.5) -> list[str]:
    """The ROS nodes another process has on ``domain`` (seen within ``window`` s of discovery)."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("preempt_probe", context=ctx)

        def others() -> list[str]:
            return sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()
                          if n != "preempt_probe")

        try:
            return list(wait_for(others, window, "other nodes", interval=0.1))
        except WaitTimeout:
            return []
        finally:
            node.destroy_node()
    finally:
        ctx.shutdown()


def pick_domain(first: int, tries: int = 8) -> int:
    """The first of ``first``, ``first + 1``, ... (within 100..219) where no other process has ROS
    nodes: another session on the same domain would talk to this run's node and bridge."""
    for k in range(tries):
        d = 100 + (first - 100 + k) % 120
        busy = nodes_on(d)
        if not busy:
            return d
        log(f"ROS_DOMAIN_ID={d} is in use ({', '.join(busy[:4])}): trying the next")
    raise Failure(f"no free ROS_DOMAIN_ID among {tries} from {first}")


def foreign_nodes(node: Any) -> list[str]:
    """Nodes seen by ``node`` (the client's) that are not this run's."""
    return sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces() if n not in OWN_NODES)


class Failure(RuntimeError):
    """A step of the experiment failed (the message says which and why)."""


class Unsupported(Failure):
    """The node refused a config key this run needs (the run is skipped and reported)."""


def log(msg: str) -> None:
    print(f"[preempt {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def robot_limits(robot_toml: Path = ROBOT_TOML) -> tuple[JointLimits, np.ndarray, np.ndarray]:
    """(the limits the figures are judged against, the node's active lower and upper limits at
    start): v_max and a_max as the node takes them from ``[kinematic_limits]`` (velocity.<joint>,
    else the URDF's below the placeholder, else default_velocity; acceleration.<joint>, else
    default_acceleration), the URDF position limits, robot.toml's limits of the active joints."""
    cfg = load_robot(robot_toml)
    joints = list(cfg.active_joints)
    kin = tomllib.loads(robot_toml.read_text())["kinematic_limits"]
    lo, hi, urdf_v = urdf_limits(cfg.urdf, joints)
    placeholder = float(kin.get("urdf_velocity_placeholder", 1000.0))
    v = [float(kin.get("velocity", {}).get(j, uv if uv < placeholder else kin["default_velocity"]))
         for j, uv in zip(joints, urdf_v)]
    a = [float(kin.get("acceleration", {}).get(j, kin["default_acceleration"])) for j in joints]
    active_lo = np.array([cfg.limits[j][0] for j in joints])
    active_hi = np.array([cfg.limits[j][1] for j in joints])
    return JointLimits(joints, np.array(v), np.array(a), lo, hi), active_lo, active_hi


def node_toml_has(key: str) -> bool:
    """config/node.toml sets ``key`` (the node then knows it)."""
    return re.search(rf"(?m)^{re.escape(key)}\s*=", NODE_TOML.read_text()) is not None


def write_node_config(dest: Path, mode: str, start_velocity: str | None) -> Path:
    """config/node.toml in ``mode``, with ``[plan] start_velocity`` set (added when node.toml has
    no such line) unless None."""
    # positions and velocities: the controller interpolates cubics, exact through cdmp's points
    # (a quintic with the accelerations overshoots where they reverse; config/node.toml)
    path = node_config(dest, mode=f'"{mode}"', fields='"positions_velocities"')
    if start_velocity is None:
        return path
    text = path.read_text()
    line = f'{START_VELOCITY_KEY} = "{start_velocity}"'
    text, n = re.subn(rf"(?m)^{START_VELOCITY_KEY}\s*=.*$", line, text)
    if n == 0:
        text = text.replace("[plan]\n", f"[plan]\n{line}\n", 1)
    path.write_text(text)
    return path


class Measured:
    """The active joints' /joint_states as the bridge publishes them."""

    def __init__(self, joints: list[str]) -> None:
        self.joints = joints
        self.lock = threading.Lock()
        self.q: np.ndarray | None = None
        self.dq: np.ndarray | None = None
        self.at = 0.0
        self.last_moving = 0.0

    def subscribe(self, node: Any) -> None:
        from sensor_msgs.msg import JointState

        node.create_subscription(JointState, "/joint_states", self._on, 50)

    def _on(self, m: Any) -> None:
        idx = {n: i for i, n in enumerate(m.name)}
        if not all(j in idx for j in self.joints):
            return
        q = np.array([m.position[idx[j]] for j in self.joints])
        dq = np.array([m.velocity[idx[j]] for j in self.joints]) if len(m.velocity) else np.zeros(len(q))
        now = time.monotonic()
        with self.lock:
            self.q, self.dq, self.at = q, dq, now
            if float(np.abs(dq).max()) > 0.01:
                self.last_moving = now

    def fresh(self, max_age: float = 0.5) -> np.ndarray | None:
        with self.lock:
            return None if self.q is None or time.monotonic() - self.at > max_age else self.q.copy()

    def still_for(self, seconds: float) -> bool:
        """Fresh joint states and no active joint faster than 0.01 rad/s for ``seconds``."""
        with self.lock:
            now = time.monotonic()
            return self.q is not None and now - self.at < 0.5 and now - self.last_moving >= seconds


@dataclass
class RunSpec:
    """One run: its tag (folder and process names), node mode and ``[plan] start_velocity``
    (None: the node's default), and its label in the figure."""

    tag: str
    mode: str
    start_velocity: str | None
    label: str


@dataclass
class RunRecord:
    """What one run sent and what the node answered; ``reference_log`` is the bridge's file."""

    tag: str
    mode: str
    label: str
    start_velocity: str | None
    reference_log: str
    goals: list[dict[str, Any]] = field(default_factory=list)
    limits_change: dict[str, Any] = field(default_factory=dict)
    cancel: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    came_to_rest: bool = False
    warm_up: dict[str, Any] = field(default_factory=dict)
    trajectories: str = ""      # the node's trajectories as received (save_trajectories)
    foreign_nodes: list[str] = field(default_factory=list)   # other sessions' nodes seen on the domain
    node_binary: dict[str, Any] = field(default_factory=dict)  # the cdmp binary this run started

    def accepted_goal_ns(self) -> list[int]:
        return [int(g["sent_ns"]) for g in self.goals if g.get("accepted")]

    def load(self) -> ReferenceLogData:
        return load_reference_log(self.reference_log)


def binary_facts(path: str) -> dict[str, Any]:
    """The binary a run starts (its modification time) and the repository's HEAD then: the node is
    rebuilt by others while experiments run."""
    import subprocess

    p = Path(path)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          timeout=10).stdout.strip()
    mtime = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(p.stat().st_mtime)) + " UTC" if p.exists() else None
    return {"path": str(p), "modified": mtime, "git_head": head}


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def save_trajectories(path: Path, received: list[tuple[float, Any]]) -> Path:
    """The node's trajectories as this client received them, in one .npz: per trajectory its
    receive time (monotonic), header stamp and point count (``n``); per point, concatenated,
    time_from_start, positions, velocities and accelerations (nan where a field is empty)."""
    rx, stamp, n, t, P, V, A = [], [], [], [], [], [], []
    for t_rx, m in received:
        pts = list(m.points)
        if not pts:
            continue
        k = len(m.joint_names)
        rx.append(t_rx)
        stamp.append(_stamp_ns(m.header.stamp))
        n.append(len(pts))
        for p in pts:
            t.append(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9)
            P.append(list(p.positions))
            V.append(list(p.velocities) if len(p.velocities) == k else [np.nan] * k)
            A.append(list(p.accelerations) if len(p.accelerations) == k else [np.nan] * k)
    np.savez_compressed(path, rx=np.array(rx), stamp_ns=np.array(stamp, dtype=np.int64), n=np.array(n, dtype=np.int64),
                        t=np.array(t), positions=np.array(P), velocities=np.array(V), accelerations=np.array(A))
    return path


class Experiment:
    """The client, the processes and the stimulus shared by every run."""

    def __init__(self, out: Path, schedule: Schedule, limits: JointLimits, active_lo: np.ndarray,
                 active_hi: np.ndarray, cdmp_bin: str, procs: Processes, client: Any, measured: Measured,
                 cancel_pub: Any) -> None:
        self.out, self.schedule, self.limits = out, schedule, limits
        self.active_lo, self.active_hi = active_lo, active_hi
        self.cdmp_bin, self.procs, self.c, self.meas, self.cancel_pub = cdmp_bin, procs, client, measured, cancel_pub

    # -- processes -------------------------------------------------------------------------------
    def _check(self) -> None:
        try:
            self.procs.check()
        except RuntimeError as e:
            raise Failure(str(e)) from None

    def _start(self, spec: RunSpec, d: Path, ref: Path) -> None:
        self.procs.start(f"{spec.tag}_bridge", bridge_argv(extra_args=["--reference-log", str(ref)]))
        cfg = write_node_config(d / "node.toml", spec.mode, spec.start_velocity)
        node = self.procs.start(f"{spec.tag}_node", [self.cdmp_bin, "node", "--config", str(cfg)])
        deadline = time.monotonic() + 60.0

        def node_failed() -> Failure:
            node.popen.wait(5.0)
            text = node.output()
            if spec.start_velocity is not None and START_VELOCITY_KEY in text:
                why = next((ln.strip() for ln in text.splitlines() if START_VELOCITY_KEY in ln and "unknown" in ln),
                           text.strip().splitlines()[-1])
                return Unsupported(f"the node refused [plan] {START_VELOCITY_KEY} = \"{spec.start_velocity}\": "
                                   f"{why[-300:]}")
            return Failure(f"{spec.tag}: the node exited with code {node.popen.returncode}:\n{text[-2000:]}")

        def alive() -> None:
            if not node.alive():
                raise node_failed()
            try:
                self._check()
            except Failure:
                if not node.alive():
                    raise node_failed() from None
                raise

        # stale discovery data of the previous run's node can match at once: the node's answer
        # to a probe goal (wait_ready) is the real sign of life
        while True:
            alive()
            if self.c.wait_connected(2.0) and self.c.wait_ready(2.0):
                break
            if time.monotonic() > deadline:
                alive()
                raise Failure(f"{spec.tag}: the node did not come up within 60 s (connected, with the bridge's "
                              "/joint_states)")
        try:
            wait_for(lambda: self.meas.fresh() is not None and self.meas.still_for(0.2), 20.0,
                     "the arm at rest with fresh /joint_states")
        except WaitTimeout as e:
            raise Failure(f"{spec.tag}: {e}") from None

    def _warm_up(self, spec: RunSpec) -> dict[str, Any]:
        """The limits and cancel topics used once at rest before the stimulus: the active limits
        sent again unchanged (answered on /cdmp/status) and a cancel with nothing to cancel. A
        reliable topic's first sample after matching can come seconds late (repaired on the next
        heartbeat): this way the ones sent mid-motion are not the first."""
        stamp = self.c.publish_limits(self.limits.joints, self.active_lo.tolist(), self.active_hi.tolist())
        st = self.c.wait_status(stamp, timeout=10.0, final=False)
        if st is None or not st.accepted:
            raise Failure(f"{spec.tag}: the unchanged limits were not accepted at rest: {st}")
        from std_msgs.msg import Empty

        n0 = len(self.c.statuses)
        self.cancel_pub.publish(Empty())
        self.c.wait_until(lambda: any("cancel" in x.input.lower() or "cancel" in x.message.lower()
                                      for x in self.c.statuses[n0:]), 1.0)
        got = [x.message for x in self.c.statuses[n0:] if "cancel" in x.input.lower() or "cancel" in x.message.lower()]
        return {"limits_at_rest": st.message, "cancel_at_rest": got[0] if got else None}

    def _stop(self, spec: RunSpec, ref: Path, require_log: bool) -> None:
        self.procs.stop(f"{spec.tag}_node", timeout=10.0)
        self.procs.stop(f"{spec.tag}_bridge", timeout=20.0)   # the bridge writes its log on the way out
        if require_log and not ref.exists():
            raise Failure(f"{spec.tag}: the bridge wrote no reference log {ref}")

    # -- the stimulus ----------------------------------------------------------------------------
    def _sleep_until(self, t: float) -> None:
        """Until monotonic instant ``t``, checking the processes on the way (the goals' timing)."""
        while True:
            left = t - time.monotonic()
            if left <= 0:
                return
            time.sleep(min(left, 0.05))
            self._check()

    def _change_limits(self, goal: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[dict[str, Any], bool]:
        q = self.meas.fresh(0.1)
        if q is None:
            return {"sent": False, "reason": "no fresh /joint_states"}, False
        idx, new_lo, new_hi = narrowed_limits(q, goal, lo, hi, self.limits.urdf_lower, self.limits.urdf_upper)
        names = [self.limits.joints[i] for i in idx]
        stamp = self.c.publish_limits(names, [float(new_lo[i]) for i in idx], [float(new_hi[i]) for i in idx])
        st = self.c.wait_status(stamp, timeout=0.4, final=False)
        rec: dict[str, Any] = {"sent": True, "joints": names, "lower": [float(new_lo[i]) for i in idx],
                               "upper": [float(new_hi[i]) for i in idx], "measured": q.tolist(),
                               "stamp": f"{stamp.sec}.{stamp.nanosec:09d}", "accepted": bool(st and st.accepted),
                               "message": st.message if st else None}
        if st is not None and st.accepted:
            lo[:], hi[:] = new_lo, new_hi
        return rec, bool(st and st.accepted)

    def _cancel(self, subscribed: bool) -> dict[str, Any]:
        from std_msgs.msg import Empty

        n0 = len(self.c.statuses)
        t_sent = time.time_ns()
        self.cancel_pub.publish(Empty())

        def answer() -> Any:
            return next((s for s in self.c.statuses[n0:]
                         if "cancel" in s.input.lower() or "cancel" in s.message.lower()), None)

        self.c.wait_until(lambda: answer() is not None, 0.4)
        st = answer()
        return {"topic": CANCEL_TOPIC, "node_subscribed": subscribed, "sent_ns": t_sent,
                "status": None if st is None else {"input": st.input, "message": st.message, "values": st.values}}

    def run(self, spec: RunSpec) -> RunRecord:
        """One run; its processes are stopped before it returns or raises."""
        d = self.out / spec.tag
        d.mkdir(parents=True, exist_ok=True)
        ref = d / "reference.npz"
        ref.unlink(missing_ok=True)
        rec = RunRecord(spec.tag, spec.mode, spec.label, spec.start_velocity, str(ref))
        rec.node_binary = binary_facts(self.cdmp_bin)
        wall0 = time.monotonic()
        sch = self.schedule
        log(f"{spec.tag}: starting the bridge (reference log) and the node ({spec.mode} mode"
            + (f", start_velocity = {spec.start_velocity}" if spec.start_velocity else "") + ")")
        completed = False
        try:
            self._start(spec, d, ref)
            subscribed = False
            try:
                subscribed = bool(wait_for(lambda: self.cancel_pub.get_subscription_count() > 0, 2.0,
                                           f"a subscriber of {CANCEL_TOPIC}"))
            except WaitTimeout:
                pass
            rec.warm_up = self._warm_up(spec)
            n_traj0 = len(self.c.trajectories)
            lo, hi = self.active_lo.copy(), self.active_hi.copy()
            joints = self.limits.joints
            t0 = time.monotonic()
            log(f"{spec.tag}: up in {t0 - wall0:.1f} s; {len(sch)} goals over {sch.at[-1]:.1f} s"
                f" ({CANCEL_TOPIC} {'has a subscriber' if subscribed else 'has NO subscriber'})")
            for k in range(len(sch)):
                self._sleep_until(t0 + float(sch.at[k]))
                goal = goal_in(sch.fractions[k], lo, hi)
                stamp = self.c.publish_goal(joints, goal.tolist())
                rec.goals.append({"k": k, "at_s": float(sch.at[k]), "sent_ns": _stamp_ns(stamp),
                                  "stamp": f"{stamp.sec}.{stamp.nanosec:09d}", "positions": goal.tolist()})
                if k == sch.limits_after:
                    self._sleep_until(t0 + float(sch.at[k]) + EVENT_AFTER_S)
                    rec.limits_change, ok = self._change_limits(goal, lo, hi)
                    log(f"{spec.tag}: limit change mid-motion after goal {k}: "
                        f"{'accepted' if ok else 'NOT accepted'}: {rec.limits_change.get('message')}")
                if k == sch.cancel_after:
                    self._sleep_until(t0 + float(sch.at[k]) + EVENT_AFTER_S)
                    rec.cancel = self._cancel(subscribed)
                    st = rec.cancel["status"]
                    log(f"{spec.tag}: cancel mid-motion after goal {k}: "
                        + (f"node says: {st['message']}" if st else "no status about it from the node"))
                if (k + 1) % 10 == 0 or k + 1 == len(sch):
                    log(f"{spec.tag}: {k + 1}/{len(sch)} goals sent ({time.monotonic() - t0:.1f} s)")
            try:
                wait_for(lambda: self.meas.still_for(0.3), 15.0, "the arm at rest after the last goal")
                rec.came_to_rest = True
            except WaitTimeout as e:
                log(f"{spec.tag}: {e} (measuring anyway)")
            by_stamp: dict[str, Any] = {}
            for s in list(self.c.statuses):   # the first answer to each stamp: accepted or refused
                if s.values.get("stamp") and not s.values.get("superseded"):
                    by_stamp.setdefault(s.values["stamp"], s)
            for g in rec.goals:
                st = by_stamp.get(g["stamp"])
                g["accepted"] = bool(st and st.accepted)
                g["message"] = st.message if st else None
            lim = rec.limits_change
            if lim.get("sent") and lim.get("message") is None and lim["stamp"] in by_stamp:
                st = by_stamp[lim["stamp"]]   # answered after the next goal: too late for it
                lim.update(accepted=bool(st.accepted), message=st.message, answered_late=True)
            rec.foreign_nodes = foreign_nodes(self.c.node)
            if rec.foreign_nodes:
                log(f"{spec.tag}: WARNING: other nodes on this ROS_DOMAIN_ID: {rec.foreign_nodes}")
            save_trajectories(d / "trajectories.npz", list(self.c.trajectories[n_traj0:]))
            rec.trajectories = str(d / "trajectories.npz")
            completed = True
        finally:
            try:
                self._stop(spec, ref, require_log=completed)
            finally:
                rec.wall_s = time.monotonic() - wall0
                (d / "run.json").write_text(json.dumps(asdict(rec), indent=1))
        acc = sum(1 for g in rec.goals if g.get("accepted"))
        log(f"{spec.tag}: done in {rec.wall_s:.1f} s: {acc}/{len(rec.goals)} goals accepted; log {ref}")
        return rec
