"""Preemption in the simulator (issue 25, item 7): does the robot get a feasible motion when goals,
limits and a cancel interrupt it while it moves?

    python launch_scripts/preempt.py --out DIR [--goals N] [--seed S] [--cpu-load N] [--no-contrast]

(after `source launch_scripts/env.sh`; `launch_scripts/preempt.sh --out DIR` does both). Each run
starts the sim bridge (pybullet DIRECT, live, with `--reference-log`: the reference its controller
follows at every 1 kHz physics step) and the cdmp node on a private ROS_DOMAIN_ID, sends the same
seeded sequence of N joint goals (all 7 joints, inside the active limits, 0.3-1.2 s apart, so that
nearly every one preempts a moving arm), one `/cdmp/limits` change 0.3 s after goal N/3 (two joints
narrowed around the motion in progress, inside the URDF limits, containing the measured state;
later goals inside them) and one `/cdmp/cancel` (std_msgs/Empty) 0.3 s after goal 2N/3, waits for
the arm to come to rest and stops both. Runs: plan mode, online mode, and the contrast: plan mode
with `[plan] start_velocity = "rest"` (every plan starts at rest; skipped and reported when the node
does not accept the key).

From the reference logs: DIR/summary.json (per mode, overall and for the contrast: `preemptions`,
`splices`, `reference_max_velocity_ratio`, `reference_max_acceleration_ratio`,
`reference_velocity_jumps`, `measured_violations`, `reference_max_jerk`, ..., and the issue's bars),
DIR/preempt_velocity.png (one joint's reference velocity across several preemptions, CDMP against
the contrast, and the online run) and DIR/<run>/ (reference.npz, run.json, node.toml); process logs
in DIR/logs/. Exit code 0 when every run took place (1 otherwise; with --strict, 2 when a bar is
missed).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from sim_bridge.testing import Processes, new_domain_id, ros_env_for

from .metrics import run_metrics
from .plots import VelocityTrace, busiest_joint, plot_velocity, trace
from .published import published_summary
from .run import (
    CANCEL_TOPIC,
    ROOT,
    START_VELOCITY_KEY,
    Experiment,
    Failure,
    Measured,
    RunRecord,
    RunSpec,
    Unsupported,
    log,
    node_toml_has,
    nodes_on,
    pick_domain,
    robot_limits,
)
from .schedule import GAP_S, make_schedule
from .summary import summarize

PLOT = "preempt_velocity.png"


@dataclass
class Options:
    goals: int = 56
    seed: int = 1
    cpu_load: int = 0
    contrast: bool = True
    modes: tuple[str, ...] = ("plan", "online")
    gap_s: tuple[float, float] = GAP_S


def specs(opts: Options) -> tuple[list[RunSpec], str | None]:
    """The runs (CDMP runs first) and the contrast's tag. The CDMP runs set start_velocity = "auto"
    when config/node.toml has the key, else they run with the node's default."""
    auto = "auto" if node_toml_has(START_VELOCITY_KEY) else None
    runs = [RunSpec(m, m, auto, f"CDMP, {m} mode") for m in opts.modes]
    contrast = None
    if opts.contrast and "plan" in opts.modes:
        contrast = "plan_rest"
        runs.append(RunSpec(contrast, "plan", "rest", "plans start at rest (contrast)"))
    return runs, contrast


def figure(out: Path, records: dict[str, RunRecord], contrast: str | None, a_max: list[float],
           joints: list[str], at: list[float]) -> str | None:
    """The velocity figure from the logs; the window spans goals 1..8 of the schedule."""
    if "plan" not in records:
        return None
    window = (max(at[1] - 0.3, 0.0), at[min(8, len(at) - 1)] + 0.6)
    logs = {t: r.load() for t, r in records.items()}
    j = busiest_joint(logs["plan"], window)
    plan: list[VelocityTrace] = [trace(logs["plan"], j, window, records["plan"].label, a_max[j])]
    if contrast is not None and contrast in logs:
        plan.append(trace(logs[contrast], j, window, records[contrast].label, a_max[j], arrivals=False))
    online = trace(logs["online"], j, window, records["online"].label, a_max[j], arrivals=False) \
        if "online" in logs else None
    plot_velocity(out / PLOT, joints[j], a_max[j], plan, online)
    return joints[j]


