"""The ROS side of the skills experiment: the sim bridge and the cdmp node on one private
ROS_DOMAIN_ID, an rclpy client with the TeachSkill service client and the ExecuteSkill
ActionClient, teaching, the executions and the cancel, every trajectory received checked against
the limits and every /joint_states sample against the URDF's."""

from __future__ import annotations

import math
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.testing import Processes, bridge_argv, node_config, wait_for
from sim_bridge.trajchecks import trajectory_violations
from sim_bridge.values import seconds

from .design import RECORDED, RECORDED_N_BASIS, SKILL, Demonstration, Execution

TEACH_SERVICE = "/cdmp/cdmp/teach_skill"
RECORD_SERVICE = "/cdmp/cdmp/record_demonstration"
EXECUTE_ACTION = "/cdmp/cdmp/execute_skill"
SNAPSHOT_SERVICE = "/sim/snapshot"
CONTROLLER_TOPIC = "/cdmp/trajectory"   # the bridge's controller input (the teacher drives the arm on it)
STATUS_CANCELED = 5      # action_msgs/GoalStatus
STATUS_SUCCEEDED = 4


class Failure(RuntimeError):
    """A step of the experiment failed (the message says which and why)."""


def log(msg: str) -> None:
    print(f"[skills {time.strftime('%H:%M:%S')}] {msg}", flush=True)


@dataclass
class Limits:
    """The node's joints, its active position limits (robot.toml narrows none: the URDF's), the URDF
    limits and the velocity limits it plans with."""

    joints: list[str]
    lower: np.ndarray
    upper: np.ndarray
    urdf_lower: np.ndarray
    urdf_upper: np.ndarray
    vmax: np.ndarray


class Measured:
    """Every /joint_states sample of the active joints: the latest, and the count outside the URDF
    limits (with the worst excursion)."""

    def __init__(self, lim: Limits) -> None:
        self.lim = lim
        self.lock = threading.Lock()
        self.q: np.ndarray | None = None
        self.samples = 0
        self.violations = 0
        self.worst_outside_rad = 0.0
        self.closest_to_limit_rad = math.inf   # the smallest distance of a measured joint to a limit
        self.closest_joint = ""
        self.history: list[tuple[float, np.ndarray]] = []
        self.stamps: list[float] = []    # header.stamp [s] of each history sample
        self.link_min: dict[str, float] | None = None   # recording the smallest link distances when set

    def subscribe(self, node: Any) -> None:
        from cdmp_msgs.msg import LinkDistanceArray
        from sensor_msgs.msg import JointState

        node.create_subscription(JointState, "/joint_states", self._on, 100)
        node.create_subscription(LinkDistanceArray, "/cdmp/link_distances", self._ld, 100)

    def _ld(self, m: Any) -> None:
        """The bridge's link distances: the smallest per link while ``link_min`` is being recorded."""
        with self.lock:
            if self.link_min is None:
                return
            for x in m.distances:
                self.link_min[x.link_name] = min(self.link_min.get(x.link_name, math.inf), float(x.distance))

    def _on(self, m: Any) -> None:
        idx = {n: i for i, n in enumerate(m.name)}
        if not all(j in idx for j in self.lim.joints):
            return
        q = np.array([m.position[idx[j]] for j in self.lim.joints])
        below, above = self.lim.urdf_lower - q, q - self.lim.urdf_upper
        with self.lock:
            self.q = q
            self.samples += 1
            self.history.append((time.monotonic(), q))
            self.stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)
            out = float(max(below.max(), above.max()))
            if out > 0.0:
                self.violations += 1
                self.worst_outside_rad = max(self.worst_outside_rad, out)
            if -out < self.closest_to_limit_rad:
                self.closest_to_limit_rad = -out
                self.closest_joint = self.lim.joints[int(np.argmax(np.maximum(below, above)))]

    def positions(self) -> np.ndarray:
        with self.lock:
            if self.q is None:
                raise Failure("no /joint_states from the bridge")
            return self.q.copy()

    def at_rest(self, window: float = 0.3, tol: float = 2e-4) -> bool:
        """The joints moved less than ``tol`` rad over the last ``window`` s."""
        with self.lock:
            now = time.monotonic()
            recent = [q for t, q in self.history[-int(window * 200) - 5:] if now - t <= window]
            if len(recent) < 5 or now - self.history[-1][0] > 0.2:
                return False
            a = np.array(recent)
            return bool(np.max(a.max(axis=0) - a.min(axis=0)) < tol)


