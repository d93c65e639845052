"""The ball drop executed again in pybullet (this process): snapshots of the initial and the
learned policy (Fig. 4c-d)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.config import load_robot, load_scenes, repo_root

from .summary import Skill

ROOT = repo_root()


def snapshots(s: Skill, out: Path, settle: float, stride: int) -> dict[str, Any]:
    """Execute the initial and the learned policy in pybullet and render the end of each drop."""
    from sim_bridge.rollout import Simulation, execute_rollout, trajectory_from_arrays
    from sim_bridge.snapshot import snapshot
    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    sim = Simulation(cfg, load_scenes(str(ROOT / "config" / "scenes.toml")))
    names = s["joint_names"]
    res: dict[str, Any] = {}
    for key, fname in (("initial_positions", "fig4c_before.png"), ("learned_positions", "fig4d_after.png")):
        P = np.asarray(s[key], dtype=float).reshape(-1, len(names))
        times = np.arange(len(P)) * s["learned_dt"]
        r = execute_rollout(sim, "ball_drop", trajectory_from_arrays(names, times, P), settle_time=settle,
                            sample_stride=stride, release_ball=True)
        snapshot(sim, out / fname, target=(0.31, 0.10, 0.70), distance=0.55, yaw=100.0, pitch=-40.0)
        res[fname] = {"task_success": bool(r.task_success), "ball_final": [float(v) for v in r.ball_final]}
    sim.close()
    return res