def run(out: Path, domain: int, opts: Options) -> dict[str, Any]:
    """Every run, then the summary (also written when a run failed: what took place)."""
    from std_msgs.msg import Empty

    from sim_bridge.client import CdmpClient

    from ..reach.rig import CpuLoad

    wall0 = time.monotonic()
    limits, active_lo, active_hi = robot_limits()
    sch = make_schedule(opts.goals, len(limits.joints), opts.seed, opts.gap_s)
    runs, contrast = specs(opts)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    procs = Processes(out / "logs", ros_env_for(domain))
    meas = Measured(limits.joints)
    cancel_pub: list[Any] = []

    def setup(node: Any) -> None:
        meas.subscribe(node)
        cancel_pub.append(node.create_publisher(Empty, CANCEL_TOPIC, 10))

    cdmp_bin = os.environ.get("CDMP_BIN", str(ROOT / "target" / "release" / "cdmp"))
    records: dict[str, RunRecord] = {}
    skipped: dict[str, str] = {}
    error: str | None = None
    log(f"ROS_DOMAIN_ID={domain}; {len(runs)} runs x {len(sch)} goals (seed {opts.seed}), "
        f"{opts.cpu_load} CPU-bound processes alongside; out {out}")
    client = CdmpClient(domain_id=domain, name="preempt", setup=setup)
    try:
        with CpuLoad(opts.cpu_load):
            ex = Experiment(out, sch, limits, active_lo, active_hi, cdmp_bin, procs, client, meas, cancel_pub[0])
            for spec in runs:
                try:
                    records[spec.tag] = ex.run(spec)
                except Unsupported as e:
                    skipped[spec.tag] = str(e)
                    log(f"{spec.tag}: skipped: {e}")
    except Failure as e:
        error = str(e)
        log(f"FAILED: {e}")
    finally:
        client.close()
        procs.stop_all()
    figures: dict[str, dict[str, Any]] = {}
    for tag, rec in records.items():
        f = run_metrics(rec.load(), limits, rec.mode, rec.accepted_goal_ns())
        if rec.trajectories:
            with np.load(rec.trajectories) as z:
                f["published"] = published_summary(z["n"], z["stamp_ns"], z["t"], z["positions"], z["velocities"],
                                                   z["accelerations"], limits.v_max, limits.a_max)
        f.update(foreign_nodes=rec.foreign_nodes, node_binary=rec.node_binary)
        f.update(goals_sent=len(rec.goals), goals_accepted=sum(1 for g in rec.goals if g.get("accepted")),
                 came_to_rest=rec.came_to_rest, start_velocity=rec.start_velocity or "node default",
                 wall_s=round(rec.wall_s, 1))
        figures[tag] = f
        log(f"{tag}: {f['preemptions']} preemptions ({f['goal_preemptions']} goals sent while moving), "
            f"{f['splices']} splices, v/v_max {f['reference_max_velocity_ratio']:.3f}, "
            f"a/a_max {f['reference_max_acceleration_ratio']:.2f}, {f['reference_velocity_jumps']} velocity jumps, "
            f"{f['measured_violations']} measured samples outside the URDF limits, "
            f"max jerk {f['reference_max_jerk']:.3g} rad/s^3")
        if "published" in f:
            p = f["published"]
            log(f"{tag}: as published: points |a|/a_max up to {p.get('points_max_acceleration_ratio')}, velocity "
                f"steps between points up to {p.get('points_max_velocity_step_ratio')} x a_max dt; interpolated "
                f"|a|/a_max up to {p.get('interpolated_max_acceleration_ratio')} "
                f"({p.get('interpolated_trajectories_over')} trajectories over), points' position mismatch up to "
                f"{p.get('points_max_position_mismatch_rad')} rad; handovers: |dv| up to "
                f"{p.get('handover_max_velocity_difference')}, |dp| up to "
                f"{p.get('handover_max_position_difference_rad')}")
    joint = figure(out, records, contrast, limits.a_max.tolist(), limits.joints, sch.at.tolist()) \
        if figures else None
    events = {t: {"limits_change": r.limits_change, "cancel": r.cancel} for t, r in records.items()}
    settings = {"goals_per_run": len(sch), "goal_gap_s": list(opts.gap_s), "seed": opts.seed,
                "cpu_load_processes": opts.cpu_load,
                "ros_domain_id": domain, "plot": PLOT if joint else None, "plot_joint": joint,
                "wall_time_s": round(time.monotonic() - wall0, 1), "error": error,
                "cancel_topic_subscribed": any(r.cancel.get("node_subscribed") for r in records.values()),
                "cancel_acknowledged": any(r.cancel.get("status") for r in records.values())}
    cdmp_tags = [s.tag for s in runs if s.tag != contrast]
    s = summarize(figures, cdmp_tags, contrast, skipped, events, limits, settings)
    (out / "summary.json").write_text(json.dumps(s, indent=2) + "\n")
    return s


