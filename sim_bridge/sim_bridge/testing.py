"""Helpers for end-to-end tests over real DDS: a bridge subprocess on a private domain id and an
rclpy client in its own context. Every wait has a deadline; every process is stopped on teardown."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from .config import repo_root


def private_domain_id(offset: int = 0) -> int:
    """A ROS_DOMAIN_ID in 100..199 derived from the pid (distinct per test module via ``offset``)."""
    return 100 + (os.getpid() + offset) % 100


class BridgeProcess:
    """``python -m sim_bridge.node`` in a subprocess, output in a log file."""

    def __init__(self, domain_id: int, namespace: str = "", scene: str = "empty",
                 extra_args: list[str] | None = None) -> None:
        root = repo_root()
        self.log = Path(tempfile.mkstemp(prefix=f"sim_bridge_{namespace or 'root'}_", suffix=".log")[1])
        env = os.environ.copy()
        env["ROS_DOMAIN_ID"] = str(domain_id)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env["PYTHONUNBUFFERED"] = "1"
        args = [sys.executable, "-m", "sim_bridge.node", "--config", str(root / "config" / "robot.toml"),
                "--scenes", str(root / "config" / "scenes.toml"), "--scene", scene]
        if namespace:
            args += ["--namespace", namespace]
        self._logf = open(self.log, "w")
        self.proc = subprocess.Popen(args + (extra_args or []), env=env, stdout=self._logf,
                                     stderr=subprocess.STDOUT, cwd=str(root))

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

