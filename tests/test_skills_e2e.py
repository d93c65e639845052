"""End to end over real DDS: an rclpy client teaches the node a skill through ~/teach_skill, records one
through ~/record_demonstration, executes it with an rclpy ActionClient on ~/execute_skill toward a new
goal (feedback, result), cancels one execution, and sends malformed demonstrations (refused, nothing
stored). The test's /joint_states follow the node's last trajectory (a perfect controller)."""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import pytest

from sim_bridge.testing import wait_for
from sim_bridge.values import seconds

from node_helpers import HOME, JOINTS, LOWER, UPPER, check_trajectory, node_config, ready_client

cdmp_client = pytest.importorskip("sim_bridge.client", reason="rclpy missing: source launch_scripts/env.sh")
action_mod = pytest.importorskip("cdmp_msgs.action", reason="cdmp_msgs without actions: rebuild it (build_msgs.sh)")

from builtin_interfaces.msg import Duration  # noqa: E402
from cdmp_msgs.srv import DeleteSkill, ListSkills, TeachSkill  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

ExecuteSkill = action_mod.ExecuteSkill
ELBOW = JOINTS.index("l_elbow")


class Follower:
    """Publishes /joint_states sampled from the node's latest trajectory at the time since it came."""

    def __init__(self, client: Any) -> None:
        self.client = client

    def positions(self) -> list[float]:
        if not self.client.trajectories:
            return list(HOME)
        t_rx, traj = self.client.trajectories[-1]
        t = time.monotonic() - t_rx
        pts = traj.points
        times = [seconds(p.time_from_start) for p in pts]
        if t >= times[-1]:
            return list(pts[-1].positions)
        k = max(i for i, ti in enumerate(times) if ti <= t) if t >= times[0] else 0
        k = min(k, len(pts) - 2)
        w = min(max((t - times[k]) / (times[k + 1] - times[k]), 0.0), 1.0)
        return [(1 - w) * a + w * b for a, b in zip(pts[k].positions, pts[k + 1].positions)]


def demonstration(n: int = 151, duration: float = 3.0) -> JointTrajectory:
    """l_elbow (listed first) from 0.8 up to within 0.0004 of its upper limit and back to 1.0;
    l_shoulder_pitch -0.5 -> -0.9: a 2-joint subset in the node's reverse order."""
    upper = UPPER[ELBOW]
    msg = JointTrajectory()
    msg.joint_names = ["l_elbow", "l_shoulder_pitch"]
    for k in range(n):
        t = duration * k / (n - 1)
        u = t / duration
        s = 10 * u**3 - 15 * u**4 + 6 * u**5
        elbow = 0.8 + 0.2 * s + (upper - 0.0004 - 0.9) * math.sin(math.pi * u) ** 2
        p = JointTrajectoryPoint()
        p.positions = [min(elbow, upper - 0.0004), -0.5 - 0.4 * s]
        p.time_from_start = Duration(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)) % 1_000_000_000)
        msg.points.append(p)
    return msg


@pytest.fixture
def setup(processes, cdmp_bin, tmp_path, domain_id):
    lib = tmp_path / "skills"
    cfg = node_config(tmp_path)
    node = processes.start("cdmp_node", [cdmp_bin, "node", "--config", cfg, "--ros-args", "-p",
                                         f"skills.dir:={lib}"])
    clients: dict[str, Any] = {}

    def make(n: Any) -> None:
        clients["teach"] = n.create_client(TeachSkill, "/cdmp/cdmp/teach_skill")
        clients["record"] = n.create_client(SetBool, "/cdmp/cdmp/record_demonstration")
        clients["list"] = n.create_client(ListSkills, "/cdmp/cdmp/list_skills")
        clients["delete"] = n.create_client(DeleteSkill, "/cdmp/cdmp/delete_skill")
        clients["execute"] = ActionClient(n, ExecuteSkill, "/cdmp/cdmp/execute_skill")

    c = cdmp_client.CdmpClient(domain_id=domain_id, name="skills_client", setup=make)
    try:
        follower = Follower(c)
        ready_client(c, node)
        c.node.create_timer(0.02, lambda: setattr(c, "js_positions", follower.positions()))
        yield c, clients, node, lib
    finally:
        c.close()


def call(cli: Any, req: Any, timeout: float = 10.0) -> Any:
    assert cli.wait_for_service(timeout_sec=timeout), f"service {cli.srv_name} not available"
    fut = cli.call_async(req)
    wait_for(fut.done, timeout, f"a reply of {cli.srv_name}")
    return fut.result()


def teach(clients: dict[str, Any], name: str, demo: JointTrajectory, overwrite: bool = False) -> Any:
    req = TeachSkill.Request()
    req.name, req.demonstration, req.overwrite = name, demo, overwrite
    return call(clients["teach"], req)


def names(clients: dict[str, Any]) -> list[str]:
    return list(call(clients["list"], ListSkills.Request()).names)


def send(clients: dict[str, Any], goal: Any, feedback: list[Any]) -> Any:
    ac = clients["execute"]
    assert ac.wait_for_server(timeout_sec=10.0), "no ~/execute_skill action server"
    fut = ac.send_goal_async(goal, feedback_callback=lambda f: feedback.append(f.feedback))
    wait_for(fut.done, 10.0, "the goal's acceptance")
    handle = fut.result()
    assert handle.accepted
    return handle


def result_of(handle: Any, timeout: float = 20.0) -> Any:
    fut = handle.get_result_async()
    wait_for(fut.done, timeout, "the action's result")
    return fut.result()


