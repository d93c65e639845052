"""Robustness catalogue of the cdmp node: malformed and hostile inputs over real DDS.

One node for the module. Each case publishes one bad input and expects a status that rejects it
and names the culprit. Afterwards the node must be alive, still plan a valid goal, and no
trajectory it ever published may be outside the limits or non-finite.
"""
from __future__ import annotations

import math
import time

import pytest

from sim_bridge.client import stamp_text
from sim_bridge.testing import Processes, new_domain_id, ros_env_for, wait_for

from node_helpers import HOME, JOINTS, LOWER, UPPER, check_trajectory, ready_client, start_node

cdmp_client = pytest.importorskip("sim_bridge.client", reason="rclpy missing: source launch_scripts/env.sh")
from cdmp_msgs.msg import LinkDistance  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

NAN, INF = float("nan"), float("inf")
marker = cdmp_client.marker


@pytest.fixture(scope="module")
def rig(tmp_path_factory, cdmp_bin):
    """(node process, client) on a private domain, with /joint_states streamed at HOME."""
    domain = new_domain_id()
    tmp = tmp_path_factory.mktemp("robustness")
    procs = Processes(tmp, ros_env_for(domain))
    client = None
    try:
        node = start_node(procs, cdmp_bin, tmp)
        client = cdmp_client.CdmpClient(domain_id=domain, name="robustness_client")
        ready_client(client, node)
        yield node, client
    finally:
        if client is not None:
            client.close()
        procs.stop_all()


def goal(names, positions):
    return lambda c: c.publish_goal(names, positions)


def limits(names, lower, upper):
    return lambda c: c.publish_limits(names, lower, upper)


def markers(*ms):
    return lambda c: c.publish_markers(list(ms))


def point(x, y, z, frame="world"):
    return lambda c: c.publish_goal_point(x, y, z, frame)


def distance(d=0.05, normal=(0.0, 0.0, 1.0)):
    def send(c):
        ld = LinkDistance(link_name="l_upper_arm", obstacle_id="board/1", distance=d)
        ld.normal.x, ld.normal.y, ld.normal.z = normal
        return c.publish_link_distances([ld])
    return send