def main(argv: list[str] | None = None) -> int:
    """preempt.py's command line."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--goals", type=int, default=56,
                    help="joint goals per run (default 56: >= 50 preempt a moving arm after the first, the limit "
                         "change and the cancel)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the goal sequence (the same in every run)")
    ap.add_argument("--cpu-load", type=int, default=0, metavar="N", help="N CPU-bound processes alongside")
    ap.add_argument("--no-contrast", action="store_true", help="skip the plan-mode run with plans started at rest")
    ap.add_argument("--modes", default="plan,online", help="comma-separated: plan, online (default both)")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS_DOMAIN_ID (default: a private one on which no other process has nodes)")
    ap.add_argument("--strict", action="store_true", help="exit code 2 when a bar of the issue is missed")
    ap.add_argument("--gap", default=f"{GAP_S[0]},{GAP_S[1]}", metavar="MIN,MAX",
                    help="seconds between two goals, drawn uniformly (default %(default)s; a soak: --gap 1.5,1.5 "
                         "--goals 400 --modes online --no-contrast, 10 minutes)")
    a = ap.parse_args(argv)
    try:
        lo_gap, hi_gap = (float(x) for x in a.gap.split(","))
    except ValueError:
        ap.error(f"--gap {a.gap!r}: two numbers MIN,MAX")
    if not (0.05 <= lo_gap <= hi_gap < 60.0):
        ap.error(f"--gap {a.gap!r}: needs 0.05 <= MIN <= MAX < 60")
    modes = tuple(m for m in a.modes.split(",") if m)
    if not modes or any(m not in ("plan", "online") for m in modes):
        ap.error(f"--modes {a.modes!r}: plan and/or online")
    if a.domain_id is not None:
        domain = a.domain_id
        busy = nodes_on(domain)
        if busy:
            log(f"WARNING: ROS_DOMAIN_ID={domain} already has nodes of another process: {busy[:6]}")
    else:
        domain = pick_domain(new_domain_id())
    out = a.out.resolve()
    out.mkdir(parents=True, exist_ok=True)

    def on_term(signum: int, _frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, on_term)
    s = run(out, domain, Options(a.goals, a.seed, a.cpu_load, not a.no_contrast, modes, (lo_gap, hi_gap)))
    for k in ("preemptions", "goal_preemptions", "splices", "reference_max_velocity_ratio",
              "reference_max_acceleration_ratio", "reference_velocity_jumps", "measured_violations",
              "reference_max_jerk"):
        log(f"overall {k}: {s.get(k)}")
    c = s.get("contrast_start_at_rest", {})
    if "skipped" in c:
        log(f"contrast: skipped: {c['skipped']}")
    elif c:
        log(f"contrast (plans start at rest): {c['reference_velocity_jumps']} velocity jumps, "
            f"a/a_max {c['reference_max_acceleration_ratio']:.2f}")
    log(f"bars {'met' if s['bars_met'] else 'NOT met'}: " + json.dumps(s["bars"]))
    log(f"wrote {out / 'summary.json'} ({s['wall_time_s']} s)")
    if s.get("error"):
        return 1
    return 2 if a.strict and not s["bars_met"] else 0