@dataclass
class Record:
    """What one execution sent and got back, with the trajectories received while it ran."""

    label: str
    kind: str                                 # "joint" | "cartesian" | "cancel"
    duration_s: float
    skill: str = SKILL
    goal_joints: list[str] = field(default_factory=list)
    goal_positions: list[float] = field(default_factory=list)
    goal_point_m: list[float] | None = None
    start: list[float] = field(default_factory=list)           # measured, all joints
    status: int = 0
    success: bool = False
    message: str = ""
    final_error_rad: float = math.nan
    ee_error_m: float | None = None
    points: int = 0
    feedback: int = 0
    last_progress: float | None = None
    trajectories: list[dict[str, Any]] = field(default_factory=list)   # times, positions (every point)
    samples_outside_limits: int = 0
    violations: list[str] = field(default_factory=list)
    stop_trajectory: bool = False
    measured_end: list[float] = field(default_factory=list)   # at rest after the result
    settled_error_rad: float | None = None     # measured at rest, from the last trajectory's last point
    reference_end_s: float | None = None           # the first trajectory's last time_from_start
    reference_within_tolerance_s: float | None = None  # ... from when it stays within 0.01 rad of its end
    snapshot: str | None = None
    node_status: list[str] = field(default_factory=list)   # the node's /cdmp/status messages on the execution
    time_scaling: float = 1.0       # the plan's time scaling by the kinematic limits (as the node reports it)
    board: bool = False
    min_link_distance_m: dict[str, float] | None = None   # measured by the bridge, with the board
    wall_s: float = 0.0

    def brief(self) -> dict[str, Any]:
        """The record without the trajectories' points (summary.json)."""
        d = dict(self.__dict__)
        d["trajectories"] = [{"points": len(t["times"]), "end_s": t["times"][-1] if t["times"] else 0.0}
                             for t in self.trajectories]
        return d


def check(traj: Any, lim: Limits) -> tuple[int, list[str], dict[str, Any]]:
    """(points with a joint outside the active limits, the violations of the trajectory's guarantees,
    the trajectory as times and positions)."""
    if list(traj.joint_names) != lim.joints:
        return len(traj.points), [f"joint_names {list(traj.joint_names)}, expected {lim.joints}"], \
            {"times": [], "positions": []}
    pos = np.array([list(p.positions) for p in traj.points])
    outside = int(np.count_nonzero(np.any((pos < lim.lower) | (pos > lim.upper), axis=1))) if len(pos) else 0
    bad = trajectory_violations(traj, lim.joints, lim.lower, lim.upper, lim.vmax, lim.urdf_lower, lim.urdf_upper)
    return outside, bad, {"times": [seconds(p.time_from_start) for p in traj.points], "positions": pos.tolist()}


