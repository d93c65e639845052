"""The ball-drop summary from the skill files of `cdmp learn` (plain data: no ROS, no pybullet):
per-run and overall figures, the plain-DMP control's limit statistics, the table of table.md.
Tested in sim_bridge/tests/test_experiments_ball_drop.py."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

# a skill file of `cdmp learn` (json), with "_path" added by load_runs
Skill = dict[str, Any]

PAPER: dict[str, Any] = {"first_success_rollouts": 12, "torso_pitch_min": -0.25, "torso_pitch_max": 0.29,
                         "torso_pitch_bounds": [-0.27, 0.32], "runs": 10, "rollouts_per_update": 5}


def load_runs(paths: list[str]) -> list[Skill]:
    """The skill files ``paths``, sorted by seed."""
    runs = []
    for p in sorted(paths):
        with open(p) as f:
            s = json.load(f)
        s["_path"] = p
        runs.append(s)
    return sorted(runs, key=lambda s: s["seed"])


def torso_pitch(s: Skill, key: str = "learned_positions") -> np.ndarray:
    """The torso pitch of the positions ``key`` (learned by default) of a skill."""
    n = len(s["joint_names"])
    P = np.asarray(s[key], dtype=float).reshape(-1, n)
    return P[:, s["joint_names"].index("torso_pitch")]


def widest_successful_run(runs: list[Skill]) -> Skill:
    """The run of Fig. 5: the successful one (its last evaluation a success) with the widest torso
    pitch excursion; the widest of all when none succeeded."""
    ok = [s for s in runs if s["eval_success"] and s["eval_success"][-1]] or runs
    return max(ok, key=lambda s: float(np.ptp(torso_pitch(s))))


def record_torso_pitch(s: Skill, r: dict[str, Any]) -> np.ndarray:
    """Torso pitch of a rollout record's sent trajectory (empty for records without positions)."""
    n = len(s["joint_names"])
    P = np.asarray(r.get("positions", []), dtype=float)
    if P.size == 0:
        return P
    return P.reshape(-1, n)[:, s["joint_names"].index("torso_pitch")]


def exploratory_range(runs: list[Skill]) -> tuple[float | None, float | None]:
    """(min, max) torso pitch over every exploratory rollout of ``runs`` (None without one)."""
    vals = [t for s in runs for r in s["records"] if r["exploratory"]
            for t in [record_torso_pitch(s, r)] if t.size]
    if not vals:
        return None, None
    return float(min(v.min() for v in vals)), float(max(v.max() for v in vals))


def control_stats(runs: list[Skill]) -> dict[str, Any]:
    """Limit statistics of the plain-DMP control runs (task limits: the torso pitch bound and the
    URDF's): rollouts and samples of the sent trajectories outside, the largest excess sent and
    measured."""
    expl = [r for s in runs for r in s["records"] if r["exploratory"]]
    firsts = [s.get("first_success_rollout") for s in runs]
    found = [f for f in firsts if f is not None]
    lo, hi = exploratory_range(runs)
    final_ok = [bool(s["eval_success"][-1]) if s["eval_success"] else False for s in runs]
    return {
        "dmp_control_runs": len(runs),
        "dmp_control_rollouts": len(expl),
        "dmp_control_rollouts_outside": sum(int(r["sent_limit_violations"]) > 0 for r in expl),
        "dmp_control_samples_outside": sum(int(r["sent_limit_violations"]) for r in expl),
        "dmp_control_max_excess_rad": max((float(r.get("sent_max_excess_rad", 0.0)) for r in expl), default=0.0),
        "dmp_control_measured_samples_outside": sum(int(r.get("measured_limit_violations", 0)) for r in expl),
        "dmp_control_measured_max_excess_rad":
            max((float(r.get("measured_max_excess_rad", 0.0)) for r in expl), default=0.0),
        "dmp_control_exploratory_torso_pitch_min": lo,
        "dmp_control_exploratory_torso_pitch_max": hi,
        "dmp_control_first_success_rollouts": firsts,
        "dmp_control_first_success_rollouts_median": float(np.median(found)) if found else None,
        "dmp_control_final_success_rate": float(np.mean(final_ok)) if runs else 0.0,
    }


