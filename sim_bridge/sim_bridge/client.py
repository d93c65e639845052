"""The Python client of the cdmp node: drive it from the shell the way `ros2 topic pub` /
`ros2 service call` would, or from Python (`from sim_bridge.client import CdmpClient`).

There is no ros2 command line on these machines; this rclpy client does the same. Run it after
`source launch_scripts/env.sh` (ROS_DOMAIN_ID is honoured), as `python -m sim_bridge.client ...` or
through the wrapper `launch_scripts/cdmp_client.py ...`:

    cdmp_client.py joint-state --joints torso_pitch,... --positions 0,0,0,-0.52,0.52,0,0.79 --for 30
    cdmp_client.py goal --joints l_elbow,l_shoulder_pitch --positions 1.2,-0.8
    cdmp_client.py goal-point 0.350 0.091 0.853
    cdmp_client.py limits --joints l_elbow --lower 0.3 --upper 1.5
    cdmp_client.py obstacle --ns board --id 1 --type cube --position 0.3,0.2,0.8 --size 0.2,0.01,0.2 \
        [--orientation 0,0,0,1]
    cdmp_client.py obstacle --delete-all
    cdmp_client.py learn --task ball_drop --updates 10 --rollouts 5 --seed 1
    cdmp_client.py watch            # print /cdmp/status and /cdmp/trajectory summaries

Every publishing command waits for the node's answer on /cdmp/status (matched by header stamp)
and prints it; exit code 0 = accepted, 1 = rejected, 2 = no answer in time.

The `CdmpClient` class is also what the end-to-end tests and the latency benchmark use.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# Larger UDP socket buffers for Fast DDS (1 kHz trajectories are ~400 KB; see fastdds_profile.xml).
# Read when the first participant is created, so it must be set before rclpy.init.
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE",
                      str(Path(__file__).resolve().parents[2] / "launch_scripts" / "fastdds_profile.xml"))

import rclpy  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from .testing import WaitTimeout, wait_for  # noqa: E402
from .values import floats, seconds  # noqa: E402

ARM_JOINTS = [
    "torso_pitch", "torso_roll", "torso_yaw",
    "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow",
]
HOME = [0.0, 0.0, 0.0, -0.5236, 0.5236, 0.0, 0.7854]


@dataclass
class Status:
    """One entry of /cdmp/status, flattened."""

    input: str
    level: int
    message: str
    values: dict = field(default_factory=dict)
    received: float = 0.0

    @property
    def accepted(self) -> bool:
        return self.values.get("result") == "accepted"


def stamp_text(t: Time) -> str:
    return f"{t.sec}.{t.nanosec:09d}"


class CdmpClient:
    """An rclpy node on its own context (domain id), spinning in a background thread.

    Records every /cdmp/status and /cdmp/trajectory it sees; `publish_*` return the stamp put in
    the message header so that `wait_status(stamp)` finds the node's answer to it.
    """

    def __init__(self, domain_id: int | None = None, name: str = "cdmp_client", raw_trajectories: bool = False,
                 ns: str = "/cdmp", trajectory_topic: str | None = None, joint_states_topic: str = "/joint_states",
                 link_distances_topic: str | None = None, setup: Callable[[Any], object] | None = None) -> None:
        """`ns`: the node's namespace (its topics are `<ns>/goal`, ...); `trajectory_topic` and
        `link_distances_topic`: the node's names for them if remapped (default `<ns>/trajectory`, ...);
        `setup(node)`: creates further subscriptions on the client's rclpy node before it spins (an
        entity created while another thread spins the executor can be missed by it)."""
        self.ns = ns.rstrip("/")
        self.trajectory_topic = trajectory_topic or f"{self.ns}/trajectory"
        self.link_distances_topic = link_distances_topic or f"{self.ns}/link_distances"
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self._lock = threading.Condition()
        self.statuses: list[Status] = []
        self.trajectories: list[tuple[float, Any]] = []  # (receive time, JointTrajectory or raw bytes)
        self._stamp_counter = 0
        rel = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        self.pub_goal = self.node.create_publisher(JointState, f"{self.ns}/goal", 10)
        self.pub_point = self.node.create_publisher(PointStamped, f"{self.ns}/goal_point", 10)
        self.pub_obstacles = self.node.create_publisher(MarkerArray, f"{self.ns}/obstacles", 10)
        self.pub_js = self.node.create_publisher(JointState, joint_states_topic, 10)
        self._pub_limits: Any = None  # rclpy Publishers, made on first use
        self._pub_ld: Any = None
        self.node.create_subscription(DiagnosticArray, f"{self.ns}/status", self._on_status, rel)
        self.node.create_subscription(
            JointTrajectory, self.trajectory_topic, self._on_trajectory, rel, raw=raw_trajectories
        )
        self.limits_publisher()
        self.link_distances_publisher()
        if setup is not None:
            setup(self.node)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    # -- plumbing -------------------------------------------------------------------------------
    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001  (the context shut down while spinning: rclpy raises several kinds)
            pass

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            if self.context.ok():
                rclpy.shutdown(context=self.context)
        self._thread.join(timeout=2.0)

    def __enter__(self) -> CdmpClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on_status(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        with self._lock:
            for s in msg.status:
                values = {kv.key: kv.value for kv in s.values}
                level = s.level if isinstance(s.level, int) else ord(s.level)  # byte -> bytes in rclpy
                self.statuses.append(Status(values.get("input", s.name), level, s.message, values, now))
            self._lock.notify_all()

    def _on_trajectory(self, msg: Any) -> None:
        now = time.monotonic()
        with self._lock:
            self.trajectories.append((now, msg))
            self._lock.notify_all()

    def stamp(self) -> Time:
        """A unique header stamp (wall clock, nanoseconds made unique)."""
        self._stamp_counter += 1
        ns = time.time_ns() + self._stamp_counter
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def wait_until(self, pred: Callable[[], object], timeout: float) -> bool:
        """Waits until `pred()` (evaluated under the lock) is true, or `timeout` seconds."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while not pred():
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._lock.wait(min(left, 0.05))
            return True

    def wait_status(self, stamp: Time, timeout: float = 5.0, final: bool = True) -> Status | None:
        """The node's status for the message with `stamp` (skipping 'superseded' if `final`)."""
        key = stamp_text(stamp)

        def find() -> Status | None:
            for s in self.statuses:
                if s.values.get("stamp") == key and not (final and s.values.get("superseded")):
                    return s
            return None

        self.wait_until(lambda: find() is not None, timeout)
        with self._lock:
            return find()

    def wait_connected(self, timeout: float = 15.0) -> bool:
        """Waits until the node's subscriptions and publishers are matched with ours."""
        pubs = [self.pub_goal, self.pub_js, self.pub_obstacles, self.pub_point, self.limits_publisher(),
                self.link_distances_publisher()]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs) and \
                    self.node.count_publishers(f"{self.ns}/status") > 0 and \
                    self.node.count_publishers(self.trajectory_topic) > 0:
                time.sleep(0.3)  # first samples after matching can come late (recipes/ros2.md)
                return True
            time.sleep(0.05)
        return False

    def wait_ready(self, timeout: float = 30.0) -> bool:
        """Waits until the node answers a probe goal (an unknown joint, always rejected) with
        something other than 'no valid /joint_states': it then knows the start state."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            st = self.wait_status(self.publish_goal(["__probe__"], [0.0]), timeout=1.0)
            if st is not None and "no valid /joint_states" not in st.message:
                return True
            time.sleep(0.2)
        return False

    def limits_publisher(self) -> Any:
        if self._pub_limits is None:
            from cdmp_msgs.msg import JointLimits
            self._pub_limits = self.node.create_publisher(JointLimits, f"{self.ns}/limits", 10)
        return self._pub_limits

    def link_distances_publisher(self) -> Any:
        if self._pub_ld is None:
            from cdmp_msgs.msg import LinkDistanceArray
            self._pub_ld = self.node.create_publisher(LinkDistanceArray, self.link_distances_topic, 10)
        return self._pub_ld

    # -- publishing ----------------------------------------------------------------------------
    def start_joint_states(self, names: Sequence[str], positions: Sequence[float], rate: float = 50.0) -> None:
        """Publishes /joint_states at `rate` Hz from now on (a stand-in for the bridge);
        `self.js_positions` may be changed while it runs."""
        self.js_names, self.js_positions = list(names), list(positions)
        self.node.create_timer(1.0 / rate, lambda: self.publish_joint_state(self.js_names, self.js_positions))

    def publish_joint_state(self, names: Sequence[str], positions: Sequence[float]) -> Time:
        m = JointState()
        m.header.stamp = self.stamp()
        m.name = list(names)
        m.position = [float(p) for p in positions]
        self.pub_js.publish(m)
        return m.header.stamp

    def publish_goal(self, names: Sequence[str], positions: Sequence[float], stamp: Time | None = None) -> Time:
        m = JointState()
        m.header.stamp = stamp or self.stamp()
        m.name = list(names)
        m.position = [float(p) for p in positions]
        self.pub_goal.publish(m)
        return m.header.stamp

    def publish_goal_point(self, x: float, y: float, z: float, frame: str = "world") -> Time:
        m = PointStamped()
        m.header.stamp = self.stamp()
        m.header.frame_id = frame
        m.point.x, m.point.y, m.point.z = float(x), float(y), float(z)
        self.pub_point.publish(m)
        return m.header.stamp

    def publish_limits(self, names: Sequence[str], lower: Sequence[float], upper: Sequence[float]) -> Time:
        from cdmp_msgs.msg import JointLimits
        m = JointLimits()
        m.header.stamp = self.stamp()
        m.name = list(names)
        m.lower = [float(v) for v in lower]
        m.upper = [float(v) for v in upper]
        self.limits_publisher().publish(m)
        return m.header.stamp

    def publish_markers(self, markers: list[Marker]) -> Time:
        stamp = self.stamp()
        for mk in markers:
            mk.header.stamp = stamp
        self.pub_obstacles.publish(MarkerArray(markers=markers))
        return stamp

    def publish_link_distances(self, distances: Sequence[Any]) -> Time:
        from cdmp_msgs.msg import LinkDistanceArray
        m = LinkDistanceArray()
        m.header.stamp = self.stamp()
        m.header.frame_id = "world"
        m.distances = list(distances)
        self.link_distances_publisher().publish(m)
        return m.header.stamp


def marker(ns: str = "obstacle", mid: int = 0, kind: str | int = "cube",
           position: Sequence[float] = (0.0, 0.0, 0.0), size: Sequence[float] = (0.1, 0.1, 0.1),
           action: int = Marker.ADD, frame: str = "world") -> Marker:
    """A visualization_msgs/Marker for /cdmp/obstacles."""
    m = Marker()
    m.header.frame_id = frame
    m.ns, m.id, m.action = ns, int(mid), int(action)
    m.type = {"cube": Marker.CUBE, "sphere": Marker.SPHERE, "cylinder": Marker.CYLINDER}.get(kind, kind) \
        if isinstance(kind, str) else int(kind)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in size)
    m.color.r, m.color.g, m.color.b, m.color.a = 0.8, 0.3, 0.2, 0.8
    return m


class Params:
    """rclpy calls to a node's parameter services (what `ros2 param` does), on a client's node."""

    def __init__(self, client: CdmpClient, node_fqn: str) -> None:
        self.c = client
        self.list_cli = client.node.create_client(ListParameters, f"{node_fqn}/list_parameters")
        self.get_cli = client.node.create_client(GetParameters, f"{node_fqn}/get_parameters")
        self.set_cli = client.node.create_client(SetParameters, f"{node_fqn}/set_parameters")
        for cli in (self.list_cli, self.get_cli, self.set_cli):
            if not cli.wait_for_service(timeout_sec=20.0):
                raise WaitTimeout(f"{cli.srv_name} not offered")

    def call(self, cli: Any, req: Any) -> Any:
        fut = cli.call_async(req)
        wait_for(fut.done, 10.0, f"a reply of {cli.srv_name}")
        return fut.result()

    def names(self) -> list[str]:
        return list(self.call(self.list_cli, ListParameters.Request()).result.names)

    def get(self, *names: str) -> list[Any]:
        vals = self.call(self.get_cli, GetParameters.Request(names=list(names))).values
        out = []
        for v in vals:
            out.append({ParameterType.PARAMETER_DOUBLE: v.double_value,
                        ParameterType.PARAMETER_INTEGER: v.integer_value,
                        ParameterType.PARAMETER_STRING: v.string_value,
                        ParameterType.PARAMETER_BOOL: v.bool_value,
                        ParameterType.PARAMETER_STRING_ARRAY: list(v.string_array_value),
                        ParameterType.PARAMETER_DOUBLE_ARRAY: list(v.double_array_value)}.get(v.type))
        return out

    def set(self, name: str, value: bool | float | int | str) -> Any:
        """Sets one parameter; returns its SetParametersResult (``successful``, ``reason``)."""
        if isinstance(value, bool):
            pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
        elif isinstance(value, float):
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        elif isinstance(value, int):
            pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
        else:
            pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        r = self.call(self.set_cli, SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
        return r.results[0]


VALUE_OPTIONS = ("--positions", "--lower", "--upper", "--position", "--size", "--orientation")


def negative_values(argv: list[str]) -> list[str]:
    """`--positions -0.9,1.3` -> `--positions=-0.9,1.3` (argparse takes -0.9,... for an option)."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in VALUE_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def names(s: str) -> list[str]:
    return [v.strip() for v in s.split(",") if v.strip()]


