"""ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS honoured by the Rust learner, across two
hosts made of network namespaces: host A (the learner) and host B (two ball-drop bridges, SUBNET)
joined by a veth pair with multicast. A LOCALHOST learner on A does not find B's bridges; a SUBNET
one learns over them, through launch_scripts/ball_drop.sh (the multi-host recipe of
docs/learning.md), with the costs of a run on one host; a LOCALHOST learner with B as a static
peer learns over them too; an OFF learner finds nobody, not even on its own host.

Needs root (`ip netns`); skipped with the reason otherwise.
Run with `source launch_scripts/env.sh; pytest tests/test_discovery_range.py`.
"""
from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from sim_bridge.testing import REPO, Proc, Processes, wait_for

BRIDGES = ["dra", "drb"]
LEARN = ["learn", "--task", "ball_drop", "--updates", "1", "--rollouts", "3", "--seed", "7", "--timeout", "30"]


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


class Hosts:
    """Network namespaces `a` and `b` joined by a veth pair (10.231.N.1 and .2, multicast on)."""

    def __init__(self) -> None:
        n = os.getpid() % 250
        self.a, self.b = f"cdmp_a{n}", f"cdmp_b{n}"
        self.addr = {self.a: f"10.231.{n}.1", self.b: f"10.231.{n}.2"}
        self.veth = {self.a: f"cdmpva{n}", self.b: f"cdmpvb{n}"}

    def up(self) -> None:
        self.down()
        ip("netns", "add", self.a)
        ip("netns", "add", self.b)
        ip("link", "add", self.veth[self.a], "type", "veth", "peer", "name", self.veth[self.b])
        for ns in (self.a, self.b):
            dev = self.veth[ns]
            ip("link", "set", dev, "netns", ns)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "addr", "add", f"{self.addr[ns]}/24", "dev", dev)
            ip("-n", ns, "link", "set", dev, "multicast", "on", "up")
            ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)

    def down(self) -> None:
        for ns in (self.a, self.b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)

    @staticmethod
    def run_in(ns: str, argv: list) -> list:
        return ["ip", "netns", "exec", ns, *[str(a) for a in argv]]


@pytest.fixture(scope="module")
def hosts() -> Iterator[Hosts]:
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (ip netns add)")
    h = Hosts()
    try:
        h.up()
    except (OSError, subprocess.CalledProcessError) as e:
        h.down()
        detail = getattr(e, "stderr", "") or str(e)
        pytest.skip(f"cannot make network namespaces here: {detail.strip()}")
    try:
        yield h
    finally:
        h.down()


def env_with(ros_env: dict, discovery_range: str, peers: str = "") -> dict:
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE=discovery_range)
    env.pop("ROS_STATIC_PEERS", None)
    if peers:
        env["ROS_STATIC_PEERS"] = peers
    return env


@pytest.fixture
def bridges_on_b(hosts, processes, ros_env) -> list:
    env = env_with(ros_env, "SUBNET")
    procs = [processes.start(f"bridge_{ns}", hosts.run_in(hosts.b, [
        "python", "-m", "sim_bridge.node", "--scene", "ball_drop", "--namespace", ns, "--rollouts-only"]), env=env)
        for ns in BRIDGES]
    for p in procs:
        def up(p: Proc = p) -> bool:
            return "sim_bridge up" in p.output() or not p.alive()
        wait_for(up, 90.0, f"{p.name} up")
        assert p.alive(), p.output()
    return procs


def learn_in(processes: Processes, ns_argv: list, env: dict, name: str, out: Path, *extra: str):
    """`cdmp learn` (LEARN) over BRIDGES, run to its end; the process."""
    p = processes.start(name, ns_argv + LEARN + ["--bridges", ",".join(BRIDGES), "--out", str(out), *extra], env=env)
    wait_for(lambda: not p.alive(), 240.0, f"{name} to finish")
    return p


def costs(skill_file: Path) -> tuple[list, list]:
    s = json.loads(skill_file.read_text())
    return s["rollout_costs"], s["eval_costs"]


def test_localhost_learner_does_not_find_bridges_on_another_host(hosts, bridges_on_b, processes, ros_env,
                                                                 cdmp_bin, tmp_path):
    p = learn_in(processes, hosts.run_in(hosts.a, [cdmp_bin]), env_with(ros_env, "LOCALHOST"), "learn_localhost",
                 tmp_path / "lh", "--set", "learn.connect_timeout_s=8")
    out = p.output()
    assert p.popen.returncode != 0, out
    assert "discovery range LOCALHOST (loopback only" in out, out
    assert "none of the bridges" in out, out


def test_off_learner_finds_nobody_even_on_its_own_host(hosts, bridges_on_b, processes, ros_env, cdmp_bin, tmp_path):
    p = learn_in(processes, hosts.run_in(hosts.b, [cdmp_bin]), env_with(ros_env, "OFF", hosts.addr[hosts.b]),
                 "learn_off", tmp_path / "off", "--set", "learn.connect_timeout_s=8")
    out = p.output()
    assert p.popen.returncode != 0 and "none of the bridges" in out, out
    assert "discovery range OFF (no discovery; static peers" in out and "ignored" in out, out


def test_subnet_learner_on_another_host_learns_the_costs_of_one_host(hosts, bridges_on_b, processes, ros_env,
                                                                     cdmp_bin, tmp_path):
    # one host: the learner beside the bridges on B
    single = learn_in(processes, hosts.run_in(hosts.b, [cdmp_bin]), env_with(ros_env, "LOCALHOST"),
                      "learn_one_host", tmp_path / "one")
    assert single.popen.returncode == 0, single.output()
    # two hosts: ball_drop.sh on A with B's bridges as remote bridges (the documented recipe)
    out = tmp_path / "two"
    script = processes.start("ball_drop_two_hosts", hosts.run_in(hosts.a, [
        REPO / "launch_scripts" / "ball_drop.sh", "--discovery-range", "SUBNET", "--bridges", "0",
        "--remote-bridges", ",".join(BRIDGES), "--runs", "1", "--seed0", "7", "--updates", "1", "--rollouts", "3",
        "--no-control", "--no-start-variant", "--no-snapshots", "--out", out]), env=env_with(ros_env, "SUBNET"))
    wait_for(lambda: not script.alive(), 300.0, "ball_drop.sh over two hosts to finish")
    log = script.output()
    assert script.popen.returncode == 0, log
    assert "discovery range SUBNET" in log, log
    learner_log = (out / "logs" / "run_seed7.log").read_text()
    assert "discovery range SUBNET (multicast on every interface)" in learner_log, learner_log
    assert costs(out / "runs" / "skill_ball_drop_seed7.json") == costs(tmp_path / "one" / "skill_ball_drop_seed7.json")


def test_localhost_learner_with_a_static_peer_learns_over_it(hosts, bridges_on_b, processes, ros_env, cdmp_bin,
                                                              tmp_path):
    p = learn_in(processes, hosts.run_in(hosts.a, [cdmp_bin]), env_with(ros_env, "LOCALHOST", hosts.addr[hosts.b]),
                 "learn_static_peer", tmp_path / "sp")
    out = p.output()
    assert p.popen.returncode == 0, out
    assert f"discovery range LOCALHOST (this host by unicast, no multicast), static peers {hosts.addr[hosts.b]}" in out