# (id, input topic, sender, expected text in the status message)
CASES = [
    ("goal-nan", "/cdmp/goal", goal(["l_elbow"], [NAN]), "position[0] (l_elbow) = NaN is not finite"),
    ("goal-inf", "/cdmp/goal", goal(["l_elbow", "torso_yaw"], [1.0, INF]), "position[1] (torso_yaw) = inf is not finite"),
    ("goal-neg-inf", "/cdmp/goal", goal(["torso_roll"], [-INF]), "= -inf is not finite"),
    ("goal-length-mismatch", "/cdmp/goal", goal(["l_elbow", "torso_yaw"], [1.0]), "position has 1 entries but name has 2"),
    ("goal-unknown-joint", "/cdmp/goal", goal(["r_elbow"], [1.0]), "name[0] = 'r_elbow' is not an active joint"),
    ("goal-duplicate-joint", "/cdmp/goal", goal(["l_elbow", "l_elbow"], [1.0, 1.1]), "name[1] = 'l_elbow' appears more than once"),
    ("goal-empty", "/cdmp/goal", goal([], []), "the goal is empty"),
    ("goal-outside-limits", "/cdmp/goal", goal(["l_elbow"], [2.5]), "position[0] (l_elbow) = 2.5 is not strictly inside the active limits [0.2617993877991494, 1.8500490071139892]"),
    ("goal-on-limit", "/cdmp/goal", goal(["l_elbow"], [1.8500490071139892]), "= 1.8500490071139892 is not strictly inside"),
    ("goal-huge", "/cdmp/goal", goal(["torso_pitch"], [1e308]), "position[0] (torso_pitch) = 1e308 is not strictly inside"),
    ("point-nan", "/cdmp/goal_point", point(NAN, 0.1, 0.8), "point.x = NaN is not finite"),
    ("point-frame", "/cdmp/goal_point", point(0.3, 0.1, 0.8, "camera"), "header.frame_id = 'camera' is not an accepted frame"),
    ("point-huge", "/cdmp/goal_point", point(0.3, 1e6, 0.8), "point.y = 1000000 is beyond the largest accepted |coordinate| 100 m"),
    ("limits-lower-ge-upper", "/cdmp/limits", limits(["l_elbow"], [1.2], [0.9]), "lower[0] (l_elbow) = 1.2 must be < upper[0] = 0.9"),
    ("limits-equal", "/cdmp/limits", limits(["torso_yaw"], [0.1], [0.1]), "must be < upper[0] = 0.1"),
    ("limits-nan", "/cdmp/limits", limits(["l_elbow"], [NAN], [1.5]), "lower[0] (l_elbow) = NaN is not finite"),
    ("limits-exclude-state", "/cdmp/limits", limits(["l_elbow"], [1.0], [1.5]), "limits [1, 1.5] of joint 0 (l_elbow) exclude its current position 0.7854"),
    ("limits-beyond-hardware", "/cdmp/limits", limits(["l_elbow"], [0.3], [1e9]), "upper[0] (l_elbow) = 1e9 is above the hardware limit 1.8500490071139892"),
    ("limits-length-mismatch", "/cdmp/limits", limits(["l_elbow", "torso_yaw"], [0.3], [1.5, 0.5]), "lower has 1 entries but name has 2"),
    ("limits-empty", "/cdmp/limits", limits([], [], []), "the limits are empty"),
    ("limits-unknown-joint", "/cdmp/limits", limits(["neck_pitch"], [0.0], [1.0]), "name[0] = 'neck_pitch' is not an active joint"),
    ("obstacle-zero-size", "/cdmp/obstacles", markers(marker("board", 1, "cube", (0.3, 0.2, 0.8), (0.2, 0.0, 0.2))), "markers[0].scale.y = 0: an obstacle needs a size > 0"),
    ("obstacle-negative-size", "/cdmp/obstacles", markers(marker("board", 1, "sphere", (0.3, 0.2, 0.8), (-0.1, 0.1, 0.1))), "markers[0].scale.x = -0.1: an obstacle needs a size > 0"),
    ("obstacle-nan-position", "/cdmp/obstacles", markers(marker("board", 1, "cube", (0.3, NAN, 0.8), (0.1, 0.1, 0.1))), "markers[0].pose.position.y = NaN is not finite"),
    ("obstacle-huge-size", "/cdmp/obstacles", markers(marker("board", 1, "cube", (0.3, 0.2, 0.8), (1e9, 0.1, 0.1))), "markers[0].scale.x = 1e9 is larger than the largest accepted size"),
    ("obstacle-empty-array", "/cdmp/obstacles", markers(), "markers is empty"),
    ("obstacle-arrow", "/cdmp/obstacles", markers(marker("board", 1, Marker.ARROW, (0.3, 0.2, 0.8), (0.1, 0.1, 0.1))), "markers[0].type = 0 is not an obstacle shape"),
    ("obstacle-delete-unknown", "/cdmp/obstacles", markers(marker("ghost", 9, "cube", action=Marker.DELETE)), "DELETE of unknown obstacle 'ghost/9'"),
    ("obstacle-bad-frame", "/cdmp/obstacles", markers(marker("board", 1, "cube", (0.3, 0.2, 0.8), (0.1, 0.1, 0.1), frame="map")), "markers[0].header.frame_id = 'map' is not an accepted frame"),
    ("obstacle-second-bad-is-atomic", "/cdmp/obstacles",
     markers(marker("ok", 1, "cube", (0.3, 0.2, 0.8), (0.1, 0.1, 0.1)), marker("bad", 2, "cube", (0.3, 0.2, 0.8), (0.1, 0.1, INF))),
     "markers[1].scale.z = inf is not finite"),
    ("link-distance-nan", "/cdmp/link_distances", distance(d=NAN), "distances[0].distance = NaN is not finite"),
    ("link-distance-normal", "/cdmp/link_distances", distance(normal=(0.0, 0.0, 0.0)), "distances[0].normal has length 0, expected a unit vector"),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_hostile_input_rejected_with_reason(rig, case):
    node, client = rig
    _, topic, send, expected = case
    t_sent = time.monotonic()
    stamp = send(client)
    if case[0] == "obstacle-empty-array":  # no marker, so no header stamp to match: the next status
        client.wait_until(lambda: any(s.input == topic and s.received >= t_sent for s in client.statuses), 5.0)
        st = next((s for s in client.statuses if s.input == topic and s.received >= t_sent), None)
    else:
        st = client.wait_status(stamp, timeout=5.0)
    assert st is not None, f"no status for {case[0]}; node alive={node.alive()}"
    assert st.input == topic
    assert not st.accepted and st.level == 2, st
    assert expected in st.message, st.message
    assert st.values.get("field") and "value" in st.values
    assert node.alive()


def test_bad_joint_state_rejected_and_last_good_state_kept(rig):
    node, client = rig
    bad = [NAN] + HOME[1:]
    client.js_positions = bad  # the stream now carries NaN
    try:
        wait_for(lambda: any(s.input == "/joint_states" and "position" in s.message and "NaN" in s.message
                             for s in client.statuses), 5.0, "a /joint_states rejection")
    finally:
        client.js_positions = list(HOME)
    n0 = len(client.trajectories)
    st = client.wait_status(client.publish_goal(["l_elbow"], [1.0]), timeout=5.0)
    assert st is not None and st.accepted, st
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    traj = client.trajectories[-1][1]
    assert list(traj.points[0].positions) == pytest.approx(HOME, abs=1e-6)


def test_burst_of_1000_goals_is_coalesced(rig):
    """1000 goals within about a second: the node keeps up (latest wins), memory stays bounded."""
    node, client = rig
    rss0 = rss_kb(node.popen.pid)
    n0 = len(client.trajectories)
    targets = [0.5 + 0.9 * (k % 100) / 100 for k in range(1000)]
    t0 = time.monotonic()
    stamps = []
    for k, q in enumerate(targets):
        stamps.append(client.publish_goal(["l_elbow"], [q]))
        # pace to ~1000/s
        ahead = t0 + (k + 1) * 1e-3 - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
    last = stamps[-1]
    st = client.wait_status(last, timeout=10.0)
    assert st is not None and st.accepted, st
    wait_for(lambda: any(list(t.points[-1].positions)[6] == pytest.approx(targets[-1], abs=2e-3)
                         for _, t in client.trajectories[n0:]), 10.0, "the trajectory of the last goal")
    n_traj = len(client.trajectories) - n0
    assert n_traj <= 1000
    # every goal is answered: planned, or superseded by a later one before it was planned
    keys = {stamp_text(s) for s in stamps}
    assert len(keys) == 1000

    def unanswered() -> set[str]:
        return keys - {st.values.get("stamp", "") for st in client.statuses}
    client.wait_until(lambda: not unanswered(), 30.0)
    left = unanswered()
    assert not left, f"{len(left)} of 1000 goals never answered"
    for _, t in client.trajectories[n0:]:
        check_trajectory(t)
    assert node.alive()
    assert rss_kb(node.popen.pid) - rss0 < 50_000


def test_burst_of_1000_bad_goals(rig):
    node, client = rig
    stamps = [client.publish_goal(["l_elbow"], [NAN]) for _ in range(1000)]
    st = client.wait_status(stamps[-1], timeout=10.0)
    assert st is not None and not st.accepted
    assert node.alive()


def _with_state(client, positions, names=None):
    """Streams `positions` (and `names`) on /joint_states until the node has planned from them
    or refused them; returns a restore function."""
    client.js_names = list(names or JOINTS)
    client.js_positions = list(positions)
    time.sleep(0.3)  # a few samples at 50 Hz reach the node (the state is the latest sample)

    def restore():
        client.js_names, client.js_positions = list(JOINTS), list(HOME)
        time.sleep(0.3)
    return restore


@pytest.mark.parametrize("elbow, expected", [
    (2.35, "the measured l_elbow = 2.35 lies outside the active limits [0.2617993877991494, 1.8500490071139892] by"),
    (1e308, "the measured l_elbow = 1e308 lies outside the active limits"),
])
def test_start_far_outside_the_limits_is_refused_not_pulled(rig, elbow, expected):
    """A measured start outside the limits by more than the start margin: no plan (its first
    point would be away from the robot), a refusal naming joint, value and limits."""
    node, client = rig
    state = list(HOME)
    state[JOINTS.index("l_elbow")] = elbow
    restore = _with_state(client, state)
    try:
        n0 = len(client.trajectories)
        st = client.wait_status(client.publish_goal(["l_elbow"], [1.0]), timeout=5.0)
        assert st is not None and not st.accepted, st
        assert expected in st.message and "widen the limits" in st.message, st.message
        assert st.values.get("field") == "joint_states.position (l_elbow)", st.values
        time.sleep(0.2)
        assert len(client.trajectories) == n0
    finally:
        restore()


def test_start_just_outside_is_pulled_and_the_plan_starts_at_the_robot(rig):
    """Outside by less than the margin (0.001 of the half range): pulled inside, reported, and
    the first point is within twice the margin of the measured state."""
    node, client = rig
    state = list(HOME)
    j = JOINTS.index("l_elbow")
    state[j] = UPPER[j] + 1e-4
    restore = _with_state(client, state)
    try:
        n0 = len(client.trajectories)
        st = client.wait_status(client.publish_goal(["l_elbow"], [1.0]), timeout=5.0)
        assert st is not None and st.accepted and "pulled inside" in st.message, st
        wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
        first = list(client.trajectories[-1][1].points[0].positions)
        margin = 0.001 * 0.5 * (UPPER[j] - LOWER[j])
        assert abs(first[j] - state[j]) <= 2 * margin + 1e-9, (first[j], state[j])
    finally:
        restore()


def test_limits_then_a_state_outside_them_is_refused(rig):
    """Limits accepted while the robot is inside; the robot then reports 1.0 outside them: a
    goal is refused, not planned from the limit (the independent run's 0.20 rad jump)."""
    node, client = rig
    st = client.wait_status(client.publish_limits(["l_elbow"], [0.5], [1.5]), timeout=5.0)
    assert st is not None and st.accepted, st
    state = list(HOME)
    state[JOINTS.index("l_elbow")] = 0.3
    restore = _with_state(client, state)
    try:
        st = client.wait_status(client.publish_goal(["l_elbow"], [1.3]), timeout=5.0)
        assert st is not None and not st.accepted, st
        assert "the measured l_elbow = 0.3 lies outside the active limits [0.5, 1.5]" in st.message, st.message
    finally:
        restore()
        j = JOINTS.index("l_elbow")
        st = client.wait_status(client.publish_limits(["l_elbow"], [LOWER[j]], [UPPER[j]]), timeout=5.0)
        assert st is not None and st.accepted, st


def test_joint_state_with_duplicate_names_is_refused(rig):
    node, client = rig
    names = list(JOINTS) + ["l_elbow"]
    positions = list(HOME) + [1.4]
    client.publish_joint_state(names, positions)
    wait_for(lambda: any(s.input == "/joint_states" and "repeats name[6]" in s.message
                         for s in client.statuses), 5.0, "a duplicate-name rejection")
    st = next(s for s in client.statuses if s.input == "/joint_states" and "repeats" in s.message)
    assert "name[7] = 'l_elbow' repeats name[6]" in st.message, st.message
    assert node.alive()


def test_limits_are_the_urdf_limits_not_wider(rig):
    """Limits above the URDF's by less than the config's old 4-decimal rounding are refused, and
    nothing published reaches beyond the URDF value (torso_yaw 0.872664626 rad)."""
    node, client = rig
    st = client.wait_status(client.publish_limits(["torso_yaw"], [-0.5], [0.8726823]), timeout=5.0)
    assert st is not None and not st.accepted, st
    assert "upper[0] (torso_yaw) = 0.8726823 is above the hardware limit 0.8726646" in st.message, st.message
    n0 = len(client.trajectories)
    st = client.wait_status(client.publish_goal(["torso_yaw"], [0.8726]), timeout=5.0)
    assert st is not None and st.accepted, st
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    yaw = max(p.positions[2] for p in client.trajectories[-1][1].points)
    assert yaw <= 0.8726646259971648, yaw
    st = client.wait_status(client.publish_goal(JOINTS, HOME), timeout=5.0)
    assert st is not None and st.accepted, st


def rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def test_zz_alive_and_every_trajectory_inside_the_limits(rig):
    """Runs last: a valid goal still works, and nothing published ever broke the guarantees."""
    node, client = rig
    n0 = len(client.trajectories)
    st = client.wait_status(client.publish_goal(JOINTS, [0.1, 0.0, 0.2, -0.8, 0.8, 0.2, 1.0]), timeout=5.0)
    assert st is not None and st.accepted, st
    wait_for(lambda: len(client.trajectories) > n0, 5.0, "a trajectory")
    assert len(client.trajectories) > 0
    for _, t in client.trajectories:
        check_trajectory(t, LOWER, UPPER)
        assert all(math.isfinite(v) for p in t.points for v in p.positions)
    assert node.alive()
    assert len(CASES) >= 20
