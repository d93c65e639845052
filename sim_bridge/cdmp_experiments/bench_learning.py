"""Learning throughput of PI² on the sim bridges against what the bridges can do (issue 15, 28).

    python launch_scripts/bench_learning.py --cdmp BIN [--bridges 2] [--updates 6] [--rollouts 5]
        [--chunks 3] [--json F]

1. One learning run (`cdmp learn --task ball_drop`) over N bridges started here in their own
   namespaces on a private ROS_DOMAIN_ID (`--rollouts-only` learning bridges; `--live-bridges` for
   bridges that also run their live simulation), in `--chunks` sessions (`--resume`): learning
   throughput = simulated seconds of every executed rollout (the initial policy, exploratory and
   evaluation rollouts) / wall seconds of the learning sessions.
2. The simulator's standalone in-process pace: the same ball-drop rollout in this process (no ROS,
   no learner, nothing else of the benchmark running), median of 3, measured before the first
   session, between the sessions and after the last, so that it is taken at the same times as the
   learning (this VM's pace moves 3.1x-5.9x within minutes).
3. ``learning_throughput_ratio`` = throughput / (standalone pace * N): the share of what N
   simulators alone could simulate that the learning achieves; contention (the learner, DDS, the
   bridges sharing the cores) counts against it. The headline and the last line of the output.
4. ``bridge_duty_cycle`` = throughput / (the bridges' own pace during the run * N): each bridge's
   worker times the same `execute_rollout` call and reports it with every rollout; the duty cycle is
   the share of the run's wall time the bridges spend simulating. Contention that slows every
   rollout cancels out of it, so it is not a throughput figure.
``bridge_rtf_over_standalone`` shows how much slower the bridges simulated during the run than alone.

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
    ap.add_argument("--chunks", type=int, default=3,
                    help="learning sessions (--resume), the standalone pace measured between them")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--discovery-range", default=os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
                    choices=["LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT"],
                    help="ROS_AUTOMATIC_DISCOVERY_RANGE of the bridges and the learner (default: the "
                         "environment's, else LOCALHOST)")
    ap.add_argument("--live-bridges", action="store_true",
                    help="bridges with their live simulation running (the contrast: without --rollouts-only)")
    a = ap.parse_args(argv)
    from sim_bridge.testing import Processes, new_domain_id, ros_env_for

    rtf0, rollout_sim_s = in_process_rtf(3)
    rtfs = [rtf0]
    print(f"standalone, in this process: one ball-drop rollout simulates {rollout_sim_s:.2f} s at "
          f"{rtf0:.2f}x real time")
    domain = new_domain_id()
    env = ros_env_for(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = a.discovery_range
    names = [f"bl{i}" for i in range(a.bridges)]
    chunks = max(1, min(a.chunks, a.updates))
    skill: dict[str, Any] | None = None
    wall_total, err = 0.0, ""
    with tempfile.TemporaryDirectory() as tmp:
        procs = Processes(Path(tmp), env)
        try:
            for ns in names:
                bridge = [sys.executable, "-m", "sim_bridge.node", "--scene", "ball_drop", "--namespace", ns]
                procs.start(f"bridge_{ns}", bridge + ([] if a.live_bridges else ["--rollouts-only"]))
            for c in range(chunks):
                upto = round(a.updates * (c + 1) / chunks)
                skill, wall, err = run_learning(a, names, env, tmp, upto, resume=c > 0)
                wall_total += wall
                if skill is None:
                    break
                rtfs.append(in_process_rtf(3)[0])  # the bridges idle meanwhile
                print(f"session {c + 1}/{chunks}: {upto} updates; standalone {rtfs[-1]:.2f}x real time")
        finally:
            procs.stop_all()
    if skill is None:
        print(err, file=sys.stderr)
        return 1
    return report(a, skill, wall_total, tuple(rtfs), rollout_sim_s)


def run_learning(a: argparse.Namespace, names: list[str], env: dict[str, str], tmp: str, updates: int,
                 resume: bool) -> tuple[dict[str, Any] | None, float, str]:
    """`cdmp learn` up to ``updates`` updates over the bridges ``names`` (``resume``: continuing the
    skill in ``tmp``): (its skill, wall seconds of the command, stderr on failure)."""
    cmd = [a.cdmp, "learn", "--task", "ball_drop", "--updates", str(updates), "--rollouts", str(a.rollouts),
           "--seed", str(a.seed), "--bridges", ",".join(names), "--out", tmp] + (["--resume"] if resume else [])
    # the bridges' start-up (pybullet, the worker process, discovery) is not learning time: the
    # skill's wall_time_s counts the sessions from their first rollout
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    wall_total = time.perf_counter() - t0
    if p.returncode != 0:
        return None, wall_total, p.stderr[-3000:]
    return json.loads(Path(tmp, f"skill_ball_drop_seed{a.seed}.json").read_text()), wall_total, ""


def learning_summary(a: argparse.Namespace, skill: dict[str, Any], wall_total: float, rtfs: tuple[float, ...],
                     rollout_sim_s: float, load_average: tuple[float, float, float]) -> dict[str, Any]:
    """The figures of one learning run (``--json``'s content): its skill file ``skill``, the wall
    seconds of the commands, the standalone real-time factors measured before, between and after
    the sessions, the simulated seconds of one rollout and the machine's load average."""
    standalone = statistics.fmean(rtfs)
    records = skill["records"] + ([skill["initial_eval"]] if skill.get("initial_eval") else [])
    n = len(records)
    wall_rollouts = sum(r["wall_time"] for r in records)
    run_wall = float(skill["wall_time_s"])  # the learning sessions themselves (after the bridges answered)
    sim_s = n * rollout_sim_s
    throughput = sim_s / run_wall
    bridge_rtf = rollout_sim_s / (wall_rollouts / n)  # the bridges' own in-process pace, during the run
    return {
        "bridges": a.bridges, "live_bridges": a.live_bridges, "updates": a.updates, "rollouts_per_update": a.rollouts,
        "rollouts_executed": n, "simulated_s": sim_s, "learning_wall_s": run_wall, "command_wall_s": wall_total,
        "mean_rollout_wall_s_in_bridge": wall_rollouts / n,
        "bridge_rtf_during_learning": bridge_rtf,
        "standalone_rtf": standalone, "standalone_rtf_samples": list(rtfs),
        "bridge_rtf_over_standalone": bridge_rtf / standalone,
        "learning_throughput_sim_s_per_s": throughput,
        "learning_throughput_ratio": throughput / (standalone * a.bridges),
        "learning_throughput_ratio_definition": "learning throughput / (the simulator's standalone in-process "
                                                "pace, measured between the sessions, x bridges)",
        "bridge_duty_cycle": throughput / (bridge_rtf * a.bridges),
        "bridge_duty_cycle_definition": "learning throughput / (the bridges' own pace during the run x bridges): "
                                        "the share of the wall time the bridges simulate",
        "load_average": load_average,
    }


def report(a: argparse.Namespace, skill: dict[str, Any], wall_total: float, rtfs: tuple[float, ...],
           rollout_sim_s: float) -> int:
    """Prints the run's figures (``learning_throughput_ratio`` last) and writes ``--json``."""
    out = learning_summary(a, skill, wall_total, rtfs, rollout_sim_s, os.getloadavg())
    n, sim_s, run_wall = out["rollouts_executed"], out["simulated_s"], out["learning_wall_s"]
    bridge_rtf, standalone = out["bridge_rtf_during_learning"], out["standalone_rtf"]
    print(f"learning: {n} rollouts ({sim_s:.1f} s simulated) in {run_wall:.1f} s over {a.bridges} bridges: "
          f"{out['learning_throughput_sim_s_per_s']:.2f} simulated s per s")
    print(f"standalone in this process ({len(rtfs)} measurements, before, between and after the sessions): "
          + ", ".join(f"{r:.2f}x" for r in rtfs)
          + f"; capacity {a.bridges} x {standalone:.2f} = {a.bridges * standalone:.2f} simulated s per s")
    print("the bridges' own pace during the run: a rollout took "
          f"{out['mean_rollout_wall_s_in_bridge']:.2f} s ({bridge_rtf:.2f}x real time, "
          f"{bridge_rtf / standalone:.2f} of standalone)")
    print(f"bridge_duty_cycle: {out['bridge_duty_cycle']:.3f}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    print(f"learning_throughput_ratio: {out['learning_throughput_ratio']:.3f}")
    return 0