def print_status(s: Status | None) -> int:
    if s is None:
        print("no answer on /cdmp/status (is the node running on this ROS_DOMAIN_ID?)")
        return 2
    print(f"[{s.input}] {s.message}")
    return 0 if s.accepted else 1


def trajectory_summary(t: JointTrajectory) -> str:
    if not t.points:
        return "empty trajectory"
    last = t.points[-1]
    dur = seconds(last.time_from_start)
    return (f"{len(t.points)} points over {dur:.3f} s; joints {list(t.joint_names)}; "
            f"final {[round(p, 4) for p in last.positions]}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the node's answer")
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("goal", help="publish a joint goal on /cdmp/goal")
    g.add_argument("--joints", type=names, default=ARM_JOINTS)
    g.add_argument("--positions", type=floats, required=True)
    p = sub.add_parser("goal-point", help="publish a Cartesian goal on /cdmp/goal_point")
    p.add_argument("x", type=float)
    p.add_argument("y", type=float)
    p.add_argument("z", type=float)
    p.add_argument("--frame", default="world")
    lim = sub.add_parser("limits", help="publish cdmp_msgs/JointLimits on /cdmp/limits")
    lim.add_argument("--joints", type=names, required=True)
    lim.add_argument("--lower", type=floats, required=True)
    lim.add_argument("--upper", type=floats, required=True)
    o = sub.add_parser("obstacle", help="add or delete an obstacle on /cdmp/obstacles")
    o.add_argument("--ns", default="obstacle")
    o.add_argument("--id", type=int, default=0)
    o.add_argument("--type", default="cube", choices=["cube", "sphere", "cylinder"])
    o.add_argument("--position", type=floats, default=[0.3, 0.2, 0.8])
    o.add_argument("--size", type=floats, default=[0.1, 0.1, 0.1])
    o.add_argument("--orientation", type=floats, default=[0.0, 0.0, 0.0, 1.0], help="quaternion x,y,z,w")
    o.add_argument("--delete", action="store_true")
    o.add_argument("--delete-all", action="store_true")
    js = sub.add_parser("joint-state", help="publish /joint_states (stand-in for the bridge)")
    js.add_argument("--joints", type=names, default=ARM_JOINTS)
    js.add_argument("--positions", type=floats, default=HOME)
    js.add_argument("--rate", type=float, default=100.0)
    js.add_argument("--for", dest="duration", type=float, default=1.0, help="seconds (0 = once)")
    le = sub.add_parser("learn", help="call /cdmp/learn (cdmp_msgs/srv/LearnPI2)")
    le.add_argument("--task", default="ball_drop")
    le.add_argument("--updates", type=int, default=10)
    le.add_argument("--rollouts", type=int, default=5)
    le.add_argument("--noise-std", type=float, default=0.0)
    le.add_argument("--noise-decay", type=float, default=0.0)
    le.add_argument("--noise-mode", default="per_rollout")
    le.add_argument("--seed", type=int, default=1)
    le.add_argument("--from-skill", default="", help="a library skill as the initial policy")
    le.add_argument("--skill-name", default="", help="the learned skill's library name")
    sub.add_parser("ready", help="wait until the node is up and has a measured state (/joint_states)")
    w = sub.add_parser("watch", help="print /cdmp/status and /cdmp/trajectory")
    w.add_argument("--for", dest="duration", type=float, default=0.0, help="seconds (0 = until Ctrl-C)")
    args = ap.parse_args(negative_values(sys.argv[1:] if argv is None else argv))

    client = CdmpClient(name="cdmp_client_cli")
    try:
        if args.cmd == "watch":
            return watch(client, args.duration)
        if args.cmd == "joint-state":
            end = time.monotonic() + args.duration
            while True:
                client.publish_joint_state(args.joints, args.positions)
                if time.monotonic() >= end:
                    return 0
                time.sleep(1.0 / args.rate)
        if args.cmd == "learn":
            return learn(client, args)
        if not client.wait_connected(timeout=args.timeout + 5.0):
            print("the cdmp node was not found (check ROS_DOMAIN_ID)")
            return 2
        if args.cmd == "ready":
            return 0 if client.wait_ready(timeout=args.timeout) else 2
        if args.cmd == "goal":
            n_traj = len(client.trajectories)
            stamp = client.publish_goal(args.joints, args.positions)
            rc = print_status(client.wait_status(stamp, args.timeout))
            if rc == 0 and client.wait_until(lambda: len(client.trajectories) > n_traj, 2.0):
                print("trajectory:", trajectory_summary(client.trajectories[-1][1]))
            return rc
        if args.cmd == "goal-point":
            stamp = client.publish_goal_point(args.x, args.y, args.z, args.frame)
            return print_status(client.wait_status(stamp, args.timeout))
        if args.cmd == "limits":
            stamp = client.publish_limits(args.joints, args.lower, args.upper)
            return print_status(client.wait_status(stamp, args.timeout))
        if args.cmd == "obstacle":
            if args.delete_all:
                mk = marker(action=Marker.DELETEALL)
            else:
                mk = marker(args.ns, args.id, args.type, args.position, args.size,
                            Marker.DELETE if args.delete else Marker.ADD)
                (mk.pose.orientation.x, mk.pose.orientation.y, mk.pose.orientation.z,
                 mk.pose.orientation.w) = args.orientation
            stamp = client.publish_markers([mk])
            return print_status(client.wait_status(stamp, args.timeout))
    finally:
        client.close()
    return 0