def test_teach_execute_cancel_and_refusals(setup):
    c, clients, node, lib = setup
    r = teach(clients, "wave", demonstration())
    assert r.success, r.message
    assert r.rmse_rad <= 0.01 and Path(r.skill_file) == lib / "wave.json"
    # the peak, 0.0004 below the limit, is within the pull-inside margin (0.001 of the half range): reported
    assert "samples pulled inside the limits" in r.message and "l_elbow" in r.message, r.message
    assert names(clients) == ["wave"]

    # malformed demonstrations: each refused naming what is wrong, nothing stored
    bad: list[tuple[JointTrajectory, str]] = []
    d = demonstration()
    d.joint_names = ["l_elbow", "no_such_joint"]
    bad.append((d, "joint_names[1] = 'no_such_joint'"))
    d = demonstration()
    d.joint_names = ["l_elbow", "l_elbow"]
    bad.append((d, "duplicate"))
    d = demonstration()
    d.points = d.points[:2]
    bad.append((d, "at least 3 samples"))
    d = demonstration()
    d.points[7].time_from_start = d.points[6].time_from_start
    bad.append((d, "points[7].time_from_start"))
    d = demonstration()
    d.points[9].positions = [float("nan"), -0.5]
    bad.append((d, "points[9].positions[0] (l_elbow) = NaN"))
    d = demonstration()
    d.points[11].positions = [1.0]
    bad.append((d, "points[11].positions = length 1"))
    d = demonstration()
    d.points[75].positions = [UPPER[ELBOW] + 0.01, -0.7]
    bad.append((d, "points[75].positions[0] (l_elbow)"))
    for demo, expected in bad:
        r = teach(clients, "bad_one", demo)
        assert not r.success and expected in r.message, (expected, r.message)
    assert not teach(clients, "no spaces", demonstration()).success
    r = teach(clients, "wave", demonstration())
    assert not r.success and "overwrite" in r.message, r.message
    assert names(clients) == ["wave"]
    assert sorted(p.name for p in lib.iterdir()) == ["wave.json"]

    # execution toward a new goal, at another duration: feedback, then the measured arrival
    goal = ExecuteSkill.Goal()
    goal.skill, goal.duration_s = "wave", 2.0
    goal.goal.name, goal.goal.position = ["l_elbow"], [1.2]
    feedback: list[Any] = []
    n0 = len(c.trajectories)
    res = result_of(send(clients, goal, feedback))
    assert res.result.success, res.result.message
    assert res.result.final_error_rad <= 0.01 and res.result.points > 100
    assert feedback and 0.0 <= feedback[-1].progress <= 1.0
    assert len(c.trajectories) > n0
    final = check_trajectory(c.trajectories[-1][1])
    assert final[ELBOW] == pytest.approx(1.2, abs=0.01)
    elbow_peak = max(p.positions[ELBOW] for p in c.trajectories[-1][1].points)
    assert 1.5 < elbow_peak < UPPER[ELBOW]  # the demonstrated rise toward the limit, kept inside
    for q, lo, hi in zip(final, LOWER, UPPER):
        assert lo < q < hi

    # a second execution, canceled while it moves: a stopping trajectory, result canceled
    goal.goal.position = [0.9]
    goal.duration_s = 3.0
    handle = send(clients, goal, [])
    wait_for(lambda: len(c.trajectories) > n0 + 1, 5.0, "the second execution's trajectory")
    n1 = len(c.trajectories)
    time.sleep(0.5)  # let the arm move before cancelling (not a wait for a condition)
    cfut = handle.cancel_goal_async()
    wait_for(cfut.done, 10.0, "the cancel reply")
    res = result_of(handle)
    assert res.status == 5, res  # GoalStatus.STATUS_CANCELED
    assert "canceled" in res.result.message
    wait_for(lambda: len(c.trajectories) > n1, 5.0, "the stopping trajectory")
    stop = c.trajectories[-1][1]
    check_trajectory(stop)
    assert any(s.values.get("stop") == "execute_skill canceled" for s in c.statuses)

    # an unknown skill: aborted with the reason
    goal.skill = "nope"
    res = result_of(send(clients, goal, []))
    assert not res.result.success and "no such skill" in res.result.message

    # kinesthetic teaching: record /joint_states, teach the recording (empty points)
    r = call(clients["record"], SetBool.Request(data=True))
    assert r.success, r.message
    time.sleep(0.5)  # record half a second of /joint_states (50 Hz)
    r = call(clients["record"], SetBool.Request(data=False))
    assert r.success and "samples" in r.message, r.message
    r = teach(clients, "recorded", JointTrajectory())
    assert r.success, r.message
    assert names(clients) == ["recorded", "wave"]

    r = call(clients["delete"], DeleteSkill.Request(name="wave"))
    assert r.success, r.message
    assert names(clients) == ["recorded"] and not (lib / "wave.json").exists()
    assert node.alive()


def test_library_is_loaded_at_start_and_a_corrupt_file_is_skipped(processes, cdmp_bin, tmp_path, domain_id):
    lib = tmp_path / "skills"
    lib.mkdir()
    (lib / "broken.json").write_text('{"format": "cdmp.library_skill", ')
    cfg = node_config(tmp_path)
    node = processes.start("cdmp_node", [cdmp_bin, "node", "--config", cfg, "--ros-args", "-p",
                                         f"skills.dir:={lib}"])
    box: dict[str, Any] = {}
    c = cdmp_client.CdmpClient(domain_id=domain_id, name="skills_client2",
                               setup=lambda n: box.update(list=n.create_client(ListSkills, "/cdmp/cdmp/list_skills")))
    try:
        r = call(box["list"], ListSkills.Request(), timeout=20.0)
        assert list(r.names) == [] and r.total == 0
        wait_for(lambda: "broken.json skipped" in node.output(), 5.0, "the skipped file in the log")
        assert node.alive()
    finally:
        c.close()
