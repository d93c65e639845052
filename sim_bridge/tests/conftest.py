"""Shared fixtures: one simulation per test session (loading the robot takes ~0.4 s)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim_bridge.config import RobotConfig, SceneSpec, load_robot, load_scenes

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cfg() -> RobotConfig:
    return load_robot(ROOT / "config" / "robot.toml")


@pytest.fixture(scope="session")
def scenes() -> dict[str, SceneSpec]:
    return load_scenes(ROOT / "config" / "scenes.toml")


@pytest.fixture(scope="session")
def sim(cfg: RobotConfig, scenes: dict[str, SceneSpec]):
    from sim_bridge.rollout import Simulation

    s = Simulation(cfg, scenes)
    yield s
    s.close()
