"""Helpers of the end-to-end tests (imported by tests/conftest.py and the test modules; a module
name of its own so that it cannot clash with sim_bridge/tests/conftest.py in one pytest run)."""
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
if str(REPO / "launch_scripts") not in sys.path:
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
