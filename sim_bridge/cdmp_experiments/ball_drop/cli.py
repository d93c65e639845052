"""Summary, plots and snapshots of the ball-drop experiment (used by launch_scripts/ball_drop.sh).

    python launch_scripts/ball_drop.py --out DIR [--skills DIR/runs/*.json] [--no-snapshots]
        [--speedup DIR/speedup.json] [--control DIR/control/runs]

Reads the skill files written by `cdmp learn` (one per run; with --control also those of the
plain-DMP control runs) and writes
- DIR/summary.json: first_success_rollouts (one per run), final_success_rate, final_cost_mean,
  exploratory_limit_violations, torso_pitch_min/max of the learned trajectories,
  exploratory_torso_pitch_min/max of every exploratory rollout, the control's
  dmp_control_rollouts_outside / dmp_control_samples_outside / dmp_control_max_excess_rad, the
  paper's numbers next to ours, and the speedup measurement when given;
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

from sim_bridge.config import repo_root

from .plots import plot_fig5, plot_fig6
from .sim import paper_swing_check, snapshots
from .summary import load_runs, summarize, table, widest_successful_run

ROOT = repo_root()


def main(argv: list[str] | None = None) -> int:
    """ball_drop.py's command line: 0 when written, 2 without skill files."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--skills", nargs="*", default=None, help="skill files (default: OUT/runs/skill_*.json)")
    ap.add_argument("--no-snapshots", action="store_true")
    ap.add_argument("--speedup", type=Path, default=None, help="JSON with wall_s_1, wall_s_n, n_bridges")
    ap.add_argument("--control", type=Path, default=None, help="directory of the plain-DMP control's skill files")
    a = ap.parse_args(argv)
    paths = a.skills if a.skills else glob.glob(str(a.out / "runs" / "skill_*.json"))
    runs = load_runs(paths)
    if not runs:
        print(f"no skill files in {a.out / 'runs'}", file=sys.stderr)
        return 2
    learn = tomllib.loads((ROOT / "config" / "learn.toml").read_text())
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
    try:
        summary["paper_swing_check"] = paper_swing_check(best, float(bd.get("settle_time", 0.5)),
                                                         int(bd.get("sample_stride", 10)), bd.get("weights", {}))
    except Exception as e:  # noqa: BLE001 - the summary is still written
        summary["paper_swing_check_error"] = repr(e)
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