def watch(client: CdmpClient, duration: float) -> int:
    seen_s, seen_t = 0, 0
    end = time.monotonic() + duration if duration > 0 else math.inf
    try:
        while time.monotonic() < end:
            client.wait_until(lambda: len(client.statuses) > seen_s or len(client.trajectories) > seen_t, 0.2)
            with client._lock:
                new_s, new_t = client.statuses[seen_s:], client.trajectories[seen_t:]
                seen_s, seen_t = len(client.statuses), len(client.trajectories)
            for s in new_s:
                print(f"/cdmp/status [{s.input}] {s.message}", flush=True)
            for _, t in new_t:
                print(f"/cdmp/trajectory {trajectory_summary(t)}", flush=True)
    except KeyboardInterrupt:
        pass
    return 0


def learn(client: CdmpClient, args: argparse.Namespace) -> int:
    from cdmp_msgs.srv import LearnPI2
    cli = client.node.create_client(LearnPI2, "/cdmp/learn")
    if not cli.wait_for_service(timeout_sec=args.timeout + 5.0):
        print("/cdmp/learn is not available (is the node running, with learning enabled?)")
        return 2
    req = LearnPI2.Request(task=args.task, updates=args.updates, rollouts_per_update=args.rollouts,
                           noise_std=args.noise_std, noise_decay=args.noise_decay,
                           noise_mode=args.noise_mode, seed=args.seed, from_skill=args.from_skill,
                           skill_name=args.skill_name)
    fut = cli.call_async(req)
    done = threading.Event()
    fut.add_done_callback(lambda _f: done.set())
    done.wait()
    resp = fut.result()
    print(f"success={resp.success} message={resp.message!r}")
    print(f"rollout_costs={list(resp.rollout_costs)}")
    print(f"first_success_rollout={resp.first_success_rollout} skill_file={resp.skill_file} "
          f"library_skill={resp.library_skill}")
    return 0 if resp.success else 1


if __name__ == "__main__":
    sys.exit(main())