def summarize(runs: list[Skill], bounds: list[float], speedup: dict[str, Any] | None,
              control: list[Skill] | None = None) -> dict[str, Any]:
    """summary.json's figures of the CDMP runs ``runs`` (and of the plain-DMP ``control`` runs)."""
    firsts = [s.get("first_success_rollout") for s in runs]
    final_ok = [bool(s["eval_success"][-1]) if s["eval_success"] else False for s in runs]
    final_cost = [float(s["eval_costs"][-1]) for s in runs if s["eval_costs"]]
    expl = [r for s in runs for r in s["records"] if r["exploratory"]]
    sent_viol = sum(int(r["sent_limit_violations"]) for r in expl)
    bridge_viol = sum(int(r["bridge_limit_violations"]) for r in expl)
    measured_viol = sum(int(r.get("measured_limit_violations", 0)) for r in expl)
    e_lo, e_hi = exploratory_range(runs)
    all_bridge_viol = sum(int(r["bridge_limit_violations"]) for s in runs for r in s["records"])
    tp = [torso_pitch(s) for s in runs]
    k = runs[0]["rollouts_per_update"] if runs else 0
    last_update = [np.mean(s["rollout_success"][-k:]) for s in runs if s["rollout_success"]]
    found = [f for f in firsts if f is not None]
    init_miss = [s["initial_eval"] for s in runs if s.get("initial_eval")]
    out = {
        "runs": len(runs),
        "updates": runs[0]["updates_done"] if runs else 0,
        "rollouts_per_update": k,
        "seeds": [s["seed"] for s in runs],
        "first_success_rollouts": firsts,
        "first_success_rollouts_mean": float(np.mean(found)) if found else None,
        "first_success_rollouts_median": float(np.median(found)) if found else None,
        "runs_without_success": sum(f is None for f in firsts),
        "final_success_rate": float(np.mean(final_ok)) if runs else 0.0,
        "final_success": final_ok,
        "final_update_rollout_success_rate": float(np.mean(last_update)) if last_update else 0.0,
        "final_cost_mean": float(np.mean(final_cost)) if final_cost else None,
        "final_cost_std": float(np.std(final_cost)) if final_cost else None,
        "start_torso_pitch": float(runs[0]["start"][runs[0]["joint_names"].index("torso_pitch")])
        if runs and "start" in runs[0] else None,
        "initial_policy_success": [bool(r["success"]) for r in init_miss],
        "initial_policy_cost_mean": float(np.mean([r["cost"] for r in init_miss])) if init_miss else None,
        "exploratory_rollouts": len(expl),
        "exploratory_limit_violations": sent_viol + bridge_viol + measured_viol,
        "exploratory_limit_violations_sent": sent_viol,
        "exploratory_limit_violations_measured": bridge_viol,
        "exploratory_limit_violations_measured_task_limits": measured_viol,
        "exploratory_max_excess_measured_rad":
            max((float(r.get("measured_max_excess_rad", 0.0)) for r in expl), default=0.0),
        "exploratory_torso_pitch_min": e_lo,
        "exploratory_torso_pitch_max": e_hi,
        "exploratory_torso_pitch_closest_to_bound_rad":
            None if e_lo is None or e_hi is None else float(min(e_lo - bounds[0], bounds[1] - e_hi)),
        "all_rollouts_limit_violations_measured": all_bridge_viol,
        "torso_pitch_bounds": bounds,
        "torso_pitch_min": float(min(t.min() for t in tp)) if tp else None,
        "torso_pitch_max": float(max(t.max() for t in tp)) if tp else None,
        "torso_pitch_min_per_run": [float(t.min()) for t in tp],
        "torso_pitch_max_per_run": [float(t.max()) for t in tp],
        "wall_time_s_per_run": [float(s["wall_time_s"]) for s in runs],
        "rollout_wall_time_s_mean": float(np.mean([r["wall_time"] for s in runs for r in s["records"]]))
        if runs else None,
        "skill_files": [s["_path"] for s in runs],
    }
    for key, v in PAPER.items():
        out[f"paper_{key}"] = v
    if control:
        out.update(control_stats(control))
    if speedup:
        out["speedup"] = speedup
    return out


def fmt(v: float | None) -> str:
    """A figure of the table: 3 decimals, '-' for None."""
    return "-" if v is None else f"{v:.3f}"


def _fmt_any(x: Any) -> str:
    """A contrast value: floats with 3 decimals."""
    return fmt(x) if isinstance(x, float) else str(x)


def _cell(x: Any) -> str:
    """A markdown table cell: ``|`` escaped."""
    return str(x).replace("|", "\\|")


