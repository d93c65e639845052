"""The skills experiment's command line, its steps and its summary.

    python -m cdmp_experiments.skills --out DIR [--domain-id N] [--strict]

Starts the sim bridge (iCub, scene "empty", pybullet DIRECT, live) and the cdmp node (a copy of
config/node.toml, `skills.dir` = DIR/skills) on a private ROS_DOMAIN_ID and, as a ROS user would:

1. teaches the designed demonstration (`design.demonstration`: 3 s, l_elbow to 5 mrad below its
   upper limit and back, l_shoulder_pitch, l_shoulder_roll) through `~/teach_skill` as "wave";
   then drives the arm through it in the simulator (a trajectory on the bridge's controller input),
   records that from /joint_states with `~/record_demonstration` and teaches the recording (empty
   points) as "wave_recorded"; `teach_rmse_rad` is the designed demonstration's imitation RMSE,
   `recorded_teach_rmse_rad` the recording's (not one of the issue's bars, `other_checks`);
2. executes "wave" through the `~/execute_skill` action (rclpy ActionClient) toward 6 joint goals
   (new goals, some near the limits; the demonstration's duration, 1.5x faster, 2x slower, others)
   and 2 Cartesian goals (left-hand points reachable by construction: forward kinematics of postures
   inside the limits in a kinematic copy), and "wave_recorded" toward one joint goal, each waited
   for to its result;
3. executes it once more and cancels it mid-motion (result CANCELED and a stopping trajectory:
   `canceled_ok`; not a counted execution);
4. checks every trajectory received on /cdmp/trajectory against the active limits (and the
   trajectory guarantees) and every /joint_states sample against the URDF limits;
5. rolls the plain DMP of the same demonstration (cdmp_py, `limits=None`) out toward the same joint
   goals from the same measured starts and counts its samples beyond the limits (the contrast).

Writes DIR/summary.json (the issue's keys, the bars, per-execution records), DIR/executions.json
(every received trajectory's points), DIR/skills_joints.png, DIR/skills_bars.png, DIR/snapshot.png
(the live scene at the goal near l_elbow's upper limit); logs in DIR/logs/. Exit code 0 when every
step took place (1: a step failed; with --strict, 2 when a bar of the issue is missed).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import time
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from sim_bridge.config import load_robot, repo_root
from sim_bridge.testing import new_domain_id, ros_env_for

from .design import (
    CANCELED,
    CARTESIAN_POSTURES,
    DEMO_JOINTS,
    JOINT_GOALS,
    LIMIT_JOINT,
    PEAK_BELOW_LIMIT_RAD,
    RECORDED_GOAL,
    SKILL,
    Demonstration,
    Execution,
    demonstration,
    goal_vector,
    plain_dmp_rollout,
    samples_outside,
)
from .plots import BARS_PNG, JOINTS_PNG, plot_bars, plot_joints
from .run import STATUS_CANCELED, Failure, Limits, Record, Rig, log

ROOT = repo_root()
ROBOT_TOML = ROOT / "config" / "robot.toml"


def node_limits() -> Limits:
    """The node's joints and limits: robot.toml's active joints with its [limits] (none: the URDF's),
    the velocity limits it plans with."""
    from ..preempt.run import robot_limits

    jl, lo, hi = robot_limits(ROBOT_TOML)
    return Limits(list(jl.joints), lo, hi, jl.urdf_lower, jl.urdf_upper, jl.v_max)


def cartesian_goals(joints: list[str], home: np.ndarray) -> list[Execution]:
    """The left hand's positions at CARTESIAN_POSTURES (home elsewhere), by forward kinematics."""
    from sim_bridge.rollout import Simulation

    sim = Simulation(load_robot(ROBOT_TOML))
    pl = sim.plant
    out = []
    try:
        for k, post in enumerate(CARTESIAN_POSTURES):
            q = home.copy()
            for j, v in post.items():
                q[joints.index(j)] = v
            p = np.asarray(pl.fk(pl.full_from_active(q))[0])
            pt = (round(float(p[0]), 4), round(float(p[1]), 4), round(float(p[2]), 4))
            out.append(Execution(f"cartesian {k + 1}: left hand to {pt} (3 s)", 3.0, point=pt))
    finally:
        pl.close()
    from ..reach.common import GOAL

    out.append(Execution(f"cartesian with the reaching board: left hand to {GOAL} (3 s)", 3.0, point=GOAL,
                         board=True))
    return out


def contrast(demo: Demonstration, r: Record, ex: Execution, joints: list[str], lim: Limits) -> tuple[int, np.ndarray]:
    """The plain DMP of ``demo`` from the execution's measured start toward its goal: (samples beyond
    the limits, positions)."""
    idx = [joints.index(j) for j in DEMO_JOINTS]
    start = np.asarray(r.start)[idx]
    goal = goal_vector(ex, demo.positions[-1])
    pos = plain_dmp_rollout(demo, start, goal, r.duration_s)
    return samples_outside(pos, lim.lower[idx], lim.upper[idx]), pos


def summarize(demo: Demonstration, teach: dict[str, Any], counted: list[Record], cancel: Record | None,
              dmp_outside: dict[str, int], rig: Rig, wall: float, error: str | None) -> dict[str, Any]:
    execs = len(counted)
    ok = sum(1 for r in counted if r.success)
    fe = [r.final_error_rad for r in counted]
    ee = [r.ee_error_m for r in counted if r.ee_error_m is not None]
    recs = counted + ([cancel] if cancel is not None else [])
    outside = sum(r.samples_outside_limits for r in recs)
    canceled_ok = bool(cancel is not None and cancel.status == STATUS_CANCELED and cancel.stop_trajectory)
    m = rig.meas
    s: dict[str, Any] = {
        "executions": execs,
        "executions_succeeded": ok,
        "teach_rmse_rad": float(teach.get("rmse_rad", math.nan)),     # the designed demonstration's
        "recorded_teach_rmse_rad": float(teach.get("recorded", {}).get("rmse_rad", math.nan)),
        "final_error_rad_max": max(fe) if fe else math.nan,
        "ee_error_m_max": max(ee) if ee else math.nan,
        "samples_outside_limits": outside,
        "measured_violations": m.violations,
        "dmp_contrast_samples_outside": sum(dmp_outside.values()),
        "canceled_ok": canceled_ok,
    }
    bars = {
        "executions >= 7": execs >= 7,
        "executions_succeeded == executions": execs > 0 and ok == execs,
        "teach_rmse_rad <= 0.01": s["teach_rmse_rad"] <= 0.01,
        "final_error_rad_max <= 0.01": bool(fe) and s["final_error_rad_max"] <= 0.01,
        "ee_error_m_max <= 0.01": len(ee) >= 2 and s["ee_error_m_max"] <= 0.01,
        "samples_outside_limits == 0": bool(recs) and outside == 0,
        "measured_violations == 0": m.samples > 0 and m.violations == 0,
        "dmp_contrast_samples_outside > 0": s["dmp_contrast_samples_outside"] > 0,
    }
    s["bars"] = bars
    # not a bar of the issue: the kinesthetic recording's imitation error (its samples are timed by
    # their arrival in the node: /joint_states delivery jitter enters it; "this_client's_view")
    s["other_checks"] = {"recorded_teach_rmse_rad <= 0.01": s["recorded_teach_rmse_rad"] <= 0.01}
    s["bars_met"] = all(bars.values()) and error is None
    s["by_construction"] = [
        f"the demonstration is designed to pass {PEAK_BELOW_LIMIT_RAD * 1e3:.0f} mrad below {LIMIT_JOINT}'s upper "
        "limit: a plain DMP scales that bump by the new goal's distance from its start, so toward goals farther "
        "than the demonstration's (0.2 rad for l_elbow) it overshoots the limit: dmp_contrast_samples_outside > 0 "
        "is what the demonstration was chosen for",
        "the Cartesian goals are forward kinematics of postures inside the limits (reachable); the node solves "
        "its own IK from the measured state",
        "the canceled execution is not counted in executions; it is reported as canceled_ok",
    ]
    s.update({
        "trajectory_violations": [f"{r.label}: {v}" for r in recs for v in r.violations],
        "trajectories_checked": sum(len(r.trajectories) for r in recs),
        "trajectory_points_checked": sum(len(t["times"]) for r in recs for t in r.trajectories),
        # the node's final_error_rad is measured when the arrival is declared (within the tolerance after
        # the reference's end); this one at rest afterwards, from the reference's last point
        "settled_error_rad_max": max((r.settled_error_rad for r in counted if r.settled_error_rad is not None),
                                     default=math.nan),
        "measured_samples": m.samples,
        "measured_worst_outside_rad": m.worst_outside_rad,
        "measured_closest_to_a_limit_rad": m.closest_to_limit_rad,
        "measured_closest_joint": m.closest_joint,
        "dmp_contrast_per_execution": dmp_outside,
        "teach": teach,
        "demonstration": {"joints": demo.joints, "duration_s": float(demo.times[-1]), "samples": len(demo.times),
                          f"{LIMIT_JOINT}_peak_rad": float(demo.positions[:, 0].max()),
                          f"{LIMIT_JOINT}_upper_limit_rad": float(rig.lim.upper[rig.lim.joints.index(LIMIT_JOINT)])},
        "per_execution": [r.brief() for r in counted],
        "canceled": cancel.brief() if cancel is not None else None,
        "processes_alive_at_end": rig.alive(),
        "ros_domain_id": rig.domain,
        "plots": [JOINTS_PNG, BARS_PNG, *[Path(r.snapshot).name for r in counted if r.snapshot]],
        "wall_time_s": round(wall, 1),
        "error": error,
    })
    return s


def run(out: Path, domain: int) -> dict[str, Any]:
    """Every step; the summary is written also when a step failed (what took place)."""
    wall0 = time.monotonic()
    lim = node_limits()
    cfg = load_robot(ROBOT_TOML)
    home = np.array([cfg.home_of(j) for j in lim.joints])
    demo = demonstration(float(lim.upper[lim.joints.index(LIMIT_JOINT)]))
    cbin = os.environ.get("CDMP_BIN", str(ROOT / "target" / "release" / "cdmp"))
    rig = Rig(out, domain, ros_env_for(domain), cbin, lim)
    teach: dict[str, Any] = {}
    counted: list[Record] = []
    cancel: Record | None = None
    error: str | None = None
    dmp_outside: dict[str, int] = {}
    dmp_pos: dict[str, np.ndarray] = {}
    try:
        executions = JOINT_GOALS + cartesian_goals(lim.joints, home) + [RECORDED_GOAL]
        rig.start()
        rep = rig.teach(demo)
        teach = {"success": bool(rep.success), "message": str(rep.message), "rmse_rad": float(rep.rmse_rad),
                 "skill_file": str(rep.skill_file)}
        log(f"taught '{demo.joints}' ({len(demo.times)} samples, {demo.times[-1]:.1f} s): success {rep.success}, "
            f"rmse_rad {rep.rmse_rad:.5f}, {rep.skill_file}; {rep.message!r}")
        if not rep.success:
            raise Failure(f"teach_skill refused the demonstration: {rep.message}")
        teach["recorded"] = rig.drive_and_record(demo)
        duration = float(demo.times[-1])
        for ex in executions:
            r = rig.execute(ex, duration)
            counted.append(r)
            if not ex.cartesian and ex.skill == SKILL:
                n, pos = contrast(demo, r, ex, lim.joints, lim)
                dmp_outside[ex.label], dmp_pos[ex.label] = n, pos
                log(f"  plain DMP toward the same goal from the same start: {n} of {len(pos)} samples outside "
                    f"the limits ({LIMIT_JOINT} {pos[:, 0].min():.3f}..{pos[:, 0].max():.3f} rad)")
        cancel = rig.execute(CANCELED, duration)
        log(f"canceled execution: status {cancel.status} (5 = CANCELED), stopping trajectory "
            f"{'received' if cancel.stop_trajectory else 'NOT received'}")
    except Failure as e:
        error = str(e)
        log(f"FAILED: {e}")
    except AssertionError as e:   # sim_bridge.testing.WaitTimeout: a wait's deadline passed
        error = str(e)
        log(f"FAILED: {e}")
    finally:
        alive = rig.alive()
        rig.close()
        log(f"stopped the bridge and the node (alive before the stop: {alive})")
    recs = counted + ([cancel] if cancel is not None else [])
    s = summarize(demo, teach, counted, cancel, dmp_outside, rig, time.monotonic() - wall0, error)
    s["processes_alive_at_end"] = alive
    (out / "summary.json").write_text(json.dumps(s, indent=1) + "\n")
    (out / "executions.json").write_text(json.dumps([r.__dict__ for r in recs]) + "\n")
    if recs:
        plot_joints(out / JOINTS_PNG, demo, [r.__dict__ for r in recs], lim.joints, lim.lower, lim.upper, dmp_pos)
        plot_bars(out / BARS_PNG, [r.__dict__ for r in counted])
    return s


def main(argv: list[str] | None = None) -> int:
    """The command line: 0 when every step took place, 1 when one failed, 2 (--strict) when a bar is missed."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a private one)")
    ap.add_argument("--strict", action="store_true", help="exit code 2 when a bar of the issue is missed")
    a = ap.parse_args(argv)
    domain = a.domain_id if a.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID") or new_domain_id())
    out = a.out.resolve()
    out.mkdir(parents=True, exist_ok=True)

    def on_term(signum: int, _frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, on_term)
    s = run(out, domain)
    for k in ("executions", "executions_succeeded", "teach_rmse_rad", "recorded_teach_rmse_rad",
              "final_error_rad_max", "ee_error_m_max",
              "samples_outside_limits", "measured_violations", "dmp_contrast_samples_outside", "canceled_ok"):
        log(f"{k}: {s[k]}")
    log(f"bars {'met' if s['bars_met'] else 'NOT met'}: " + json.dumps(s["bars"]))
    log("other checks: " + json.dumps(s["other_checks"]))
    log(f"wrote {out / 'summary.json'}, {out / JOINTS_PNG}, {out / BARS_PNG} ({s['wall_time_s']} s)")
    if s.get("error"):
        return 1
    return 2 if a.strict and not s["bars_met"] else 0