def trajectory_msg(joints: list[str], times: np.ndarray, positions: np.ndarray, velocities: bool = False) -> Any:
    """A JointTrajectory of ``positions`` (n, len(joints)) at ``times``; with ``velocities``
    (finite differences, 0 at both ends) and header.stamp 0 (a controller starts it on receipt)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.joint_names = list(joints)
    v = np.gradient(positions, times, axis=0) if velocities else None
    if v is not None:
        v[0] = v[-1] = 0.0
    for k, (t, q) in enumerate(zip(times, positions)):
        p = JointTrajectoryPoint()
        p.positions = [float(x) for x in q]
        if v is not None:
            p.velocities = [float(x) for x in v[k]]
        ns = int(round(float(t) * 1e9))
        p.time_from_start = Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        msg.points.append(p)
    return msg


def recording_view(samples: list[tuple[float, np.ndarray]], stamps: list[float], lim: Limits) -> dict[str, Any]:
    """The recording as this client received /joint_states meanwhile: the spread of the arrival
    intervals against the header stamps', and the imitation RMSE (cdmp_py, the CDMP inside the
    limits, RECORDED_N_BASIS) of the same samples timed by their arrival and by their stamps."""
    import cdmp

    if len(samples) < 10:
        return {"samples": len(samples)}
    t_rx = np.array([t for t, _ in samples])
    t_st = np.array(stamps)
    q = np.array([x for _, x in samples])
    out: dict[str, Any] = {"samples": len(samples)}
    for name, t in (("arrival", t_rx - t_rx[0]), ("stamp", t_st - t_st[0])):
        keep = np.concatenate([[True], np.diff(t) > 0])
        tt, qq = t[keep], q[keep]
        d = np.diff(tt)
        rmse = math.nan
        try:
            p = cdmp.Primitive.imitate(tt, qq, limits=(lim.lower, lim.upper), n_basis=RECORDED_N_BASIS,
                                       boundary_margin=0.001)
            r = p.rollout(dt=0.001)
            grid, pos = np.asarray(r.times), np.asarray(r.positions)
            fit = np.column_stack([np.interp(tt, grid, pos[:, k]) for k in range(pos.shape[1])])
            rmse = float(np.sqrt(np.mean((fit - qq) ** 2, axis=0)).max())
        except Exception as e:  # noqa: BLE001  (a demonstration cdmp_py refuses: reported, not fatal)
            out[f"{name}_error"] = str(e)
        out[name] = {"interval_mean_s": float(d.mean()), "interval_std_s": float(d.std()),
                     "interval_max_s": float(d.max()), "imitation_rmse_rad": rmse}
    return out


def arrival(tr: dict[str, Any], tol: float = 0.01) -> tuple[float, float]:
    """(the trajectory's end [s], the time from which every joint stays within ``tol`` of its end)."""
    t, q = np.asarray(tr["times"]), np.asarray(tr["positions"])
    far = np.nonzero(np.max(np.abs(q - q[-1]), axis=1) > tol)[0]
    return float(t[-1]), float(t[far[-1] + 1] if len(far) else t[0])


class Rig:
    """The bridge, the node and the client of one run; ``close()`` stops all of them."""

    def __init__(self, out: Path, domain: int, env: dict[str, str], cdmp_bin: str, lim: Limits) -> None:
        self.out, self.domain, self.lim = out, domain, lim
        (out / "logs").mkdir(parents=True, exist_ok=True)
        self.procs = Processes(out / "logs", env)
        self.meas = Measured(lim)
        self.client: Any = None
        self.teach_cli: Any = None
        self.record_cli: Any = None
        self.snapshot_cli: Any = None
        self.teacher: Any = None
        self.action: Any = None
        self.cdmp_bin = cdmp_bin

    def start(self) -> None:
        from cdmp_msgs.action import ExecuteSkill
        from cdmp_msgs.srv import TeachSkill
        from rclpy.action import ActionClient
        from std_srvs.srv import SetBool, Trigger
        from trajectory_msgs.msg import JointTrajectory

        from sim_bridge.client import CdmpClient

        # positions and velocities: the bridge's controller interpolates cubics, exact through cdmp's
        # points (a quintic with the accelerations overshoots where they reverse; config/node.toml)
        cfg = node_config(self.out / "node.toml", fields='"positions_velocities"')
        skills_dir = self.out / "skills"
        log(f"ROS_DOMAIN_ID={self.domain}; bridge (scene empty, DIRECT) and node ({cfg}, skills.dir {skills_dir}); "
            f"logs in {self.out / 'logs'}")
        bridge = self.procs.start("bridge", bridge_argv(extra_args=["--ros-args", "-p",
                                                                    f"snapshot_dir:={self.out / 'logs'}"]))
        node = self.procs.start("node", [self.cdmp_bin, "node", "--config", str(cfg), "--ros-args", "-p",
                                         f"skills.dir:={skills_dir}"])

        def setup(n: Any) -> None:
            self.meas.subscribe(n)
            self.teach_cli = n.create_client(TeachSkill, TEACH_SERVICE)
            self.record_cli = n.create_client(SetBool, RECORD_SERVICE)
            self.snapshot_cli = n.create_client(Trigger, SNAPSHOT_SERVICE)
            self.teacher = n.create_publisher(JointTrajectory, CONTROLLER_TOPIC, 10)
            self.action = ActionClient(n, ExecuteSkill, EXECUTE_ACTION)

        self.client = CdmpClient(domain_id=self.domain, name="skills_experiment", setup=setup)
        deadline = time.monotonic() + 90.0
        while not self.client.wait_connected(timeout=1.0):
            for p in (node, bridge):
                if not p.alive():
                    raise Failure(f"the {p.name} stopped: {p.output().strip().splitlines()[-3:]}")
            if time.monotonic() > deadline:
                raise Failure("the node or the bridge did not come up within 90 s (logs in "
                              f"{self.out / 'logs'})")
        if not self.client.wait_ready(timeout=60.0):
            raise Failure("the node did not get the bridge's /joint_states within 60 s")
        wait_for(lambda: self.meas.q is not None, 30.0, "/joint_states of the bridge")
        if not self.teach_cli.wait_for_service(timeout_sec=20.0):
            raise Failure(f"service {TEACH_SERVICE} not available within 20 s")
        if not self.action.wait_for_server(timeout_sec=20.0):
            raise Failure(f"action server {EXECUTE_ACTION} not available within 20 s")
        log("bridge and node up; teach_skill and execute_skill available")

    def close(self) -> None:
        try:
            if self.client is not None:
                self.client.close()
        finally:
            self.procs.stop_all()

    def alive(self) -> dict[str, bool]:
        return {p.name: p.alive() for p in self.procs.procs}

    # -- teaching ------------------------------------------------------------------------------
    def call(self, cli: Any, req: Any, name: str, timeout: float = 20.0) -> Any:
        if not cli.wait_for_service(timeout_sec=timeout):
            raise Failure(f"service {name} not available within {timeout} s")
        fut = cli.call_async(req)
        wait_for(fut.done, timeout, f"the reply of {name}")
        return fut.result()

    def teach(self, demo: Demonstration | None, name: str = SKILL, n_basis: int = 0) -> Any:
        """``demo`` taught as ``name`` (None: the last recording, empty points) with ``n_basis``
        basis functions (0: the node's plan.n_basis)."""
        from cdmp_msgs.srv import TeachSkill
        from trajectory_msgs.msg import JointTrajectory

        req = TeachSkill.Request()
        req.name, req.n_basis, req.overwrite = name, n_basis, True
        req.demonstration = trajectory_msg(demo.joints, demo.times, demo.positions) if demo else JointTrajectory()
        return self.call(self.teach_cli, req, TEACH_SERVICE)

    def drive_and_record(self, demo: Demonstration) -> dict[str, Any]:
        """Kinesthetic teaching in the simulator: the arm to the demonstration's start (a node goal),
        recording on (~/record_demonstration), the arm driven through the demonstration (a trajectory
        on the bridge's controller input, the other joints held), recording off, the recording
        taught as RECORDED."""
        from std_srvs.srv import SetBool

        c, lim = self.client, self.lim
        idx = [lim.joints.index(j) for j in demo.joints]
        st = c.wait_status(c.publish_goal(demo.joints, demo.positions[0].tolist()), timeout=10.0)
        if not (st and st.accepted):
            raise Failure(f"the goal to the demonstration's start was refused: {st.message if st else 'no answer'}")
        wait_for(lambda: float(np.max(np.abs(self.meas.positions()[idx] - demo.positions[0]))) < 2e-3, 15.0,
                 "the arm at the demonstration's start")
        self.wait_rest()
        q = self.meas.positions()
        full = np.repeat(q[None, :], len(demo.times), axis=0)
        full[:, idx] = demo.positions
        on = self.call(self.record_cli, SetBool.Request(data=True), RECORD_SERVICE)
        if not on.success:
            raise Failure(f"{RECORD_SERVICE} true: {on.message}")
        k0 = len(self.meas.history)
        t0 = time.monotonic()
        self.teacher.publish(trajectory_msg(lim.joints, demo.times, full, velocities=True))
        wait_for(lambda: time.monotonic() - t0 > float(demo.times[-1]) + 0.2 and self.meas.at_rest(),
                 float(demo.times[-1]) + 10.0, "the arm at rest after the demonstration")
        off = self.call(self.record_cli, SetBool.Request(data=False), RECORD_SERVICE)
        if not off.success:
            raise Failure(f"{RECORD_SERVICE} false: {off.message}")
        with self.meas.lock:
            seen = (self.meas.history[k0:], self.meas.stamps[k0:])
        rep = self.teach(None, RECORDED, RECORDED_N_BASIS)
        log(f"recorded while driving the arm through the demonstration: {off.message!r}; taught '{RECORDED}': "
            f"success {rep.success}, rmse_rad {rep.rmse_rad:.5f}; {rep.message!r}")
        if not rep.success:
            raise Failure(f"teach_skill refused the recording: {rep.message}")
        return {"record_reply": str(off.message), "success": bool(rep.success), "message": str(rep.message),
                "rmse_rad": float(rep.rmse_rad), "skill_file": str(rep.skill_file), "n_basis": RECORDED_N_BASIS,
                "this_client's_view": recording_view(seen[0], seen[1], lim)}

    def board(self, on: bool) -> None:
        """The reaching experiment's board (config/scenes.toml) on /cdmp/obstacles, or every obstacle deleted."""
        from visualization_msgs.msg import Marker

        from sim_bridge.client import marker

        from ..reach.board import board_marker, board_of_scene

        c = self.client
        mk = board_marker(board_of_scene()) if on else marker(action=Marker.DELETEALL)
        st = c.wait_status(c.publish_markers([mk]), timeout=10.0)
        if not (st and st.accepted):
            why = st.message if st else "no answer"
            raise Failure(f"the board {'marker' if on else 'deletion'} was refused: {why}")
        what = "the reaching scene's board on /cdmp/obstacles" if on else "obstacles deleted"
        log(f"{what}: {st.message}")

    def snapshot(self, dest: Path) -> str | None:
        """A PNG of the live scene (the bridge's sim/snapshot) copied to ``dest``; None: it failed."""
        import shutil

        from std_srvs.srv import Trigger

        r = self.call(self.snapshot_cli, Trigger.Request(), SNAPSHOT_SERVICE)
        if not r.success:
            log(f"snapshot failed: {r.message}")
            return None
        shutil.copyfile(r.message, dest)
        return str(dest)

    # -- executions ----------------------------------------------------------------------------
    def goal_msg(self, ex: Execution) -> Any:
        from cdmp_msgs.action import ExecuteSkill

        g = ExecuteSkill.Goal()
        g.skill, g.duration_s = ex.skill, float(ex.duration_s)
        if ex.point is not None:
            g.goal_point.header.frame_id = "world"
            g.goal_point.point.x, g.goal_point.point.y, g.goal_point.point.z = (float(v) for v in ex.point)
        else:
            g.goal.name, g.goal.position = list(ex.joints), [float(v) for v in ex.positions]
        return g

    def wait_rest(self, timeout: float = 10.0) -> None:
        wait_for(self.meas.at_rest, timeout, "the arm at rest")

    def execute(self, ex: Execution, demo_duration: float) -> Record:
        """Sends ``ex``, waits for its result (cancelling it mid-motion when ``ex.cancel_after_rad``),
        checks the trajectories received meanwhile."""
        c, lim = self.client, self.lim
        kind = "cancel" if ex.cancel_after_rad is not None else ("cartesian" if ex.cartesian else "joint")
        r = Record(ex.label, kind, ex.duration_s or demo_duration, ex.skill, list(ex.joints), list(ex.positions),
                   list(ex.point) if ex.point is not None else None)
        self.wait_rest()
        if ex.board:
            self.board(True)
            r.board = True
            with self.meas.lock:
                self.meas.link_min = {}
        q0 = self.meas.positions()
        r.start = q0.tolist()
        n0, s0 = len(c.trajectories), len(c.statuses)
        wall0 = time.monotonic()
        fb: list[Any] = []
        fut = self.action.send_goal_async(self.goal_msg(ex), feedback_callback=lambda f: fb.append(f.feedback))
        wait_for(fut.done, 10.0, f"the acceptance of '{ex.label}'")
        handle = fut.result()
        if not handle.accepted:
            raise Failure(f"'{ex.label}': goal rejected by {EXECUTE_ACTION}")
        n_stop = None
        if ex.cancel_after_rad is not None:
            wait_for(lambda: len(c.trajectories) > n0, 10.0, f"the trajectory of '{ex.label}'")
            moved = float(ex.cancel_after_rad)
            wait_for(lambda: float(np.max(np.abs(self.meas.positions() - q0))) > moved, r.duration_s,
                     f"the arm moving {moved} rad in '{ex.label}'")
            n_stop = len(c.trajectories)
            cfut = handle.cancel_goal_async()
            wait_for(cfut.done, 10.0, f"the cancel reply of '{ex.label}'")
        res_fut = handle.get_result_async()
        wait_for(res_fut.done, r.duration_s + 20.0, f"the result of '{ex.label}'")
        res = res_fut.result()
        r.status, r.success, r.message = int(res.status), bool(res.result.success), str(res.result.message)
        r.final_error_rad = float(res.result.final_error_rad)
        r.ee_error_m = float(res.result.ee_error_m) if ex.cartesian else None
        r.points = int(res.result.points)
        if n_stop is not None:
            try:
                wait_for(lambda: len(c.trajectories) > n_stop, 5.0, "the stopping trajectory")
                r.stop_trajectory = True
            except AssertionError:
                r.stop_trajectory = False
            self.wait_rest()
        time.sleep(0.1)  # a trajectory published with the result may still be on its way
        for t_rx, traj in list(c.trajectories[n0:]):
            outside, bad, tr = check(traj, lim)
            tr["received_s"] = round(t_rx - wall0, 4)
            r.samples_outside_limits += outside
            r.violations += bad
            r.trajectories.append(tr)
        if r.trajectories and r.trajectories[0]["times"]:
            r.reference_end_s, r.reference_within_tolerance_s = arrival(r.trajectories[0])
        r.node_status = [st.message for st in list(c.statuses[s0:]) if "execute_skill" in st.input]
        scaled = [float(m.group(1)) for msg in r.node_status for m in [re.search(r"time scaling x([0-9.]+)", msg)] if m]
        r.time_scaling = max(scaled, default=1.0)
        r.feedback = len(fb)
        r.last_progress = float(fb[-1].progress) if fb else None
        if ex.board:
            with self.meas.lock:
                r.min_link_distance_m, self.meas.link_min = self.meas.link_min, None
            self.board(False)
        self.wait_rest()
        r.measured_end = self.meas.positions().tolist()
        if r.trajectories and r.trajectories[-1]["positions"]:
            end = np.asarray(r.trajectories[-1]["positions"][-1])
            r.settled_error_rad = float(np.max(np.abs(np.asarray(r.measured_end) - end)))
        if ex.snapshot:
            r.snapshot = self.snapshot(self.out / "snapshot.png")
        r.wall_s = round(time.monotonic() - wall0, 2)
        ee = f", ee_error_m {r.ee_error_m:.4f}" if r.ee_error_m is not None else ""
        log(f"{ex.label}: status {r.status}, success {r.success}, final_error_rad {r.final_error_rad:.4f}{ee}, "
            f"{r.points} points, {len(r.trajectories)} trajectories, {r.samples_outside_limits} samples outside "
            f"the limits, {len(r.violations)} violations; reference {r.reference_end_s} s long (time scaling "
            f"x{r.time_scaling:g} by the kinematic limits), within 0.01 rad of its end from "
            f"{r.reference_within_tolerance_s} s; {r.message!r}")
        return r
