"""Summary, plots and snapshots of the ball-drop experiment (used by launch_scripts/ball_drop.sh).

    python launch_scripts/ball_drop.py --out DIR [--skills DIR/runs/*.json] [--no-snapshots]
        [--speedup DIR/speedup.json] [--control DIR/control/runs] [--set KEY=VALUE]...
        [--start-variant DIR/start_variant/runs --start-torso-pitch P] [--variants FILE]

Reads the skill files written by `cdmp learn` (one per run; with --control also those of the
plain-DMP control runs) and writes
- DIR/summary.json: first_success_rollouts (one per run), final_success_rate, final_cost_mean,
  exploratory_limit_violations, torso_pitch_min/max of the learned trajectories,
  exploratory_torso_pitch_min/max of every exploratory rollout, the control's
  dmp_control_rollouts_outside / dmp_control_samples_outside / dmp_control_max_excess_rad, the
  paper's numbers next to ours, the speedup measurement when given, `deviations_from_paper` and
  `by_construction` (ball_drop/deviations.py; --set: the runs' `cdmp learn --set` values, so that
  they describe the settings the runs used; --variants: ball_drop_variants.sh's variants.json, whose
  rows then measure the deviations that name one), and `start_posture_variant` (the runs of
  --start-variant, with the start torso pitch held at P and the hand at x0);
- DIR/fig6_cost.png (mean and std of the cost against rollouts over the runs), DIR/fig5_torso_pitch.png
  (every exploratory torso pitch of one run, its learned one, the control's exploratory ones, the
  bounds), DIR/fig4c_before.png and DIR/fig4d_after.png (pybullet snapshots of the initial and the
  learned policy at the end of the drop), DIR/table.md.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.config import repo_root

from .deviations import by_construction, deviations_from_paper, effective_settings, start_posture_variant
from .plots import plot_fig5, plot_fig6
from .sim import snapshots
from .summary import Skill, load_runs, summarize, table, widest_successful_run

ROOT = repo_root()


def add_paper_comparison(summary: dict[str, Any], runs: list[Skill], learn: dict[str, Any], robot: dict[str, Any],
                         scene: dict[str, Any], a: argparse.Namespace) -> None:
    """The summary's `initial_policy_ball_miss_m`, `start_posture_variant`, `by_construction` and
    `deviations_from_paper` (with the rows of --variants that measure them)."""
    cup = np.asarray(scene.get("cup", {}).get("position", [0.318, 0.113, 0.670]), dtype=float)
    init = [s["initial_eval"] for s in runs if s.get("initial_eval") and "ball_final" in s["initial_eval"]]
    summary["initial_policy_ball_miss_m"] = (float(np.linalg.norm(np.asarray(init[0]["ball_final"])[:2] - cup[:2]))
                                             if init else None)
    if a.start_variant is not None:
        sv = load_runs(glob.glob(str(a.start_variant / "skill_*.json")))
        if sv:
            summary["start_posture_variant"] = start_posture_variant(sv, float(a.start_torso_pitch or 0.0), summary)
    summary["by_construction"] = by_construction(learn, robot, summary)
    devs = deviations_from_paper(learn, robot, scene, runs, summary)
    if a.variants is not None and a.variants.exists():
        rows = {r["variant"]: r for r in json.loads(a.variants.read_text())}
        # without a default row in the file, this run's own figures (compare only equal seeds)
        own = {"variant": "this run", "seeds": summary["seeds"], **{k: summary.get(k) for k in (
            "runs", "first_success_rollouts", "first_success_rollouts_median", "final_success_rate",
            "final_cost_mean", "torso_pitch_min", "torso_pitch_max")}}
        for d in devs:
            if d.get("variant") in rows:
                d["variant_result"] = {"default": rows.get("default", own), d["variant"]: rows[d["variant"]]}
    summary["deviations_from_paper"] = devs


def main(argv: list[str] | None = None) -> int:
    """ball_drop.py's command line: 0 when written, 2 without skill files."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--skills", nargs="*", default=None, help="skill files (default: OUT/runs/skill_*.json)")
    ap.add_argument("--no-snapshots", action="store_true")
    ap.add_argument("--speedup", type=Path, default=None, help="JSON with wall_s_1, wall_s_n, n_bridges")
    ap.add_argument("--control", type=Path, default=None, help="directory of the plain-DMP control's skill files")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a `cdmp learn --set` value the runs used (repeatable)")
    ap.add_argument("--start-variant", type=Path, default=None,
                    help="directory of the skill files of the start-posture variant")
    ap.add_argument("--start-torso-pitch", type=float, default=None, help="its start torso pitch [rad]")
    ap.add_argument("--variants", type=Path, default=None, help="variants.json of ball_drop_variants.sh")
    a = ap.parse_args(argv)
    paths = a.skills if a.skills else glob.glob(str(a.out / "runs" / "skill_*.json"))
    runs = load_runs(paths)
    if not runs:
        print(f"no skill files in {a.out / 'runs'}", file=sys.stderr)
        return 2
    try:
        learn = effective_settings(tomllib.loads((ROOT / "config" / "learn.toml").read_text()), a.sets)
    except ValueError as e:
        print(e, file=sys.stderr)
        return 2
    robot = tomllib.loads((ROOT / "config" / "robot.toml").read_text())
    scene = tomllib.loads((ROOT / "config" / "scenes.toml").read_text()).get("ball_drop", {})
    bd = learn.get("ball_drop", {})
    bounds = list(bd.get("torso_pitch_bounds", [-0.27, 0.32]))
    speed = None
    if a.speedup and a.speedup.exists():
        speed = json.loads(a.speedup.read_text())
    control = load_runs(glob.glob(str(a.control / "skill_*.json"))) if a.control else []
    summary = summarize(runs, bounds, speed, control)
    plot_fig6(runs, a.out / "fig6_cost.png")
    # Fig. 5: the successful run with the widest torso pitch excursion
    best = widest_successful_run(runs)
    twin = next((c for c in control if c["seed"] == best["seed"]), None)
    plot_fig5(best, bounds, a.out / "fig5_torso_pitch.png", twin)
    add_paper_comparison(summary, runs, learn, robot, scene, a)
    if not a.no_snapshots:
        try:
            summary["snapshots"] = snapshots(best, a.out, float(bd.get("settle_time", 0.5)),
                                             int(bd.get("sample_stride", 10)))
        except Exception as e:  # noqa: BLE001 - the summary is still written
            summary["snapshots_error"] = repr(e)
    (a.out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False
                                                   if all(math.isfinite(c) for s in runs for c in s["eval_costs"])
                                                   else True))
    (a.out / "table.md").write_text(table(summary))
    print(table(summary))
    return 0
