"""The one set of helpers for starting processes and ROS clients, used by the tests
(`sim_bridge/tests`, `tests/`), the benchmarks and the experiment drivers (`launch_scripts/`):
private ROS domain ids, environments, processes with log files stopped with deadlines (SIGINT,
SIGTERM, SIGKILL), polling with a deadline, a sim bridge subprocess and an rclpy client in its own
context. Every wait has a deadline; every process is stopped by its owner, also on failure."""

from __future__ import annotations

import itertools
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .config import repo_root

REPO = repo_root()
NODE_TOML = REPO / "config" / "node.toml"

_counter = itertools.count()


class WaitTimeout(AssertionError):
    """A condition did not hold within its deadline (an AssertionError, so a test fails with it)."""


def wait_for(pred: Callable[[], Any], timeout: float, what: str = "condition",
             interval: float = 0.02) -> Any:
    """Polls `pred()` until it returns a truthy value (returned) or raises WaitTimeout after
    `timeout` s."""
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() >= deadline:
            raise WaitTimeout(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


def new_domain_id() -> int:
    """A ROS_DOMAIN_ID in 100..219, different for every call in this process (pid-based, so
    concurrent sessions differ too)."""
    return 100 + (os.getpid() * 7 + next(_counter)) % 120


def private_domain_id(offset: int = 0) -> int:
    """A ROS_DOMAIN_ID for one test module: `new_domain_id()` (the offset is kept for callers that
    name their module; ids stay distinct within a process)."""
    del offset
    return new_domain_id()


def ros_env_for(domain_id: int) -> dict:
    """os.environ with ROS_DOMAIN_ID = `domain_id` and localhost-only discovery."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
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

    def stop(self, sig: int = signal.SIGINT, timeout: float = 5.0) -> int:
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
    """Child processes with log files in `log_dir`, all stopped by `stop_all` (latest first)."""

    def __init__(self, log_dir: Path, env: dict):
        self.tmp_path, self.env = Path(log_dir), env
        self.procs: list[Proc] = []

    def start(self, name: str, argv: list, env: dict | None = None, cwd: Path = REPO) -> Proc:
        log = self.tmp_path / f"{name}.log"
        f = open(log, "wb")
        popen = subprocess.Popen([str(a) for a in argv], stdout=f, stderr=subprocess.STDOUT,
                                 env=env or self.env, cwd=cwd, stdin=subprocess.DEVNULL)
        f.close()
        p = Proc(name, popen, log)
        self.procs.append(p)
        return p

    def get(self, name: str) -> Proc | None:
        """The latest process started as `name`."""
        return next((p for p in reversed(self.procs) if p.name == name), None)

    def check(self) -> None:
        """Raises RuntimeError naming the first process that exited, with the tail of its log."""
        for p in self.procs:
            if not p.alive():
                raise RuntimeError(f"{p.name} exited with code {p.popen.returncode}:\n{p.output()[-2000:]}")

    def stop(self, name: str, sig: int = signal.SIGINT, timeout: float = 8.0) -> None:
        """Stops and forgets the latest process started as `name` (if any)."""
        p = self.get(name)
        if p is not None:
            self.procs.remove(p)
            p.stop(sig, timeout)

    def stop_all(self) -> None:
        for p in reversed(self.procs):
            try:
                p.stop()
            except Exception:  # noqa: BLE001  (never let a stuck process hide the caller's own failure)
                try:
                    p.popen.kill()
                except Exception:  # noqa: BLE001
                    pass
        self.procs = []


def node_config(dest: Path, **overrides: object) -> Path:
    """config/node.toml with its robot path made absolute and the `key = value` line of each
    override replaced (`dt_s=0.001`, `mode='"online"'`: values written as given, TOML text), written
    to `dest` (a `.toml` file, or a folder: `dest/node.toml`); returns the file. `joints=` adds a
    `[joints]` table (node.toml has none: the joints come from robot.toml). ValueError names a key
    that is not once in node.toml."""
    text = NODE_TOML.read_text()
    for key, value in overrides.items():
        if key == "joints":  # node.toml has no [joints] (robot.toml by reference): add one
            text = text.replace("[plan]", f"[joints]\n{value}\n\n[plan]", 1)
            continue
        text, n = re.subn(rf"(?m)^{re.escape(key)}\s*=.*$", f"{key} = {value}", text)
        if n != 1:
            raise ValueError(f"node_config: no unique key {key} in {NODE_TOML}")
    text = text.replace('robot = "robot.toml"', f'robot = "{REPO / "config" / "robot.toml"}"')
    path = dest if dest.suffix == ".toml" else dest / "node.toml"
    path.write_text(text)
    return path


def bridge_argv(namespace: str = "", scene: str = "empty", extra_args: list[str] | None = None,
                config: str | Path | None = None) -> list[str]:
    """The command line of a sim bridge on the repository's configs (robot config `config`,
    default config/robot.toml; relative paths are relative to the repository root)."""
    robot = REPO / "config" / "robot.toml" if config is None else REPO / Path(config)
    args = [sys.executable, "-m", "sim_bridge.node", "--config", str(robot),
            "--scenes", str(REPO / "config" / "scenes.toml"), "--scene", scene]
    if namespace:
        args += ["--namespace", namespace]
    return args + (extra_args or [])


class BridgeProcess:
    """``python -m sim_bridge.node`` in a subprocess, output in a log file."""

    def __init__(self, domain_id: int, namespace: str = "", scene: str = "empty",
                 extra_args: list[str] | None = None, config: str | Path | None = None) -> None:
        self.log = Path(tempfile.mkstemp(prefix=f"sim_bridge_{namespace or 'root'}_", suffix=".log")[1])
        self._logf = open(self.log, "w")
        self.proc = subprocess.Popen(bridge_argv(namespace, scene, extra_args, config), env=ros_env_for(domain_id),
                                     stdout=self._logf, stderr=subprocess.STDOUT, cwd=str(REPO))

    def output(self) -> str:
        if not self._logf.closed:
            self._logf.flush()
        return self.log.read_text(errors="replace")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 15.0) -> int:
        """Signal the bridge, wait for it, kill it if it does not exit; return its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        self._logf.close()
        return int(self.proc.returncode)


class RosClient:
    """An rclpy node in a private context on ``domain_id``, with deadline-bounded waits."""

    def __init__(self, domain_id: int, name: str = "test_client") -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.02, max(end - time.monotonic(), 0.0)))

    def wait_for(self, cond: Callable[[], Any], timeout: float, what: str = "condition") -> Any:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            v = cond()
            if v:
                return v
            self.executor.spin_once(timeout_sec=0.02)
        v = cond()
        if v:
            return v
        raise TimeoutError(f"timed out after {timeout} s waiting for {what}")

    def call(self, client: Any, request: Any, timeout: float) -> Any:
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {client.srv_name} not available within {timeout} s")
        fut = client.call_async(request)
        self.wait_for(fut.done, timeout, f"reply of {client.srv_name}")
        return fut.result()

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            if self.context.ok():
                self.context.shutdown()