def table(summary: dict[str, Any]) -> str:
    """table.md: the paper's figures next to ours; the numbers the set-up fixes (summary's
    `by_construction`) are marked with a dagger and explained below the table."""
    f = summary["first_success_rollouts"]
    rows: list[tuple[str, str, str, str | None]] = [
        ("first successful rollout (per run)", "about 12", ", ".join("-" if v is None else str(v) for v in f),
         None),
        ("first successful rollout, median / mean", "about 12",
         f"{summary['first_success_rollouts_median']} / {summary['first_success_rollouts_mean']}",
         "first_success_rollouts_mean"),
        ("learned policy drops the ball in the cup", "yes (Fig. 4d)",
         f"{summary['final_success_rate'] * 100:.0f} % of runs", None),
        ("initial policy drops the ball in the cup", "no (Fig. 4c)",
         f"{sum(summary['initial_policy_success'])} of {len(summary['initial_policy_success'])} runs",
         "initial_policy_success"),
        ("final cost (noise-free), mean +- std", "(Fig. 6)",
         f"{summary['final_cost_mean']:.2f} +- {summary['final_cost_std']:.2f}"
         if summary["final_cost_mean"] is not None else "-", None),
        ("CDMP exploratory samples outside the limits (sent + measured)", "0 (bounded)",
         f"{summary['exploratory_limit_violations']} in {summary['exploratory_rollouts']} rollouts",
         "exploratory_limit_violations"),
        ("torso pitch min / max of the learned trajectories [rad]", "-0.25 / 0.29",
         f"{summary['torso_pitch_min']:.3f} / {summary['torso_pitch_max']:.3f}", None),
        ("torso pitch min / max of the exploratory rollouts [rad]", "-",
         f"{fmt(summary.get('exploratory_torso_pitch_min'))} / {fmt(summary.get('exploratory_torso_pitch_max'))}",
         "exploratory_torso_pitch_min"),
        ("torso pitch bounds [rad]", "[-0.27, 0.32]", str(summary["torso_pitch_bounds"]), None),
        ("runs x updates x rollouts", "10 x ? x 5",
         f"{summary['runs']} x {summary['updates']} x {summary['rollouts_per_update']}", None),
    ]
    if "dmp_control_rollouts" in summary:
        rows += [
            ("plain-DMP control: exploratory rollouts outside the limits", "(DMPs cannot bound)",
             f"{summary['dmp_control_rollouts_outside']} of {summary['dmp_control_rollouts']}", None),
            ("plain-DMP control: samples outside, largest excess [rad]", "-",
             f"{summary['dmp_control_samples_outside']}, {summary['dmp_control_max_excess_rad']:.3f}"
             f" (measured: {summary['dmp_control_measured_samples_outside']},"
             f" {summary['dmp_control_measured_max_excess_rad']:.3f})", None),
            ("plain-DMP control: exploratory torso pitch min / max [rad]", "-",
             f"{fmt(summary['dmp_control_exploratory_torso_pitch_min'])} /"
             f" {fmt(summary['dmp_control_exploratory_torso_pitch_max'])}", None),
        ]
    sv = summary.get("start_posture_variant")
    if sv:
        rows.append((f"start torso pitch held at {sv['start_torso_pitch']:+.2f} (hand at x0), {sv['runs']} runs: "
                     "learned / exploratory torso pitch [rad]", "-0.25 .. 0.29 / -",
                     f"{fmt(sv['torso_pitch_min'])} .. {fmt(sv['torso_pitch_max'])} / "
                     f"{fmt(sv['exploratory_torso_pitch_min'])} .. {fmt(sv['exploratory_torso_pitch_max'])}"
                     f" (in the cup: {round(sv['final_success_rate'] * sv['runs'])} of {sv['runs']})", None))
    if "speedup" in summary:
        sp = summary["speedup"]
        rows.append(("one learning run, 1 bridge vs 2 bridges", "-",
                     f"{sp['wall_s_1']:.1f} s vs {sp['wall_s_n']:.1f} s: x{sp['speedup']:.2f}", None))
    marked = {b["key"]: b for b in summary.get("by_construction", [])}
    lines = ["# Ball drop with PI² (paper Sec. IV-C, Fig. 4c-d, 5, 6)", "",
             "| quantity | paper | ours |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c}{' †' if k in marked else ''} |" for a, b, c, k in rows]
    notes = [f"- † `{k}`: set by {b['set_by']}; {b['reason']}. Contrast: `{b['contrast']['key']}` = "
             f"{_fmt_any(b['contrast']['value'])}." for k, b in marked.items() if any(k == r[3] for r in rows)]
    if notes:
        lines += ["", "† set by the set-up, not measured by the learning:", *notes]
    devs = summary.get("deviations_from_paper", [])
    if devs:
        lines += ["", "## Deviations from the paper (summary.json `deviations_from_paper`)", "",
                  "| what | paper | ours | why | effect |", "|---|---|---|---|---|"]
        lines += ["| " + " | ".join(_cell(d[k]) for k in ("what", "paper", "ours", "why", "effect")) + " |"
                  for d in devs]
    return "\n".join(lines) + "\n"
