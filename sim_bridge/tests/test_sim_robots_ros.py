"""Other robots over real DDS: a bridge subprocess per robot config on a private ROS_DOMAIN_ID.

* config/robots/panda.toml and iiwa.toml: a stamped 7-joint trajectory is tracked (joint_states
  reach its end within 1e-3 rad, stay inside the limits, small tracking rms against the
  reference the controller followed, in simulated time: the bridge's reference log); link
  distances of the monitored links to an obstacle sent on cdmp/obstacles are published.
* config/robots/icub_two_arms.toml: two trajectories on one bridge, the left arm's then the right
  arm's 0.2 s later (two cdmp nodes, one per arm); both arms reach their targets and the left arm
  moves as it does alone (max deviation < 1e-3 rad).
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.config import load_robot
from sim_bridge.reflog import load_reference_log
from sim_bridge.testing import BridgeProcess, RosClient, private_domain_id

pytest.importorskip("rclpy")
pytest.importorskip("cdmp_msgs")

from builtin_interfaces.msg import Duration  # noqa: E402
from builtin_interfaces.msg import Time as TimeMsg  # noqa: E402
from cdmp_msgs.msg import LinkDistanceArray  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


class Rig:
    """A bridge on `config` in namespace `ns` and a client recording joint_states / link distances."""

    def __init__(self, config: str, ns: str, bridge_args: list[str] | None = None) -> None:
        self.dom = private_domain_id()
        self.ns = "/" + ns
        self.cfg = load_robot(ROOT / config)
        # marker rules of their own (the default ones), independent of config/node.toml
        rules = Path(tempfile.mkstemp(prefix="marker_rules_", suffix=".toml")[1])
        rules.write_text('[inputs]\nframes = ["world"]\n')
        args = ["--node-config", str(rules), *(bridge_args or [])]
        self.bridge = BridgeProcess(self.dom, namespace=ns, config=config, extra_args=args)
        self.c = RosClient(self.dom, f"{ns}_client")
        n = self.c.node
        self.js: list[JointState] = []
        self.ld: list[LinkDistanceArray] = []
        n.create_subscription(JointState, f"{self.ns}/joint_states", self.js.append, 100)
        n.create_subscription(LinkDistanceArray, f"{self.ns}/cdmp/link_distances", self.ld.append, 20)
        self.pub_traj = n.create_publisher(JointTrajectory, f"{self.ns}/cdmp/trajectory", 10)
        self.pub_obs = n.create_publisher(MarkerArray, f"{self.ns}/cdmp/obstacles", 10)
        self.reset = n.create_client(Trigger, f"{self.ns}/sim/reset")
        try:
            self.c.wait_for(lambda: len(self.js) >= 5, 60.0, "first joint_states")
        except TimeoutError as e:
            raise RuntimeError(f"bridge did not come up; its output:\n{self.bridge.output()}") from e
        self.c.wait_for(lambda: self.pub_traj.get_subscription_count() > 0
                        and self.pub_obs.get_subscription_count() > 0, 20.0, "bridge subscriptions")
        self.c.spin_for(0.5)   # first samples after matching can come late (recipes/ros2.md)

    def q(self, joints: list[str], m: JointState | None = None) -> np.ndarray:
        m = self.js[-1] if m is None else m
        names = list(m.name)
        return np.array([m.position[names.index(j)] for j in joints])

    def close(self) -> None:
        try:
            self.c.close()
        finally:
            code = self.bridge.stop()
            out = self.bridge.output()
            assert code == 0, f"bridge exit code {code}; output:\n{out}"
            assert "Traceback" not in out, out


def _stamp(ns: int) -> TimeMsg:
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _min_jerk(q0: np.ndarray, q1: np.ndarray, T: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)[:, None]
    d = (q1 - q0)[None, :]
    return (q0 + (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5) * d, (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T * d,
            (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2 * d)


def _traj(names: list[str], q0: np.ndarray, q1: np.ndarray, T: float, n: int, stamp_ns: int) -> JointTrajectory:
    ts = np.linspace(0.0, T, n)
    P, V, A = _min_jerk(q0, q1, T, ts)
    msg = JointTrajectory()
    msg.header.stamp = _stamp(stamp_ns)
    msg.joint_names = list(names)
    for i, t in enumerate(ts):
        pt = JointTrajectoryPoint()
        pt.positions, pt.velocities, pt.accelerations = P[i].tolist(), V[i].tolist(), A[i].tolist()
        sec = math.floor(t)
        pt.time_from_start = Duration(sec=int(sec), nanosec=int(round((t - sec) * 1e9)))
        msg.points.append(pt)
    return msg


def _since(js: list[JointState], stamp_ns: int) -> list[JointState]:
    return [m for m in js if m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec >= stamp_ns]


def _t_of(m: JointState, stamp_ns: int) -> float:
    return (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec - stamp_ns) * 1e-9


@pytest.fixture(scope="module", params=["panda", "iiwa"])
def arm(request):
    rig = Rig(f"config/robots/{request.param}.toml", f"rb_{request.param}")
    try:
        yield request.param, rig
    finally:
        rig.close()


@pytest.mark.parametrize("name", ["panda", "iiwa"])
def test_arm_tracks_a_stamped_trajectory_inside_the_limits(name: str, tmp_path: Path) -> None:
    """Tracking judged in simulated time, from the bridge's own reference log: what its controller
    followed at every physics step and the measured joints at that step. Stamps and the wall clock
    only place the start; a simulation that drops time under load shifts them, not this."""
    log = tmp_path / "reference.npz"
    rig = Rig(f"config/robots/{name}.toml", f"rt_{name}", ["--reference-log", str(log)])
    try:
        cfg = rig.cfg
        active = list(cfg.active_joints)
        assert set(active) <= set(rig.js[-1].name)
        q0 = rig.q(active)
        np.testing.assert_allclose(q0, [cfg.home_of(j) for j in active], atol=1e-3)   # the empty scene: home
        lo = np.array([cfg.limits[j][0] for j in active])
        hi = np.array([cfg.limits[j][1] for j in active])
        q1 = np.clip(q0 + np.array([0.4, -0.3, 0.3, 0.35, -0.4, 0.3, 0.5]), lo + 0.05, hi - 0.05)
        T = 1.5
        start_ns = time.time_ns() + 500_000_000          # starts 0.5 s from now (the bridge holds until then)
        rig.pub_traj.publish(_traj(active, q0, q1, T, 31, start_ns))
        rig.c.wait_for(lambda: np.abs(rig.q(active) - q1).max() < 1e-3
                       and _t_of(rig.js[-1], start_ns) > T + 0.2, 60.0, f"{name} joint_states reaching the goal")
    finally:
        rig.close()
    ref = load_reference_log(log)
    [ev] = [e for e in ref.events if e.stamp_ns == start_ns]
    assert ev.accepted, ev.message
    # the motion and 0.2 s after it, in simulated time
    k = (ref.t >= ev.t_start) & (ref.t <= ev.t_start + T + 0.2)
    assert k.sum() >= 1000 * (T + 0.2) * 0.99, int(k.sum())       # every 1 kHz physics step
    t = ref.t[k] - ev.t_start
    # the controller followed the trajectory's own motion (a quintic through min-jerk samples)
    np.testing.assert_allclose(ref.q_ref[k], _min_jerk(q0, q1, T, t)[0], atol=1e-5)
    Q = ref.q[k]
    assert (Q >= lo).all() and (Q <= hi).all(), "a joint left its limits"
    err = Q - ref.q_ref[k]
    rms = float(np.sqrt(np.mean(err ** 2)))
    print(f"{name}: tracking rms {rms:.2e} rad, max {np.abs(err).max():.2e} rad over {len(t)} steps")
    assert rms < 2e-4, rms                          # measured ~2e-5 (computed torque at 1 kHz)
    assert float(np.abs(err).max()) < 1e-3
    np.testing.assert_allclose(Q[-1], q1, atol=1e-3)


def test_arm_publishes_link_distances_of_its_monitored_links(arm) -> None:
    name, rig = arm
    cfg = rig.cfg
    res = rig.c.call(rig.reset, Trigger.Request(), 10.0)     # home: the hand ~0.3 m from the sphere
    assert res.success, res.message
    active = list(cfg.active_joints)
    rig.c.wait_for(lambda: np.abs(rig.q(active) - [cfg.home_of(j) for j in active]).max() < 1e-4, 5.0, "home")
    mk = Marker()
    mk.header.frame_id = "world"
    mk.ns, mk.id, mk.type, mk.action = "t", 1, Marker.SPHERE, Marker.ADD
    mk.pose.position.x, mk.pose.position.y, mk.pose.position.z = 0.4, 0.0, 0.25
    mk.pose.orientation.w = 1.0
    mk.scale.x = mk.scale.y = mk.scale.z = 0.1
    n0 = len(rig.ld)
    rig.pub_obs.publish(MarkerArray(markers=[mk]))

    def got():
        for m in rig.ld[n0:]:
            links = {d.link_name for d in m.distances if d.obstacle_id == "t/1"}
            if links:
                return m
        return None

    m = rig.c.wait_for(got, 10.0, f"{name} link distances to t/1")
    assert cfg.monitored_links[-1] in {d.link_name for d in m.distances}     # the hand / flange
    for d in m.distances:
        assert d.link_name in cfg.monitored_links and math.isfinite(d.distance) and d.distance < cfg.distance_max
    delete = Marker()
    delete.action = Marker.DELETEALL
    rig.pub_obs.publish(MarkerArray(markers=[delete]))
    rig.c.spin_for(0.3)


LEFT = ["l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow"]
RIGHT = ["r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow"]


def test_two_controllers_drive_the_two_arms_of_one_bridge() -> None:
    """Left-arm trajectory at T0, right-arm trajectory at T0 + 0.2 s (each naming only its own 4
    joints, as two cdmp nodes would), both 1.5 s: both reach their targets, and the left arm's
    motion is the same as without the right's (max deviation < 1e-3 rad)."""
    rig = Rig("config/robots/icub_two_arms.toml", "two_arms")
    try:
        cfg = rig.cfg
        ql0, qr0 = rig.q(LEFT), rig.q(RIGHT)
        ql1 = ql0 + np.array([-0.3, 0.25, 0.2, 0.3])
        qr1 = qr0 + np.array([-0.4, 0.3, 0.3, 0.25])
        for j, v in zip(LEFT + RIGHT, np.concatenate([ql1, qr1])):
            assert cfg.limits[j][0] < v < cfg.limits[j][1], j
        T = 1.5

        def run(with_right: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            t0 = time.time_ns() + 600_000_000
            rig.pub_traj.publish(_traj(LEFT, ql0, ql1, T, 31, t0))
            if with_right:
                rig.pub_traj.publish(_traj(RIGHT, qr0, qr1, T, 31, t0 + 200_000_000))
            rig.c.wait_for(lambda: _t_of(rig.js[-1], t0) > T + 0.4, 15.0, "the end of the motions")
            s = _since(rig.js, t0 - 200_000_000)
            t = np.array([_t_of(m, t0) for m in s])
            return t, np.array([rig.q(LEFT, m) for m in s]), np.array([rig.q(RIGHT, m) for m in s])

        t_a, left_a, right_a = run(with_right=False)
        np.testing.assert_allclose(left_a[-1], ql1, atol=1e-3)
        np.testing.assert_allclose(right_a, np.tile(qr0, (len(t_a), 1)), atol=1e-3)   # alone: the right arm holds
        res = rig.c.call(rig.reset, Trigger.Request(), 10.0)
        assert res.success, res.message
        rig.c.wait_for(lambda: np.abs(rig.q(LEFT) - ql0).max() < 1e-4, 5.0, "the reset posture")
        rig.c.spin_for(0.3)
        t_b, left_b, right_b = run(with_right=True)
        # both reach their targets
        np.testing.assert_allclose(left_b[-1], ql1, atol=1e-3)
        np.testing.assert_allclose(right_b[-1], qr1, atol=1e-3)
        # the left arm as alone: the alone run interpolated at this run's sample instants
        inside = (t_b >= t_a[0]) & (t_b <= t_a[-1])
        alone = np.column_stack([np.interp(t_b[inside], t_a, left_a[:, k]) for k in range(4)])
        dev = float(np.abs(left_b[inside] - alone).max())
        print(f"two arms: left arm deviation from its motion alone {dev:.2e} rad")
        assert dev < 1e-3, dev
        # and both follow their references (the right one from its own stamp)
        ref_l = _min_jerk(ql0, ql1, T, t_b)[0]
        ref_r = _min_jerk(qr0, qr1, T, t_b - 0.2)[0]
        assert float(np.abs(left_b - ref_l).max()) < 1e-3
        assert float(np.abs(right_b - ref_r).max()) < 1e-3
    finally:
        rig.close()
