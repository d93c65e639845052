"""Learning throughput of PI² on the sim bridges against what the bridges can do (issue 15).

    python launch_scripts/bench_learning.py --cdmp BIN [--bridges 2] [--updates 6] [--rollouts 5] [--json F]

1. One learning run (`cdmp learn --task ball_drop`) over N bridges started here in their own
   namespaces on a private ROS_DOMAIN_ID (`--rollouts-only` learning bridges; `--live-bridges` for
   bridges that also run their live simulation): learning throughput = simulated seconds of every
   executed rollout (the initial policy, exploratory and evaluation rollouts) / wall seconds of the
   run.
2. The bridges' own in-process real-time factor, measured in the bridges during that run: each
   bridge times `execute_rollout` in its worker process (the same call, in-process, no ROS) and
   reports it with every rollout; RTF = simulated / mean wall seconds per rollout.
3. ``learning_throughput_ratio`` = throughput / (RTF * N), the share of the bridges' capacity the
   learning uses (the time the bridges spend simulating over N times the run's wall time); the
   last line of the output.

Also measured, for context: the same rollout in this process before and after the learning run
(median of 5 each), and the ratio against their mean (``learning_throughput_ratio_vs_standalone``).
On this 2-core VM that standalone pace moves between 3.1x and 5.6x within minutes, so a capacity
measured at another time than the run is off by up to +-30 % either way; the bridges' own timing is
taken at the same time as the learning and on the same cores. Their ratio
(``bridge_rtf_over_standalone``) shows whether the bridges simulated slower during the run than
alone (contention with the learner, DDS).

Everything started here is stopped at the end, also on failure.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.config import load_robot, load_scenes, repo_root

ROOT = repo_root()


def in_process_rtf(repeat: int = 5) -> tuple[float, float]:
    """Median real-time factor of one ball-drop rollout (2 s + settle) in this process."""
    from sim_bridge.control import minimum_jerk_points
    from sim_bridge.rollout import Simulation, execute_rollout
    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    scenes = tomllib.loads((ROOT / "config" / "scenes.toml").read_text())["ball_drop"]
    learn = tomllib.loads((ROOT / "config" / "learn.toml").read_text())["ball_drop"]
    active = list(cfg.active_joints)
    q0 = np.array([scenes["start"][j] for j in active])
    q1 = np.array([scenes["above_cup"][j] for j in active])
    tr = minimum_jerk_points(q0, q1, float(learn["duration"]), int(round(learn["duration"] / learn["dt"])) + 1)
    tr.joint_names = active
    sim = Simulation(cfg, load_scenes(str(ROOT / "config" / "scenes.toml")))
    rtf: list[float] = []
    sim_s = 0.0
    for _ in range(repeat):
        r = execute_rollout(sim, "ball_drop", tr, settle_time=float(learn["settle_time"]),
                            sample_stride=int(learn["sample_stride"]))
        rtf.append(r.sim_time / r.wall_time)
        sim_s = r.sim_time
    sim.close()
    return statistics.median(rtf), sim_s


def main(argv: list[str] | None = None) -> int:
    """bench_learning.py's command line."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cdmp", required=True)
    ap.add_argument("--bridges", type=int, default=2)
    ap.add_argument("--updates", type=int, default=6)
    ap.add_argument("--rollouts", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--live-bridges", action="store_true",
                    help="bridges with their live simulation running (the contrast: without --rollouts-only)")
    a = ap.parse_args(argv)
    from sim_bridge.testing import Processes, new_domain_id, ros_env_for

    # the standalone pace before and after the learning run, for context (the ratio itself uses the
    # bridges' own timing during the run: this machine's speed drifts 3.1x-5.6x within minutes)
    rtf_before, rollout_sim_s = in_process_rtf()
    print(f"standalone, in this process: one ball-drop rollout simulates {rollout_sim_s:.2f} s at "
          f"{rtf_before:.2f}x real time")
    domain = new_domain_id()
    env = ros_env_for(domain)
    names = [f"bl{i}" for i in range(a.bridges)]
    with tempfile.TemporaryDirectory() as tmp:
        procs = Processes(Path(tmp), env)
        try:
            for ns in names:
                bridge = [sys.executable, "-m", "sim_bridge.node", "--scene", "ball_drop", "--namespace", ns]
                procs.start(f"bridge_{ns}", bridge + ([] if a.live_bridges else ["--rollouts-only"]))
            skill, wall_total, err = run_learning(a, names, env, tmp)
        finally:
            procs.stop_all()
    if skill is None:
        print(err, file=sys.stderr)
        return 1
    rtf_after, _ = in_process_rtf()
    print(f"standalone after the learning: {rtf_after:.2f}x real time")
    return report(a, skill, wall_total, (rtf_before, rtf_after), rollout_sim_s)


