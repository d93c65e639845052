"""The rclpy node ``sim_bridge``: a thin shell around the core modules.

    python -m sim_bridge.node --config config/robot.toml --scenes config/scenes.toml
        [--namespace ns] [--scene empty] [--gui] [--snapshot PATH]

``--config`` is any robot config: config/robot.toml (the iCub's torso and left arm),
config/robots/panda.toml, iiwa.toml, icub_two_arms.toml (one bridge for two arm controllers).

Topics and services (relative names, so ``--namespace ns`` puts them all under /ns):
  sub  cdmp/trajectory       trajectory_msgs/JointTrajectory   tracked; a new one preempts the joints it names
  sub  cdmp/obstacles        visualization_msgs/MarkerArray    CUBE/SPHERE/CYLINDER, ADD/DELETE/DELETEALL
  pub  joint_states          sensor_msgs/JointState            every movable joint (effort = CT torque)
  pub  cdmp/link_distances   cdmp_msgs/LinkDistanceArray       monitored links x obstacles
  pub  sim/status            diagnostic_msgs/DiagnosticArray   accepted / rejected inputs, with reasons
  pub  sim/joint_stops       cdmp_msgs/JointLimits (latched)   the plant's hard stops (CDMP limits widened)
  srv  sim/execute_rollout   cdmp_msgs/srv/ExecuteRollout      in a separate process and pybullet world
  srv  sim/reset             std_srvs/Trigger                  live robot back to the scene start, at rest
  srv  sim/snapshot          std_srvs/Trigger                  PNG of the live scene; message = path
  srv  sim/release_ball      std_srvs/Trigger                  release the ball held in the live scene

``--reference-log FILE`` (opt-in) records the reference the live controller follows at every physics
step, the measured positions and every trajectory received, and writes FILE (.npz) when the bridge
closes (``sim_bridge.reflog``).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from .config import ConfigError, MarkerRules, ObstacleSpec, load_marker_rules, load_robot, load_scenes, repo_root
from .control import JointTrajectoryData, TrajectoryError, validate_trajectory
from .live import LiveLoop, LiveSample, SampleQueue
from .reflog import ReferenceLog, TrajectoryEvent
from .rollout import RolloutResult, Simulation
from .scene import ObstacleError, validate_obstacle
from .worker import RolloutJob, RolloutWorker

# isort: split
import rclpy  # noqa: E402  (after the core: the core must import without ROS)
from builtin_interfaces.msg import Time as TimeMsg  # noqa: E402
from cdmp_msgs.msg import JointLimits, LinkDistanceArray  # noqa: E402
from cdmp_msgs.msg import LinkDistance as LinkDistanceMsg  # noqa: E402
from cdmp_msgs.srv import ExecuteRollout  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from geometry_msgs.msg import Point, Vector3  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

SHAPES = {Marker.CUBE: "box", Marker.SPHERE: "sphere", Marker.CYLINDER: "cylinder"}
WORLD_FRAMES = ("", "world")


DEFAULT_MARKER_RULES = MarkerRules()


def marker_to_obstacle(m: Marker, rules: MarkerRules = DEFAULT_MARKER_RULES, i: int = 0) -> ObstacleSpec:
    """Convert the ADD marker `markers[i]` under `rules`; raise ObstacleError naming the field and
    value (the node's rules and wording)."""
    oid = f"{m.ns}/{m.id}"
    if m.type not in SHAPES:
        raise ObstacleError(f"markers[{i}].type = {m.type} is not an obstacle shape "
                            "(CUBE = 1, SPHERE = 2, CYLINDER = 3)")
    if m.header.frame_id and m.header.frame_id not in rules.frames:
        raise ObstacleError(f"markers[{i}].header.frame_id = '{m.header.frame_id}' is not an accepted frame "
                            f"(accepted: {', '.join(rules.frames)}; no tf lookup)")
    s = m.scale
    for axis, v in (("x", s.x), ("y", s.y), ("z", s.z)):
        if not math.isfinite(v):
            raise ObstacleError(f"markers[{i}].scale.{axis} = {v} is not finite")
        if v <= 0:
            raise ObstacleError(f"markers[{i}].scale.{axis} = {v}: an obstacle needs a size > 0")
        if v > rules.max_size_m:
            raise ObstacleError(f"markers[{i}].scale.{axis} = {v} is larger than the largest accepted size "
                                f"{rules.max_size_m} m")
    p, o = m.pose.position, m.pose.orientation
    for axis, v in (("x", p.x), ("y", p.y), ("z", p.z)):
        if not math.isfinite(v):
            raise ObstacleError(f"markers[{i}].pose.position.{axis} = {v} is not finite")
        if abs(v) > rules.max_coordinate_m:
            raise ObstacleError(f"markers[{i}].pose.position.{axis} = {v} is beyond the largest accepted "
                                f"|coordinate| {rules.max_coordinate_m} m")
    q = (o.x, o.y, o.z, o.w)
    norm = math.sqrt(sum(v * v for v in q))
    if not (math.isfinite(norm) and norm >= 1e-6):
        raise ObstacleError(f"markers[{i}].pose.orientation = {q} is not a rotation (norm {norm})")
    c = m.color
    color = (c.r, c.g, c.b, c.a if c.a > 0 else 1.0)
    spec = ObstacleSpec(oid, SHAPES[m.type], (s.x, s.y, s.z), (p.x, p.y, p.z), tuple(v / norm for v in q), color)
    validate_obstacle(spec)
    return spec


def apply_markers(current: dict[str, ObstacleSpec], markers: list[Marker],
                  rules: MarkerRules) -> dict[str, ObstacleSpec]:
    """The obstacles after a MarkerArray, atomically (the node's rule): one bad marker raises
    ObstacleError and nothing changes. DELETEALL clears the marker's namespace (all with ns "")."""
    if not markers:
        raise ObstacleError("markers is empty: nothing to add or delete (send a DELETEALL marker to clear)")
    nxt = dict(current)
    for i, m in enumerate(markers):
        oid = f"{m.ns}/{m.id}"
        if m.action == Marker.ADD:
            nxt[oid] = marker_to_obstacle(m, rules, i)
        elif m.action == Marker.DELETE:
            if nxt.pop(oid, None) is None:
                raise ObstacleError(f"markers[{i}]: DELETE of unknown obstacle '{oid}'")
        elif m.action == Marker.DELETEALL:
            for k in [k for k in nxt if not m.ns or k.startswith(m.ns + "/")]:
                nxt.pop(k)
        else:
            raise ObstacleError(f"markers[{i}].action = {m.action} is not ADD (0), DELETE (2) or DELETEALL (3)")
        if len(nxt) > rules.max_obstacles:
            raise ObstacleError(f"markers would hold {len(nxt)} obstacles, more than inputs.max_obstacles = "
                                f"{rules.max_obstacles}")
    return nxt


def _stamp_msg(ns: int) -> TimeMsg:
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class SimBridge(Node):
    def __init__(self, robot_path: str, scenes_path: str, namespace: str = "", scene: str = "empty",
                 gui: bool = False, node_config: str | None = None, live: bool = True,
                 reference_log: str | None = None) -> None:
        super().__init__("sim_bridge", namespace=namespace)
        self.cfg = load_robot(robot_path)
        self.marker_rules = load_marker_rules(node_config)
        self.scenes = load_scenes(scenes_path)
        self.declare_parameter("scene", scene)
        self.declare_parameter("joint_state_hz", self.cfg.joint_state_hz)
        self.declare_parameter("link_distance_hz", self.cfg.link_distance_hz)
        self.declare_parameter("snapshot_dir", str(self.cfg.root / "build" / "snapshots"))
        if scene not in self.scenes:
            raise ValueError(f"--scene {scene!r} unknown; configured scenes: {sorted(self.scenes)}")
        self.lock = threading.Lock()               # guards the live simulation and the markers
        self.live = Simulation(self.cfg, self.scenes, gui=gui)
        self.markers: dict[str, ObstacleSpec] = {}  # mirrored from cdmp/obstacles
        self.loop: LiveLoop | None = None
        self._reset_live(scene)
        self.worker = RolloutWorker(str(Path(robot_path).resolve()), str(Path(scenes_path).resolve()))
        self.active = list(self.cfg.active_joints)
        self.link_ids = [self.live.plant.link_index[n] for n in self.cfg.monitored_links]

        # two single-threaded executors (see main()): this node's inputs and services in one, the
        # long sim/execute_rollout calls on a node of their own in the other. (rclpy's
        # MultiThreadedExecutor busy-waits while a mutually exclusive callback runs: measured here
        # holding the GIL ~25 % of the time and delaying the physics and publisher threads by up
        # to 0.3 s.)
        self.rollout_node = Node("sim_bridge_rollouts", namespace=namespace)
        self.pub_js = self.create_publisher(JointState, "joint_states", 10)
        self.pub_ld = self.create_publisher(LinkDistanceArray, "cdmp/link_distances", 10)
        self.pub_status = self.create_publisher(DiagnosticArray, "sim/status", 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_stops = self.create_publisher(JointLimits, "sim/joint_stops", latched)
        stops = JointLimits()
        stops.header.stamp = self.get_clock().now().to_msg()
        stops.name = [s.joint for s in self.live.plant.joint_stops]
        stops.lower = [float(s.stop_lower) for s in self.live.plant.joint_stops]
        stops.upper = [float(s.stop_upper) for s in self.live.plant.joint_stops]
        self.pub_stops.publish(stops)
        self.create_subscription(JointTrajectory, "cdmp/trajectory", self.on_trajectory, 10)
        self.create_subscription(MarkerArray, "cdmp/obstacles", self.on_markers, 10)
        self.rollout_node.create_service(ExecuteRollout, "sim/execute_rollout", self.on_execute_rollout)
        self.create_service(Trigger, "sim/reset", self.on_reset)
        self.create_service(Trigger, "sim/snapshot", self.on_snapshot)
        self.create_service(Trigger, "sim/release_ball", self.on_release_ball)
        js_hz = float(self.get_parameter("joint_state_hz").value)
        ld_hz = float(self.get_parameter("link_distance_hz").value)
        self.live_running = live
        self.samples = SampleQueue()
        self.publisher: threading.Thread | None = None
        self.reflog: ReferenceLog | None = None
        self.reflog_path = reference_log
        if live and reference_log:
            self.reflog = ReferenceLog(self.active, self.cfg.physics_hz)
        if live:
            # physics in a thread of its own against the clock; samples published from another
            # thread, stamped with the instant of their simulated time (sim_bridge.live)
            self.loop = LiveLoop(self.live, self.lock, self.samples.put, self.cfg.monitored_links,
                                 self.cfg.distance_max, physics_hz=self.cfg.physics_hz,
                                 joint_state_hz=js_hz, distance_hz=ld_hz)
            self.loop.on_lag = self._on_lag
            if self.reflog is not None:
                self.loop.on_step = self.reflog.record_step
                self.get_logger().info(f"reference log: every physics step ({self.cfg.physics_hz:.0f} Hz), "
                                       f"written to {reference_log} on exit")
            self.loop.start()
            self.publisher = threading.Thread(target=self._publish_samples, name="sim_bridge_publish",
                                              daemon=True)
            self.publisher.start()
        if not live:
            self.get_logger().info("rollouts only (--rollouts-only): no live simulation, no joint_states, "
                                   "no link distances; sim/execute_rollout serves at the simulator's own pace")
        self.get_logger().info(
            f"sim_bridge up: scene {scene!r}, {len(self.active)} active joints, physics "
            f"{self.cfg.physics_hz:.0f} Hz, joint_states {js_hz:g} Hz, link_distances {ld_hz:g} Hz; "
            "hard stops " + ", ".join(f"{s.joint} [{s.stop_lower:.3f}, {s.stop_upper:.3f}]"
                                      for s in self.live.plant.joint_stops))

    # -- live simulation --------------------------------------------------------------------
    def _reset_live(self, scene: str) -> None:
        """Reset the live simulation (call with the lock held, or before the loop starts)."""
        self.live.reset(scene, extra_obstacles=list(self.markers.values()))
        if self.loop is not None:
            self.loop.restart_clock()
        self.lag_warned = False

    def _sim_time_of(self, stamp_ns: int) -> float:
        if self.loop is not None:
            return self.loop.sim_time_of(stamp_ns)
        return self.live.t + (stamp_ns - self.get_clock().now().nanoseconds) * 1e-9

    def _on_lag(self, steps: int) -> None:
        if not self.lag_warned:
            self.get_logger().warning(f"live simulation {steps} steps behind real time: dropping time "
                                      "(warned once per reset)")
            self.lag_warned = True

    def _publish_samples(self) -> None:
        """The publisher thread: every sample of the physics thread, in order."""
        while not self.samples.closed:
            s = self.samples.get(0.2)
            if s is None:
                continue
            try:
                if s.q is not None:
                    self.publish_joint_state(s)
                if s.distances is not None:
                    self.publish_link_distances(s)
            except Exception as e:  # noqa: BLE001 - a failed publish (shutdown) must not kill the thread
                if self.samples.closed:
                    return
                self.get_logger().error(f"publishing a live sample failed: {e}")

    def publish_joint_state(self, s: LiveSample) -> None:
        assert s.q is not None and s.dq is not None and s.tau is not None
        msg = JointState()
        msg.header.stamp = _stamp_msg(s.stamp_ns)
        msg.name = self.live.plant.movable_names
        msg.position, msg.velocity, msg.effort = s.q.tolist(), s.dq.tolist(), s.tau.tolist()
        self.pub_js.publish(msg)

    def publish_link_distances(self, s: LiveSample) -> None:
        ds = s.distances or []
        msg = LinkDistanceArray()
        msg.header.stamp = _stamp_msg(s.stamp_ns)
        msg.header.frame_id = "world"
        for d in ds:
            m = LinkDistanceMsg()
            m.link_name, m.obstacle_id, m.distance = d.link_name, d.obstacle_id, float(d.distance)
            m.point_on_link = Point(x=float(d.point_on_link[0]), y=float(d.point_on_link[1]),
                                    z=float(d.point_on_link[2]))
            m.point_on_link_local = Point(x=float(d.point_on_link_local[0]), y=float(d.point_on_link_local[1]),
                                          z=float(d.point_on_link_local[2]))
            m.point_on_obstacle = Point(x=float(d.point_on_obstacle[0]), y=float(d.point_on_obstacle[1]),
                                        z=float(d.point_on_obstacle[2]))
            m.normal = Vector3(x=float(d.normal[0]), y=float(d.normal[1]), z=float(d.normal[2]))
            msg.distances.append(m)
        self.pub_ld.publish(msg)

    def status(self, name: str, ok: bool, message: str, values: dict[str, Any] | None = None,
               quiet: bool = False) -> None:
        """Publish a status on sim/status and log it (an accepted ``quiet`` one at debug level only:
        rclpy's logging costs about a millisecond a call, too much for 100 Hz streams)."""
        if ok and quiet:
            self.get_logger().debug(f"{name}: {message}")
        elif ok:
            self.get_logger().info(f"{name}: {message}")
        else:
            self.get_logger().error(f"{name}: {message}")
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=DiagnosticStatus.OK if ok else DiagnosticStatus.ERROR,
                              name=f"sim_bridge/{name}", message=message, hardware_id="pybullet")
        st.values = [KeyValue(key=k, value=str(v)) for k, v in (values or {}).items()]
        arr.status = [st]
        self.pub_status.publish(arr)

    # -- inputs -----------------------------------------------------------------------------
    def _parse_trajectory(self, msg: JointTrajectory) -> JointTrajectoryData:
        pts = msg.points
        return validate_trajectory(
            list(msg.joint_names),
            [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts],
            [list(p.positions) for p in pts],
            [list(p.velocities) for p in pts],
            [list(p.accelerations) for p in pts],
            self.active)

    def on_trajectory(self, msg: JointTrajectory) -> None:
        if not self.live_running:
            self.status("trajectory", False, "cdmp/trajectory ignored: this bridge serves rollouts only "
                        "(started with --rollouts-only)")
            return
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        try:
            traj = self._parse_trajectory(msg)
        except TrajectoryError as e:
            with self.lock:
                self._log_trajectory(msg, stamp_ns, math.nan, False, str(e))
            self.status("trajectory", False, f"rejected cdmp/trajectory: {e}")
            return
        with self.lock:
            # a zero stamp starts on receipt; another starts at the simulated instant of the stamp
            t_start = self.live.t if stamp_ns == 0 else self._sim_time_of(stamp_ns)
            dq_before = self.live.ctrl.reference(self.live.t)[1] if self.reflog is not None else None
            try:
                self.live.ctrl.set_trajectory(traj, t_start, self.live.t)
                refused: TrajectoryError | None = None
            except TrajectoryError as e:
                refused = e
            self._log_trajectory(msg, stamp_ns, t_start, refused is None, "" if refused is None else str(refused),
                                 dq_before)
        if refused is not None:
            self.status("trajectory", False, f"rejected cdmp/trajectory: {refused}")
            return
        self.status("trajectory", True, f"tracking {len(traj.times)} points over {traj.times[-1]:.3f} s "
                    f"for {traj.joint_names}", quiet=True)

    def _log_trajectory(self, msg: JointTrajectory, stamp_ns: int, t_start: float, accepted: bool,
                        message: str, dq_before: Any = None) -> None:
        """The reference log's event of a trajectory received (with the lock held; ``dq_before``:
        the reference velocity before it, else read now)."""
        if self.reflog is None:
            return
        if dq_before is None:
            dq_before = self.live.ctrl.reference(self.live.t)[1]
        p0 = msg.points[0] if msg.points else None
        self.reflog.event(TrajectoryEvent(
            t=self.live.t, wall_ns=time.time_ns(), stamp_ns=stamp_ns, t_start=float(t_start), points=len(msg.points),
            joints=list(msg.joint_names), first_positions=[] if p0 is None else [float(v) for v in p0.positions],
            first_velocities=[] if p0 is None else [float(v) for v in p0.velocities],
            reference_velocity=[float(v) for v in dq_before], accepted=accepted, message=message))

    def on_markers(self, msg: MarkerArray) -> None:
        with self.lock:
            try:
                nxt = apply_markers(self.markers, list(msg.markers), self.marker_rules)
            except ObstacleError as e:
                self.status("obstacles", False, f"rejected cdmp/obstacles: {e}", {"applied": 0, "rejected": 1})
                return
            for k in [k for k in self.markers if k not in nxt or nxt[k] != self.markers[k]]:
                self.live.scene.delete_obstacle(k)
            for k, spec in nxt.items():
                if self.markers.get(k) != spec:
                    self.live.scene.add_obstacle(spec)
            self.markers = nxt
        self.status("obstacles", True, f"applied {len(msg.markers)} markers; {len(self.markers)} obstacles mirrored")

    # -- services ---------------------------------------------------------------------------
    def on_reset(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        scene = str(self.get_parameter("scene").value)
        with self.lock:
            try:
                self._reset_live(scene)
                res.success, res.message = True, f"reset to scene {scene!r} start, at rest"
            except (KeyError, ObstacleError) as e:
                res.success, res.message = False, str(e)
        return res

    def on_release_ball(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        with self.lock:
            if self.live.scene.ball_constraint is None:
                res.success, res.message = False, f"no ball held in the live scene {self.live.scene_name!r}"
            else:
                self.live.scene.release_ball()
                res.success, res.message = True, "ball released"
        return res

    def on_snapshot(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        from .snapshot import snapshot

        d = Path(str(self.get_parameter("snapshot_dir").value))
        ns = self.get_namespace().strip("/").replace("/", "_") or "root"
        path = d / f"sim_{ns}_{time.strftime('%Y%m%d_%H%M%S')}_{int(time.time() * 1000) % 1000:03d}.png"
        try:
            # the live simulation pauses while rendering (not counted as lag)
            with self.loop.paused() if self.loop is not None else self.lock:
                snapshot(self.live, path)
            res.success, res.message = True, str(path)
        except Exception as e:  # noqa: BLE001 - reported in the reply
            res.success, res.message = False, f"snapshot failed: {e}"
        return res

    def on_execute_rollout(self, req: ExecuteRollout.Request, res: ExecuteRollout.Response) -> ExecuteRollout.Response:
        res.joint_names = self.active
        res.min_link_distance = math.inf
        res.ball_final = Point(x=math.nan, y=math.nan, z=math.nan)
        if req.scene not in self.scenes:
            res.success, res.message = False, f"scene = {req.scene!r} unknown; configured scenes: {sorted(self.scenes)}"
            self.get_logger().error(f"execute_rollout: {res.message}")
            return res
        try:
            traj = self._parse_trajectory(req.trajectory)
        except TrajectoryError as e:
            res.success, res.message = False, f"trajectory: {e}"
            self.get_logger().error(f"execute_rollout: {res.message}")
            return res
        if not (math.isfinite(req.settle_time) and 0.0 <= req.settle_time <= 60.0):
            res.success, res.message = False, f"settle_time = {req.settle_time} s must be in [0, 60]"
            self.get_logger().error(f"execute_rollout: {res.message}")
            return res
        if traj.times[-1] > 600.0:
            res.success, res.message = False, f"trajectory lasts {traj.times[-1]} s; at most 600 s"
            return res
        with self.lock:
            extra = [m for k, m in self.markers.items()]
        job = RolloutJob(req.scene, traj, float(req.settle_time), max(1, int(req.sample_stride)),
                         bool(req.release_ball), extra)
        r: RolloutResult = self.worker.run(job, timeout=30.0 + 2.0 * (traj.times[-1] + req.settle_time))
        res.success, res.message = r.success, r.message
        if not r.success:
            self.get_logger().error(f"execute_rollout: {r.message}")
            return res
        res.dt = float(r.dt)
        res.torque_sq = r.torque_sq.astype(float).tolist()
        res.qdd_sq = r.qdd_sq.astype(float).tolist()
        res.positions = r.positions.astype(float).ravel().tolist()
        res.ee_path = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in r.ee_path]
        res.min_link_distance = float(r.min_link_distance)
        res.task_success = bool(r.task_success)
        b = r.ball_final
        res.ball_final = Point(x=float(b[0]), y=float(b[1]), z=float(b[2]))
        res.limit_violations = int(r.limit_violations)
        res.max_limit_violation = float(r.max_limit_violation)
        res.tracking_rmse = float(r.tracking_rmse)
        res.sim_time = float(r.sim_time)
        res.wall_time = float(r.wall_time)
        self.get_logger().info(f"execute_rollout {req.scene}: {r.sim_time:.2f} s simulated in {r.wall_time:.2f} s "
                               f"({r.sim_time / max(r.wall_time, 1e-9):.1f}x), task_success={r.task_success}")
        return res

    def close(self) -> None:
        if self.loop is not None:
            self.loop.stop()
        if self.reflog is not None and self.reflog_path:
            if self.loop is not None:
                self.reflog.meta.update(lag_events=self.loop.lag_events, dropped_s=self.loop.dropped_s)
            path = self.reflog.save(self.reflog_path)
            self.get_logger().info(f"reference log: {len(self.reflog)} steps, {len(self.reflog.events)} "
                                   f"trajectories written to {path}")
        self.samples.close()
        if self.publisher is not None:
            self.publisher.join(2.0)
        self.worker.close()
        with self.lock:
            self.live.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default=str(repo_root() / "config" / "robot.toml"))
    ap.add_argument("--scenes", default=str(repo_root() / "config" / "scenes.toml"))
    ap.add_argument("--node-config", default=str(repo_root() / "config" / "node.toml"),
                    help="node config whose [inputs] give the marker rules (the node's own)")
    ap.add_argument("--namespace", default="")
    ap.add_argument("--scene", default="empty", help="scene of the live simulation")
    ap.add_argument("--gui", action="store_true", help="pybullet GUI for the live simulation")
    ap.add_argument("--snapshot", default=None, metavar="PATH", help="write a PNG of the live scene at start-up")
    ap.add_argument("--rollouts-only", action="store_true",
                    help="serve sim/execute_rollout only: no live simulation, /joint_states or link distances "
                         "(a learning bridge: the live loop takes about 22 %% of a core)")
    ap.add_argument("--reference-log", default=None, metavar="FILE",
                    help="record the reference the live controller follows at every physics step, the measured "
                         "positions and every trajectory received; written to FILE (.npz) on exit")
    a, ros_args = ap.parse_known_args(argv)
    # our own SIGINT/SIGTERM handling: set a flag, leave the spin loop, shut down in order
    # (rclpy's handlers shut the context down under a spinning executor, which can raise)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    rclpy.init(args=[sys.argv[0], *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node: SimBridge | None = None
    executors: list[SingleThreadedExecutor] = []
    rc = 0
    try:
        node = SimBridge(a.config, a.scenes, a.namespace, a.scene, a.gui, a.node_config, live=not a.rollouts_only,
                         reference_log=a.reference_log)
        if a.snapshot:
            from .snapshot import snapshot

            with node.loop.paused() if node.loop is not None else node.lock:
                path = snapshot(node.live, a.snapshot)
            node.get_logger().info(f"snapshot written to {path}")
        spinners = []
        for n, name in ((node, "sim_bridge_spin"), (node.rollout_node, "sim_bridge_rollouts_spin")):
            ex = SingleThreadedExecutor()
            ex.add_node(n)
            executors.append(ex)
            spinners.append(threading.Thread(target=ex.spin, name=name, daemon=True))
            spinners[-1].start()
        while not stop.wait(0.2) and all(t.is_alive() for t in spinners):
            if node.loop is not None and not node.loop.alive():
                node.get_logger().fatal(f"the live simulation thread stopped: {node.loop.error}")
                rc = 1
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as e:   # a config mistake: one line naming the key, no traceback
        print(f"sim_bridge: {e}", file=sys.stderr, flush=True)
        rc = 2
    finally:
        for ex in executors:
            ex.shutdown(timeout_sec=5.0)
        if node is not None:
            node.get_logger().info("sim_bridge stopping")
            node.close()
            node.rollout_node.destroy_node()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
