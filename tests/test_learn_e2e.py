"""PI² learning end to end over DDS: `cdmp learn` and the node's /cdmp/learn against real sim
bridges (pybullet) on a private ROS_DOMAIN_ID, and the faults: a bridge that hangs or dies
mid-learning. Every process is stopped at the end (pass or fail); every wait has a deadline.

Run with `source launch_scripts/env.sh; pytest tests/test_learn_e2e.py` (needs target/release/cdmp).
"""
from __future__ import annotations

import json
import re
import signal
import time
from pathlib import Path

import pytest

from sim_bridge.testing import REPO, wait_for

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("cdmp_msgs")

from builtin_interfaces.msg import Duration  # noqa: E402
from cdmp_msgs.msg import LearningProgress  # noqa: E402
from cdmp_msgs.srv import LearnPI2, ListSkills, TeachSkill  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402


def start_bridge(processes, ns: str, rollouts_only: bool = False):
    return processes.start(f"bridge_{ns}", ["python", "-m", "sim_bridge.node", "--scene", "ball_drop",
                                            "--namespace", ns] + (["--rollouts-only"] if rollouts_only else []))


def wait_bridge_up(bridge, timeout: float = 60.0) -> None:
    wait_for(lambda: "sim_bridge up" in bridge.output() or not bridge.alive(), timeout, f"{bridge.name} up")
    assert bridge.alive(), bridge.output()


def learn_config(tmp_path: Path, bridges: list[str], timeout_s: float = 20.0) -> Path:
    """A learn.toml with absolute paths (robot and scenes of the repository), the given bridges and a
    skill directory under tmp_path."""
    text = (REPO / "config" / "learn.toml").read_text()
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if key == "robot":
            line = f'robot = "{REPO / "config" / "robot.toml"}"'
        elif key == "scenes":
            line = f'scenes = "{REPO / "config" / "scenes.toml"}"'
        elif key == "bridges":
            line = "bridges = [" + ", ".join(f'"{b}"' for b in bridges) + "]"
        elif key == "timeout_s":
            line = f"timeout_s = {timeout_s}"
        elif key == "skill_dir":
            line = f'skill_dir = "{tmp_path / "skills"}"'
        lines.append(line)
    d = tmp_path / "cfg"
    d.mkdir(exist_ok=True)
    p = d / "learn.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def node_argv(cdmp_bin: str, cfg: Path, tmp_path: Path) -> list:
    """The node with the learning config `cfg` and its skill library under tmp_path/library."""
    return [cdmp_bin, "node", "--config", REPO / "config" / "node.toml", "--learn-config", cfg,
            "--ros-args", "-p", f"skills.dir:={tmp_path / 'library'}"]


