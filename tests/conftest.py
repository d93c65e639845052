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

from pathlib import Path

import pytest

from sim_bridge.testing import REPO, Processes, new_domain_id, ros_env_for, wait_for


@pytest.fixture(name="wait_for")
def _wait_for():
    return wait_for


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


@pytest.fixture
def processes(tmp_path, ros_env):
    procs = Processes(tmp_path, ros_env)
    try:
        yield procs
    finally:
        procs.stop_all()