def run_learning(a: argparse.Namespace, names: list[str], env: dict[str, str],
                 tmp: str) -> tuple[dict[str, Any] | None, float, str]:
    """`cdmp learn` over the bridges ``names``: (its skill, wall seconds of the command, stderr on failure)."""
    cmd = [a.cdmp, "learn", "--task", "ball_drop", "--updates", str(a.updates), "--rollouts", str(a.rollouts),
           "--seed", str(a.seed), "--bridges", ",".join(names), "--out", tmp]
    # the bridges' start-up (pybullet, the worker process, discovery) is not learning time: the
    # skill's wall_time_s counts the session from its first rollout
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    wall_total = time.perf_counter() - t0
    if p.returncode != 0:
        return None, wall_total, p.stderr[-3000:]
    return json.loads(Path(tmp, f"skill_ball_drop_seed{a.seed}.json").read_text()), wall_total, ""


def learning_summary(a: argparse.Namespace, skill: dict[str, Any], wall_total: float, rtfs: tuple[float, float],
                     rollout_sim_s: float, load_average: tuple[float, float, float]) -> dict[str, Any]:
    """The figures of one learning run (``--json``'s content): its skill file ``skill``, the wall
    seconds of the command, the standalone real-time factors before and after, the simulated
    seconds of one rollout and the machine's load average."""
    standalone = 0.5 * (rtfs[0] + rtfs[1])
    records = skill["records"] + ([skill["initial_eval"]] if skill.get("initial_eval") else [])
    n = len(records)
    wall_rollouts = sum(r["wall_time"] for r in records)
    run_wall = float(skill["wall_time_s"])  # the learning session itself (after the bridges answered)
    sim_s = n * rollout_sim_s
    throughput = sim_s / run_wall
    bridge_rtf = rollout_sim_s / (wall_rollouts / n)  # the bridges' own in-process pace, during the run
    ratio = throughput / (bridge_rtf * a.bridges)
    ratio_standalone = throughput / (standalone * a.bridges)
    return {
        "bridges": a.bridges, "live_bridges": a.live_bridges, "updates": a.updates, "rollouts_per_update": a.rollouts,
        "rollouts_executed": n, "simulated_s": sim_s, "learning_wall_s": run_wall, "command_wall_s": wall_total,
        "mean_rollout_wall_s_in_bridge": wall_rollouts / n,
        "bridge_rtf_during_learning": bridge_rtf,
        "standalone_rtf": standalone, "standalone_rtf_before_after": list(rtfs),
        "bridge_rtf_over_standalone": bridge_rtf / standalone,
        "learning_throughput_sim_s_per_s": throughput,
        "learning_throughput_ratio": ratio,
        "learning_throughput_ratio_vs_standalone": ratio_standalone,
        "load_average": load_average,
    }


def report(a: argparse.Namespace, skill: dict[str, Any], wall_total: float, rtfs: tuple[float, float],
           rollout_sim_s: float) -> int:
    """Prints the run's figures (``learning_throughput_ratio`` last) and writes ``--json``."""
    out = learning_summary(a, skill, wall_total, rtfs, rollout_sim_s, os.getloadavg())
    n, sim_s, run_wall = out["rollouts_executed"], out["simulated_s"], out["learning_wall_s"]
    bridge_rtf, standalone = out["bridge_rtf_during_learning"], out["standalone_rtf"]
    print(f"learning: {n} rollouts ({sim_s:.1f} s simulated) in {run_wall:.1f} s over {a.bridges} bridges: "
          f"{out['learning_throughput_sim_s_per_s']:.2f} simulated s per s")
    print("the bridges' own in-process pace during the run: a rollout took "
          f"{out['mean_rollout_wall_s_in_bridge']:.2f} s ({bridge_rtf:.2f}x real time); "
          f"capacity {a.bridges} x {bridge_rtf:.2f} = {a.bridges * bridge_rtf:.2f} simulated s per s")
    print(f"standalone in this process (before, after): {rtfs[0]:.2f}x, {rtfs[1]:.2f}x; the bridges ran at "
          f"{bridge_rtf / standalone:.2f} of their mean")
    print(f"learning_throughput_ratio_vs_standalone: {out['learning_throughput_ratio_vs_standalone']:.3f}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    print(f"learning_throughput_ratio: {out['learning_throughput_ratio']:.3f}")
    return 0
