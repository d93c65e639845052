"""Shared fixtures of the end-to-end tests: private ROS domain ids, process start/stop, polling.

Generic on purpose (node tests and bridge tests both use it):
- `domain_id`: a ROS_DOMAIN_ID unique to the test (pid-based, so parallel sessions differ too).
- `ros_env`: os.environ + ROS_DOMAIN_ID + localhost-only discovery.
- `processes`: a factory `processes.start(name, argv, env=...)` whose processes are stopped
  (SIGINT, then SIGTERM, then SIGKILL) at the end of the test, pass or fail; logs in tmp_path.
- `wait_for(pred, timeout, what)`: polls until `pred()` is truthy, fails with `what` otherwise.
- `cdmp_bin`: the release binary `target/release/cdmp` (built by launch_scripts/setup.sh).

Run with the venv and the interface package on the paths: `source launch_scripts/env.sh`.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "launch_scripts"))

_counter = itertools.count()


def wait_for(pred, timeout: float, what: str = "condition", interval: float = 0.02):
    """Polls `pred()` until it returns a truthy value (returned) or fails after `timeout` s."""
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() >= deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


@pytest.fixture(name="wait_for")
def _wait_for():
    return wait_for


def new_domain_id() -> int:
    """A ROS_DOMAIN_ID in 100..219, different for every call of this session."""
    return 100 + (os.getpid() * 7 + next(_counter)) % 120


def ros_env_for(domain_id: int) -> dict:
    """os.environ with ROS_DOMAIN_ID = `domain_id` and localhost-only discovery."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return env


@pytest.fixture
def domain_id() -> int:
    """A ROS_DOMAIN_ID unique to the test."""
    return new_domain_id()


@pytest.fixture
def ros_env(domain_id) -> dict:
    return ros_env_for(domain_id)


@pytest.fixture(scope="session")
def cdmp_bin() -> Path:
    p = REPO / "target" / "release" / "cdmp"
    if not p.exists():
        pytest.fail(f"{p} is missing: run launch_scripts/setup.sh (cargo build --release) first")
    return p


class Proc:
    """A started process with its log file."""

    def __init__(self, name: str, popen: subprocess.Popen, log: Path):
        self.name, self.popen, self.log = name, popen, log

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""

    def stop(self, sig=signal.SIGINT, timeout: float = 5.0) -> int:
        """Stops the process: `sig`, then SIGTERM, then SIGKILL; returns its exit code."""
        if self.alive():
            for s, t in ((sig, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
                try:
                    self.popen.send_signal(s)
                except ProcessLookupError:
                    break
                try:
                    self.popen.wait(timeout=t)
                    break
                except subprocess.TimeoutExpired:
                    continue
        return self.popen.wait(timeout=2.0)


class Processes:
    def __init__(self, tmp_path: Path, env: dict):
        self.tmp_path, self.env, self.procs = tmp_path, env, []

    def start(self, name: str, argv: list, env: dict | None = None, cwd: Path = REPO) -> Proc:
        log = self.tmp_path / f"{name}.log"
        f = open(log, "wb")
        popen = subprocess.Popen([str(a) for a in argv], stdout=f, stderr=subprocess.STDOUT,
                                 env=env or self.env, cwd=cwd, stdin=subprocess.DEVNULL)
        f.close()
        p = Proc(name, popen, log)
        self.procs.append(p)
        return p

    def stop_all(self):
        for p in reversed(self.procs):
            try:
                p.stop()
            except Exception:  # never let a stuck process hide the test's own failure
                try:
                    p.popen.kill()
                except Exception:
                    pass


@pytest.fixture
def processes(tmp_path, ros_env):
    procs = Processes(tmp_path, ros_env)
    try:
        yield procs
    finally:
        procs.stop_all()
