"""The ball drop executed again in pybullet (this process): snapshots of the initial and the
learned policy (Fig. 4c-d), and what the paper's torso swing would cost here."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.config import load_robot, load_scenes, repo_root

from .summary import Skill, min_jerk_via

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


def paper_swing_check(s: Skill, settle: float, stride: int, weights: dict[str, Any]) -> dict[str, Any]:
    """What the paper's Fig. 5 motion would cost here: the learned trajectory of ``s`` executed in
    pybullet as learned, and with its torso pitch replaced by a swing through the paper's extremes
    (+0.29 rad at 0.7 s, -0.25 rad at 1.4 s, back to the learned end at 2 s); the cost terms of
    Eq. 40-41 of both and whether the ball lands in the cup."""
    from sim_bridge.rollout import Simulation, execute_rollout, trajectory_from_arrays
    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    sim = Simulation(cfg, load_scenes(str(ROOT / "config" / "scenes.toml")))
    names = s["joint_names"]
    P = np.asarray(s["learned_positions"], dtype=float).reshape(-1, len(names))
    times = np.arange(len(P)) * s["learned_dt"]
    tp = names.index("torso_pitch")
    swung = P.copy()
    T = float(times[-1])
    swung[:, tp] = min_jerk_via(times, [0.0, 0.35 * T, 0.7 * T, T], [P[0, tp], 0.29, -0.25, P[-1, tp]])
    x0 = np.asarray(weights.get("x0", [0.312, 0.190, 0.790]))
    res: dict[str, Any] = {}
    for name, Q in (("learned", P), ("paper_swing", swung)):
        r = execute_rollout(sim, "ball_drop", trajectory_from_arrays(names, times, Q), settle_time=settle,
                            sample_stride=stride, release_ball=True)
        e = float(weights.get("gamma_e", 1e-3) * np.sum(r.torque_sq) * r.dt)
        j = float(weights.get("gamma_j", 1e-2) * np.sum(r.qdd_sq) * r.dt)
        d = float(weights.get("gamma_d", 1.0) * math.exp(float(np.sum((r.ee_path[-1] - x0) ** 2))))
        miss = 0.0 if r.task_success else float(weights.get("gamma_i", 100.0))
        res[name] = {"torso_pitch_min": float(Q[:, tp].min()), "torso_pitch_max": float(Q[:, tp].max()),
                     "torque_cost": e, "acceleration_cost": j, "terminal_cost": d + miss,
                     "total_cost_without_theta": e + j + d + miss, "ball_in_cup": bool(r.task_success)}
    sim.close()
    return res
