"""The sim bridge over real DDS: a bridge subprocess on a private ROS_DOMAIN_ID, an rclpy client.

Trajectories are followed, execute_rollout replies as the contract says, bad inputs get errors that
name the field and value, and the bridge keeps running; it exits cleanly on SIGTERM.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.config import load_robot
from sim_bridge.testing import BridgeProcess, RosClient, private_domain_id

pytest.importorskip("rclpy")
pytest.importorskip("cdmp_msgs")

from builtin_interfaces.msg import Duration  # noqa: E402
from cdmp_msgs.msg import JointLimits, LinkDistanceArray  # noqa: E402
from cdmp_msgs.srv import ExecuteRollout  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NS = "/bt"
ACTIVE = ["torso_pitch", "torso_roll", "torso_yaw", "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow"]
SCENES = tomllib.loads((ROOT / "config" / "scenes.toml").read_text())


def _level(v: bytes | int) -> int:
    return v[0] if isinstance(v, (bytes, bytearray)) else int(v)


class Probe:
    """The client side: subscriptions record what the bridge says."""

    def __init__(self, c: RosClient) -> None:
        self.c = c
        n = c.node
        self.js: list[JointState] = []
        self.ld: list[LinkDistanceArray] = []
        self.status: list[str] = []
        n.create_subscription(JointState, f"{NS}/joint_states", self.js.append, 50)
        n.create_subscription(LinkDistanceArray, f"{NS}/cdmp/link_distances", self.ld.append, 10)
        n.create_subscription(DiagnosticArray, f"{NS}/sim/status", self._on_status, 50)
        self.pub_traj = n.create_publisher(JointTrajectory, f"{NS}/cdmp/trajectory", 10)
        self.pub_obs = n.create_publisher(MarkerArray, f"{NS}/cdmp/obstacles", 10)
        self.rollout = n.create_client(ExecuteRollout, f"{NS}/sim/execute_rollout")
        self.reset = n.create_client(Trigger, f"{NS}/sim/reset")
        self.snapshot = n.create_client(Trigger, f"{NS}/sim/snapshot")

    def _on_status(self, m: DiagnosticArray) -> None:
        self.status.extend(f"{_level(s.level)}:{s.message}" for s in m.status)

    def q(self, joint: str) -> float:
        m = self.js[-1]
        return m.position[list(m.name).index(joint)]

    def wait_matched(self) -> None:
        self.c.wait_for(lambda: self.pub_traj.get_subscription_count() > 0
                        and self.pub_obs.get_subscription_count() > 0, 20.0, "bridge subscriptions")
        self.c.spin_for(0.5)   # first samples after matching can come late (recipes/ros2.md)

    def expect_status(self, text: str, level: int, timeout: float = 10.0) -> str:
        prefix = f"{level}:"
        return self.c.wait_for(lambda: next((s for s in self.status if s.startswith(prefix) and text in s), None),
                               timeout, f"status {level} containing {text!r}; got {self.status[-3:]}")


@pytest.fixture(scope="module")
def bridge():
    dom = private_domain_id(0)
    b = BridgeProcess(dom, namespace=NS.strip("/"))
    c = RosClient(dom, "bridge_test_client")
    try:
        p = Probe(c)
        try:
            c.wait_for(lambda: len(p.js) >= 5, 60.0, "first joint_states")
        except TimeoutError as e:
            raise RuntimeError(f"bridge did not come up; its output:\n{b.output()}") from e
        p.wait_matched()
        yield b, c, p
    finally:
        c.close()
        code = b.stop()
        out = b.output()
        assert code == 0, f"bridge exit code {code}; output:\n{out}"
        assert "Traceback" not in out, out
        assert "b3Warning" not in out and "b3Printf" not in out, out


def _traj(names, times, positions, velocities=None, stamp_zero=True) -> JointTrajectory:
    t = JointTrajectory()
    t.joint_names = list(names)
    for i, (ti, p) in enumerate(zip(times, positions)):
        pt = JointTrajectoryPoint()
        pt.positions = [float(x) for x in p]
        if velocities is not None:
            pt.velocities = [float(x) for x in velocities[i]]
        sec = math.floor(ti) if math.isfinite(ti) else 0
        pt.time_from_start = Duration(sec=int(sec), nanosec=int(round((ti - sec) * 1e9)) if math.isfinite(ti) else 0)
        t.points.append(pt)
    return t


def _min_jerk(q0, q1, T, n) -> tuple[list[float], list[list[float]], list[list[float]]]:
    ts = np.linspace(0, T, n)
    s = ts / T
    p = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    v = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
    q0, q1 = np.asarray(q0), np.asarray(q1)
    return ts.tolist(), (q0 + np.outer(p, q1 - q0)).tolist(), np.outer(v, q1 - q0).tolist()


def test_joint_states_and_rates(bridge) -> None:
    _, c, p = bridge
    n0 = len(p.js)
    c.spin_for(2.0)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in p.js[n0:]]
    # published periodically with increasing stamps; the achieved rate is measured by
    # `python -m sim_bridge.bench --ros`, not asserted here (timing under load is not a unit test)
    assert len(stamps) >= 20, len(stamps)     # configured 100 Hz over 2 s
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    m = p.js[-1]
    assert set(ACTIVE) <= set(m.name) and len(m.name) == len(m.position) == len(m.velocity) == len(m.effort)
    assert len(p.ld) >= 10                     # configured 50 Hz (empty scene: no distances)


def test_joint_stops_reported(bridge) -> None:
    _, c, _ = bridge
    from rclpy.qos import DurabilityPolicy, QoSProfile

    got: list[JointLimits] = []
    c.node.create_subscription(JointLimits, f"{NS}/sim/joint_stops", got.append,
                               QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    c.wait_for(lambda: got, 10.0, "latched joint_stops")
    m = got[0]
    assert list(m.name) == ACTIVE
    robot = tomllib.loads((ROOT / "config" / "robot.toml").read_text())
    margin = robot["control"]["joint_stop_margin"]
    limits = load_robot(ROOT / "config" / "robot.toml").limits  # the URDF's, narrowed by [limits]
    for j, lo, hi in zip(m.name, m.lower, m.upper):
        cl, cu = limits[j]
        assert lo == pytest.approx(cl - margin) and hi == pytest.approx(cu + margin)


def test_trajectory_is_followed(bridge) -> None:
    _, c, p = bridge
    q0 = [p.q(j) for j in ("l_elbow", "l_shoulder_pitch")]
    q1 = [q0[0] + 0.3, q0[1] - 0.2]
    ts, P, V = _min_jerk(q0, q1, 1.0, 11)
    p.pub_traj.publish(_traj(["l_elbow", "l_shoulder_pitch"], ts, P, V))
    p.expect_status("tracking 11 points", 0)
    # half way through the move, the state is between start and goal
    c.wait_for(lambda: abs(p.q("l_elbow") - q0[0]) > 0.05, 5.0, "elbow starting to move")
    c.wait_for(lambda: abs(p.q("l_elbow") - q1[0]) < 1e-3 and abs(p.q("l_shoulder_pitch") - q1[1]) < 1e-3,
               10.0, "joint_states reaching the goal")
    # preemption: a new goal while moving; positions only
    p.pub_traj.publish(_traj(["l_elbow"], [0.5], [[q0[0]]]))
    c.wait_for(lambda: abs(p.q("l_elbow") - q0[0]) < 1e-3, 10.0, "the preempting goal")
    assert abs(p.q("l_shoulder_pitch") - q1[1]) < 1e-3   # the other joint held


def test_stamped_trajectories_start_at_their_stamp_and_past_ones_are_refused(bridge) -> None:
    _, c, p = bridge
    import time as _time

    from builtin_interfaces.msg import Time as TimeMsg

    q = p.q("l_elbow")
    # a trajectory that ended 5 s ago: refused with a reason, the joint stays where it is
    old = _traj(["l_elbow"], [0.0, 0.5], [[q], [q + 0.3]])
    ns = _time.time_ns() - 5_000_000_000
    old.header.stamp = TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
    p.pub_traj.publish(old)
    p.expect_status("ended", 2)
    c.spin_for(0.3)
    # (the arm may still settle from the previous test by a mrad; the refused one would move 0.3 rad)
    assert abs(p.q("l_elbow") - q) < 0.02
    # one stamped 1.5 s ago that lasts 2 s: sampled in time, it reaches its end about 0.5 s later
    tr = _traj(["l_elbow"], [0.0, 1.0, 2.0], [[q], [q + 0.1], [q + 0.2]])
    ns = _time.time_ns() - 1_500_000_000
    tr.header.stamp = TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
    t0 = _time.monotonic()
    p.pub_traj.publish(tr)
    c.wait_for(lambda: abs(p.q("l_elbow") - (q + 0.2)) < 1e-3, 5.0, "the stamped trajectory's end")
    assert _time.monotonic() - t0 < 1.5      # not the full 2 s: the past 1.5 s were skipped


def test_execute_rollout_ball_drop(bridge) -> None:
    _, c, p = bridge
    bd = SCENES["ball_drop"]
    q0 = [bd["start"][j] for j in ACTIVE]
    q1 = [bd["above_cup"][j] for j in ACTIVE]
    ts, P, V = _min_jerk(q0, q1, 1.5, 31)
    req = ExecuteRollout.Request(scene="ball_drop", trajectory=_traj(ACTIVE, ts, P, V), settle_time=0.8,
                                 sample_stride=10, release_ball=True)
    r = c.call(p.rollout, req, 60.0)
    assert r.success, r.message
    n = len(r.torque_sq)
    assert n == 231 == len(r.qdd_sq) == len(r.ee_path) and len(r.positions) == 7 * n
    assert list(r.joint_names) == ACTIVE and r.dt == pytest.approx(0.01)
    assert r.task_success, (r.ball_final, r.message)
    assert abs(r.ball_final.z - bd["cup"]["position"][2] - 0.012) < 3e-3
    e0 = r.ee_path[0]
    assert np.allclose([e0.x, e0.y, e0.z], bd["start_ee"], atol=1e-3)
    assert np.allclose(r.positions[:7], q0, atol=1e-6)
    assert r.tracking_rmse < 1e-3 and r.limit_violations == 0 and r.min_link_distance > 0
    assert r.sim_time == pytest.approx(2.3, abs=2e-3) and r.wall_time > 0


BAD_TRAJECTORIES = [
    ("unknown joint", lambda: _traj(["l_elbow", "r_knee"], [1.0], [[1.0, 0.0]]), "unknown joint(s) ['r_knee']"),
    ("nan", lambda: _traj(["l_elbow"], [0.5, 1.0], [[1.0], [math.nan]]), "points[1].positions[0] (l_elbow) = nan"),
    ("empty", lambda: _traj(["l_elbow"], [], []), "points is empty"),
    ("non-increasing", lambda: _traj(["l_elbow"], [0.5, 0.5], [[1.0], [1.1]]),
     "points[1].time_from_start = 0.5 s is not greater than points[0].time_from_start = 0.5 s"),
    ("wrong length", lambda: _traj(["l_elbow", "torso_yaw"], [0.5], [[1.0]]),
     "points[0].positions has 1 values for 2 joint_names"),
    ("velocities length", lambda: _traj(["l_elbow"], [0.5, 1.0], [[1.0], [1.1]], [[0.0], [0.0, 1.0]]),
     "points[1].velocities has 2 values for 1 joint_names"),
]


@pytest.mark.parametrize("name, make, text", BAD_TRAJECTORIES, ids=[b[0] for b in BAD_TRAJECTORIES])
def test_bad_trajectory_rejected_on_topic_and_service(bridge, name, make, text) -> None:
    b, c, p = bridge
    elbow = p.q("l_elbow")
    p.pub_traj.publish(make())
    p.expect_status(text, 2)
    r = c.call(p.rollout, ExecuteRollout.Request(scene="ball_drop", trajectory=make()), 30.0)
    assert not r.success and text in r.message, r.message
    n0 = len(p.js)
    c.wait_for(lambda: len(p.js) > n0 + 5, 5.0, "joint_states still flowing")
    assert abs(p.q("l_elbow") - elbow) < 1e-3     # last good state kept
    assert b.alive()


def test_bad_rollout_requests(bridge) -> None:
    _, c, p = bridge
    good = _traj(["l_elbow"], [0.0, 0.2], [[0.8], [0.9]])
    r = c.call(p.rollout, ExecuteRollout.Request(scene="kitchen", trajectory=good), 30.0)
    assert not r.success and "scene = 'kitchen' unknown" in r.message
    r = c.call(p.rollout, ExecuteRollout.Request(scene="empty", trajectory=good, settle_time=math.nan), 30.0)
    assert not r.success and "settle_time = nan" in r.message
    r = c.call(p.rollout, ExecuteRollout.Request(scene="empty", trajectory=good, sample_stride=0), 30.0)
    assert r.success and len(r.torque_sq) == 201      # stride 0 = every step


def _marker(mid: int, scale=(0.1, 0.1, 0.1), pos=(0.25, 0.35, 0.65), action=Marker.ADD, mtype=Marker.CUBE,
            ns: str = "test") -> Marker:
    m = Marker()
    m.header.frame_id = "world"
    m.ns, m.id, m.type, m.action = ns, mid, mtype, action
    m.pose.position.x, m.pose.position.y, m.pose.position.z = pos
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = scale
    m.color.a = 1.0
    return m


def test_obstacles_mirrored_and_bad_markers_rejected(bridge) -> None:
    b, c, p = bridge

    def ids() -> set[str]:
        return {d.obstacle_id for d in p.ld[-1].distances} if p.ld else set()

    p.pub_obs.publish(MarkerArray(markers=[_marker(1), _marker(2, mtype=Marker.SPHERE, pos=(0.3, 0.0, 0.9))]))
    c.wait_for(lambda: {"test/1", "test/2"} <= ids(), 10.0, "obstacles in link_distances")
    d = next(x for x in p.ld[-1].distances if x.obstacle_id == "test/1")
    assert d.link_name in ("l_shoulder_3", "l_upper_arm", "l_forearm", "l_hand") and math.isfinite(d.distance)
    assert abs(math.sqrt(d.normal.x ** 2 + d.normal.y ** 2 + d.normal.z ** 2) - 1.0) < 1e-6
    # the node's rule set and wording (config/README.md "Markers")
    for bad, text in [(_marker(3, scale=(0.0, 0.1, 0.1)), "markers[0].scale.x = 0.0: an obstacle needs a size > 0"),
                      (_marker(4, scale=(0.1, -0.2, 0.1)), "markers[0].scale.y = -0.2"),
                      (_marker(5, scale=(0.1, 0.1, math.nan)), "markers[0].scale.z = nan is not finite"),
                      (_marker(6, mtype=Marker.ARROW), "markers[0].type = 0 is not an obstacle shape"),
                      (_marker(7, scale=(20.0, 0.1, 0.1)),
                       "markers[0].scale.x = 20.0 is larger than the largest accepted size 10.0 m"),
                      (_marker(8, pos=(0.3, 1e6, 0.9)),
                       "markers[0].pose.position.y = 1000000.0 is beyond the largest accepted |coordinate| 100.0 m"),
                      (_marker(9, action=Marker.DELETE), "markers[0]: DELETE of unknown obstacle 'test/9'")]:
        p.pub_obs.publish(MarkerArray(markers=[bad]))
        p.expect_status(text, 2)
    c.spin_for(0.3)
    assert ids() == {"test/1", "test/2"}
    p.pub_obs.publish(MarkerArray(markers=[_marker(1, action=Marker.DELETE)]))
    c.wait_for(lambda: ids() == {"test/2"}, 10.0, "test/1 deleted")
    p.pub_obs.publish(MarkerArray(markers=[_marker(0, action=Marker.DELETEALL, ns="")]))
    c.wait_for(lambda: p.ld and not p.ld[-1].distances, 10.0, "all deleted")
    assert b.alive()


def test_reset_and_snapshot(bridge) -> None:
    _, c, p = bridge
    p.pub_traj.publish(_traj(["l_elbow"], [0.3], [[1.2]]))
    c.wait_for(lambda: abs(p.q("l_elbow") - 1.2) < 1e-3, 10.0, "elbow at 1.2")
    r = c.call(p.reset, Trigger.Request(), 20.0)
    assert r.success, r.message
    c.wait_for(lambda: abs(p.q("l_elbow") - 0.7854) < 1e-3, 5.0, "home after reset")
    r = c.call(p.snapshot, Trigger.Request(), 30.0)
    assert r.success, r.message
    png = Path(r.message)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    png.unlink()
    r = c.call(c.node.create_client(Trigger, f"{NS}/sim/release_ball"), Trigger.Request(), 20.0)
    assert not r.success and "no ball held in the live scene 'empty'" in r.message