class Client:
    """An rclpy client of /cdmp/learn that records /cdmp/learning_progress."""

    def __init__(self, domain_id: int):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("learn_test_client", context=self.ctx)
        self.exe = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.exe.add_node(self.node)
        self.progress: list[LearningProgress] = []
        self.node.create_subscription(LearningProgress, "/cdmp/learning_progress", self.progress.append, 50)
        self.learned: list[JointTrajectory] = []
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointTrajectory, "/cdmp/learned_trajectory", self.learned.append, latched)
        self.cli = self.node.create_client(LearnPI2, "/cdmp/learn")

    def spin_until(self, pred, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.exe.spin_once(timeout_sec=0.05)
            v = pred()
            if v:
                return v
        pytest.fail(f"timed out after {timeout} s waiting for {what}")

    def call_async(self, **kw):
        assert self.cli.wait_for_service(timeout_sec=30.0), "/cdmp/learn not available"
        return self.cli.call_async(LearnPI2.Request(**kw))

    def close(self):
        self.exe.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def test_cli_learns_two_updates_and_resumes(processes, cdmp_bin, tmp_path, domain_id):
    # a learning bridge: rollouts only, no live simulation
    b = start_bridge(processes, "le", rollouts_only=True)
    wait_bridge_up(b)
    assert "rollouts only" in b.output()
    out = tmp_path / "out"
    argv = [cdmp_bin, "learn", "--task", "ball_drop", "--updates", "2", "--rollouts", "3", "--seed", "4",
            "--bridges", "le", "--out", out, "--timeout", "20"]
    p = processes.start("learn", argv)
    wait_for(lambda: not p.alive(), 50.0, "cdmp learn to finish")
    log = p.output()
    assert p.popen.returncode == 0, log
    assert "2/2" in log  # the progress line
    last = json.loads(log.strip().splitlines()[-1])
    skill = json.loads(Path(last["skill_file"]).read_text())
    assert skill["format"] == "cdmp.skill" and skill["updates_done"] == 2
    assert len(skill["rollout_costs"]) == 6 and len(skill["eval_costs"]) == 2
    assert skill["initial_eval"] is not None and not skill["initial_eval"]["success"]  # the wrong estimate misses
    assert all(r["sent_limit_violations"] == 0 and r["bridge_limit_violations"] == 0 for r in skill["records"])
    # 2 x 3 exploratory rollouts and 2 evaluations (the first travelled in update 2's batch)
    assert len(skill["records"]) == 2 * 4
    assert [r["exploratory"] for r in skill["records"]] == [True] * 3 + [False] + [True] * 3 + [False]
    # resume to 3 updates: the history of the first two is kept
    p = processes.start("learn_resume", argv[:5] + ["3"] + argv[6:] + ["--resume"])
    wait_for(lambda: not p.alive(), 40.0, "cdmp learn --resume to finish")
    assert p.popen.returncode == 0, p.output()
    s2 = json.loads(Path(last["skill_file"]).read_text())
    assert s2["updates_done"] == 3 and s2["rollout_costs"][:6] == skill["rollout_costs"]
    assert b.stop(signal.SIGTERM) == 0
    # the node loads the skill at start and publishes its learned trajectory once
    c = Client(domain_id)
    got: list[JointTrajectory] = []
    c.node.create_subscription(JointTrajectory, "/cdmp/trajectory", got.append, 10)
    try:
        node = processes.start("node_skill", [cdmp_bin, "node", "--config", REPO / "config" / "node.toml",
                                              "--skill", last["skill_file"]])
        c.spin_until(lambda: got, 20.0, "the skill's trajectory on /cdmp/trajectory")
        assert len(got[0].points) == 201
        assert list(got[0].points[-1].positions) == s2["learned_positions"][-7:]
        assert "skill" in node.output() and node.stop(signal.SIGINT) == 0
    finally:
        c.close()
    # a broken skill file stops the node with a message naming it
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "cdmp.skill"')
    p = processes.start("node_bad_skill", [cdmp_bin, "node", "--config", REPO / "config" / "node.toml",
                                           "--skill", bad])
    wait_for(lambda: not p.alive(), 20.0, "the node to refuse the bad skill file")
    assert p.popen.returncode != 0 and str(bad) in p.output(), p.output()


def test_node_service_learns_and_keeps_serving(processes, cdmp_bin, tmp_path, domain_id):
    b = start_bridge(processes, "ln")
    cfg = learn_config(tmp_path, ["ln"])
    node = processes.start("node", node_argv(cdmp_bin, cfg, tmp_path))
    wait_bridge_up(b)
    c = Client(domain_id)
    try:
        fut = c.call_async(task="ball_drop", updates=2, rollouts_per_update=3, seed=5)
        # a second request while learning is refused at once: the node keeps serving
        c.spin_until(lambda: len(c.progress) >= 1 or fut.done(), 40.0, "first progress message")
        busy = c.call_async(task="ball_drop", updates=1, rollouts_per_update=3, seed=6)
        c.spin_until(lambda: busy.done(), 10.0, "the refusal of a second request")
        assert not busy.result().success and "in progress" in busy.result().message
        c.spin_until(lambda: fut.done(), 60.0, "the LearnPI2 reply")
        r = fut.result()
        assert r.success, r.message
        assert len(r.rollout_costs) == 6 and len(r.eval_costs) == 2
        # the reply carries the full learned trajectory (~36 KB: a fragmented reply), the same as
        # the latched /cdmp/learned_trajectory
        assert len(r.trajectory.points) == 201 and len(r.trajectory.joint_names) == 7
        c.spin_until(lambda: c.learned, 10.0, "the full learned trajectory")
        full = c.learned[-1]
        assert len(full.points) == 201
        assert [list(p.positions) + list(p.velocities) for p in full.points] == \
            [list(p.positions) + list(p.velocities) for p in r.trajectory.points]
        assert Path(r.skill_file).exists()
        # the learned skill is a library skill: stored, listed, and the initial policy of a new run
        assert r.library_skill == "ball_drop_seed5", r.message
        lib = json.loads((tmp_path / "library" / "ball_drop_seed5.json").read_text())
        assert lib["format"] == "cdmp.library_skill" and lib["source"] == "pi2"
        assert lib["primitive"]["weights"] == json.loads(Path(r.skill_file).read_text())["primitive"]["weights"]
        lister = c.node.create_client(ListSkills, "/cdmp/cdmp/list_skills")
        assert lister.wait_for_service(timeout_sec=20.0)
        names = lister.call_async(ListSkills.Request(prefix="ball_drop"))
        c.spin_until(lambda: names.done(), 10.0, "the ListSkills reply")
        assert list(names.result().names) == ["ball_drop_seed5"]
        unknown = c.call_async(task="ball_drop", updates=1, rollouts_per_update=3, seed=5, from_skill="nope")
        c.spin_until(lambda: unknown.done(), 10.0, "the refusal of an unknown from_skill")
        assert not unknown.result().success and "from_skill = 'nope'" in unknown.result().message
        again = c.call_async(task="ball_drop", updates=1, rollouts_per_update=3, seed=5,
                             from_skill="ball_drop_seed5", skill_name="refined")
        c.spin_until(lambda: again.done(), 60.0, "the LearnPI2 reply from a library skill")
        a = again.result()
        assert a.success and a.library_skill == "refined", a.message
        assert a.skill_file.endswith("skill_ball_drop_seed5_from_ball_drop_seed5.json")
        # its first evaluation is the library skill's policy: the learned run's last evaluation
        first = json.loads(Path(a.skill_file).read_text())["initial_eval"]["cost"]
        assert abs(first - r.eval_costs[-1]) <= 1e-3 * abs(r.eval_costs[-1]), (first, list(r.eval_costs))
        c.spin_until(lambda: len(c.progress) >= 2, 5.0, "two progress messages")
        assert [m.update for m in c.progress[:2]] == [1, 2] and c.progress[1].rollouts_done == 6
        # bad request: named field
        bad = c.call_async(task="juggle", updates=1, rollouts_per_update=3, seed=1)
        c.spin_until(lambda: bad.done(), 10.0, "the refusal of a bad task")
        assert not bad.result().success and "task = 'juggle'" in bad.result().message
        assert node.alive()
    finally:
        c.close()
    assert node.stop(signal.SIGINT) == 0, node.output()


def test_bridge_hang_fails_clearly_then_retry_resumes(processes, cdmp_bin, tmp_path, domain_id):
    """The only bridge hangs mid-learning: a clear failure within the timeout, the last saved skill
    intact, the node up; once the bridge is back the same request continues from the saved update."""
    b = start_bridge(processes, "lf")
    timeout_s = 6.0
    cfg = learn_config(tmp_path, ["lf"], timeout_s=timeout_s)
    node = processes.start("node", node_argv(cdmp_bin, cfg, tmp_path))
    wait_bridge_up(b)
    c = Client(domain_id)
    try:
        fut = c.call_async(task="ball_drop", updates=6, rollouts_per_update=3, seed=8)
        c.spin_until(lambda: len(c.progress) >= 1 or fut.done(), 40.0, "first progress message")
        b.popen.send_signal(signal.SIGSTOP)  # the bridge hangs
        t0 = time.monotonic()
        assert not fut.done(), fut.result().message  # still learning when the bridge hangs
        c.spin_until(lambda: fut.done(), timeout_s * 3 + 15.0, "the failure reply")
        r = fut.result()
        elapsed = time.monotonic() - t0
        assert not r.success
        assert "no live sim bridge left" in r.message and f"no reply within {timeout_s:.1f} s" in r.message, r.message
        assert elapsed < timeout_s + 10.0, elapsed
        skill_file = tmp_path / "skills" / "skill_ball_drop_seed8.json"
        s = json.loads(skill_file.read_text())  # intact JSON
        done = s["updates_done"]
        # the evaluation of the last saved update may be pending (it travels in the next batch)
        assert 1 <= done < 6 and done - 1 <= len(s["eval_costs"]) <= done
        assert node.alive()
        b.popen.send_signal(signal.SIGCONT)  # the bridge is back
        time.sleep(1.0)
        fut = c.call_async(task="ball_drop", updates=done + 1, rollouts_per_update=3, seed=8)
        c.spin_until(lambda: fut.done(), 40.0, "the retry's reply")
        r = fut.result()
        assert r.success, r.message
        assert len(r.eval_costs) == done + 1 and len(r.rollout_costs) == 3 * (done + 1)
        assert r.rollout_costs[: 3 * done].tolist() == s["rollout_costs"]
    finally:
        c.close()
        if b.alive():
            b.popen.send_signal(signal.SIGCONT)
    assert node.stop(signal.SIGINT) == 0, node.output()


def test_bridge_dies_learning_carries_on(processes, cdmp_bin, tmp_path, domain_id):
    """Two bridges; one is stopped mid-learning: the rollouts go to the other, learning finishes."""
    ba, bb = start_bridge(processes, "ka"), start_bridge(processes, "kb")
    cfg = learn_config(tmp_path, ["ka", "kb"], timeout_s=8.0)  # the live bridge must not time out under load
    node = processes.start("node", node_argv(cdmp_bin, cfg, tmp_path))
    wait_bridge_up(ba)
    wait_bridge_up(bb)
    c = Client(domain_id)
    try:
        fut = c.call_async(task="ball_drop", updates=4, rollouts_per_update=4, seed=9)
        c.spin_until(lambda: len(c.progress) >= 1 or fut.done(), 40.0, "first progress message")
        bb.stop(signal.SIGTERM)
        c.spin_until(lambda: fut.done(), 90.0, "the LearnPI2 reply")
        r = fut.result()
        assert r.success, f"{r.message}\n{node.output()}"
        assert len(r.eval_costs) == 4 and len(r.rollout_costs) == 16, r.message
        assert "retired" in node.output(), node.output()
    finally:
        c.close()
    assert node.stop(signal.SIGINT) == 0, node.output()


def test_node_action_feedback_and_cancel_keeps_the_skill(processes, cdmp_bin, tmp_path, domain_id):
    """The action form of /cdmp/learn: feedback after every update; a cancel stops after the update
    in flight, and what was learned is kept (skill file, library skill)."""
    from cdmp_msgs.action import LearnPI2 as LearnAction
    from rclpy.action import ActionClient

    b = start_bridge(processes, "la", rollouts_only=True)
    cfg = learn_config(tmp_path, ["la"])
    node = processes.start("node", node_argv(cdmp_bin, cfg, tmp_path))
    wait_bridge_up(b)
    c = Client(domain_id)
    try:
        ac = ActionClient(c.node, LearnAction, "/cdmp/cdmp/learn_pi2")
        assert ac.wait_for_server(timeout_sec=30.0), "/cdmp/cdmp/learn_pi2 not available"
        feedback: list = []
        send = ac.send_goal_async(LearnAction.Goal(task="ball_drop", updates=8, rollouts_per_update=3, seed=9),
                                  feedback_callback=lambda m: feedback.append(m.feedback))
        c.spin_until(lambda: send.done(), 20.0, "the goal's acceptance")
        gh = send.result()
        assert gh.accepted
        c.spin_until(lambda: feedback, 60.0, "the first feedback")
        assert feedback[0].update == 1 and feedback[0].updates_total == 8 and feedback[0].rollouts_done == 3
        # the service shares the learning thread: refused while the action's run is in progress
        busy = c.call_async(task="ball_drop", updates=1, rollouts_per_update=3, seed=10)
        c.spin_until(lambda: busy.done(), 10.0, "the refusal of a service request")
        assert not busy.result().success and "in progress" in busy.result().message
        cancel = gh.cancel_goal_async()
        c.spin_until(lambda: cancel.done(), 10.0, "the cancel reply")
        assert len(cancel.result().goals_canceling) == 1
        res = gh.get_result_async()
        c.spin_until(lambda: res.done(), 60.0, "the action's result")
        r = res.result()
        x = r.result
        assert r.status == 5, (r.status, x.message)  # GoalStatus.STATUS_CANCELED
        assert 1 <= x.updates_done < 8 and "stopped after" in x.message, x.message
        assert x.best_cost == min(x.eval_costs) and len(x.eval_costs) == x.updates_done
        assert all(f.best_cost >= x.best_cost for f in feedback if f.best_cost == f.best_cost)
        saved = json.loads(Path(x.skill_file).read_text())
        assert saved["updates_done"] == x.updates_done
        assert x.library_skill == "ball_drop_seed9", x.message
        # the library keeps the best-evaluated policy so far (the skill file the last, to resume)
        kept = re.search(r"kept the policy of update (\d+)", x.message)
        assert kept, x.message
        u = int(kept.group(1))
        assert x.eval_costs[u - 1] == x.best_cost
        lib = json.loads((tmp_path / "library" / "ball_drop_seed9.json").read_text())
        same = lib["primitive"]["weights"] == saved["primitive"]["weights"]
        assert same == (u == x.updates_done) or x.eval_costs[-1] == x.best_cost
        # the ball drop from a taught skill: a demonstration from the task's start to its goal, its
        # joints in reverse order, taught through ~/teach_skill and learned from with from_skill
        joints, q0, q1 = saved["joint_names"][::-1], saved["start"][::-1], saved["goal"][::-1]
        demo = JointTrajectory(joint_names=joints)
        for k in range(31):
            a = k / 30
            s_ = a * a * a * (10 - 15 * a + 6 * a * a)
            demo.points.append(JointTrajectoryPoint(
                positions=[p0 + s_ * (p1 - p0) for p0, p1 in zip(q0, q1)],
                time_from_start=Duration(sec=int(2 * a), nanosec=int(round((2 * a % 1) * 1e9)))))
        teacher = c.node.create_client(TeachSkill, "/cdmp/cdmp/teach_skill")
        assert teacher.wait_for_service(timeout_sec=20.0)
        t = teacher.call_async(TeachSkill.Request(name="drop_taught", demonstration=demo))
        c.spin_until(lambda: t.done(), 20.0, "the TeachSkill reply")
        assert t.result().success, t.result().message
        run = c.call_async(task="ball_drop", updates=1, rollouts_per_update=3, seed=9, from_skill="drop_taught")
        c.spin_until(lambda: run.done(), 60.0, "the LearnPI2 reply from a taught skill")
        d = run.result()
        assert d.success and d.library_skill == "ball_drop_seed9_from_drop_taught", d.message
        first = json.loads(Path(d.skill_file).read_text())["records"][0]
        assert first["sent_limit_violations"] == 0 and first["bridge_limit_violations"] == 0
        assert node.alive()
    finally:
        c.close()
    assert node.stop(signal.SIGINT) == 0, node.output()
