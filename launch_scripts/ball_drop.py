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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PAPER = {"first_success_rollouts": 12, "torso_pitch_min": -0.25, "torso_pitch_max": 0.29,
         "torso_pitch_bounds": [-0.27, 0.32], "runs": 10, "rollouts_per_update": 5}


def load_runs(paths: list[str]) -> list[dict]:
    runs = []
    for p in sorted(paths):
        with open(p) as f:
            s = json.load(f)
        s["_path"] = p
        runs.append(s)
    return sorted(runs, key=lambda s: s["seed"])


def torso_pitch(s: dict, key: str = "learned_positions") -> np.ndarray:
    n = len(s["joint_names"])
    P = np.asarray(s[key], dtype=float).reshape(-1, n)
    return P[:, s["joint_names"].index("torso_pitch")]


def record_torso_pitch(s: dict, r: dict) -> np.ndarray:
    """Torso pitch of a rollout record's sent trajectory (empty for records without positions)."""
    n = len(s["joint_names"])
    P = np.asarray(r.get("positions", []), dtype=float)
    if P.size == 0:
        return P
    return P.reshape(-1, n)[:, s["joint_names"].index("torso_pitch")]


def exploratory_range(runs: list[dict]) -> tuple[float | None, float | None]:
    vals = [t for s in runs for r in s["records"] if r["exploratory"]
            for t in [record_torso_pitch(s, r)] if t.size]
    if not vals:
        return None, None
    return float(min(v.min() for v in vals)), float(max(v.max() for v in vals))


def control_stats(runs: list[dict]) -> dict:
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


def summarize(runs: list[dict], bounds: list[float], speedup: dict | None,
              control: list[dict] | None = None) -> dict:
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
            None if e_lo is None else float(min(e_lo - bounds[0], bounds[1] - e_hi)),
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


def plot_fig6(runs: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = min(len(s["rollout_costs"]) for s in runs)
    C = np.array([s["rollout_costs"][:n] for s in runs])
    k = runs[0]["rollouts_per_update"]
    u = n // k
    per_update = C[:, : u * k].reshape(len(runs), u, k).mean(axis=2)   # mean cost of each update's rollouts
    x = (np.arange(u) + 1) * k
    ev = np.array([s["eval_costs"][:u] for s in runs])
    init = [s["initial_eval"]["cost"] for s in runs if s.get("initial_eval")]
    if len(init) == len(runs):  # the initial policy at rollout 0
        x_e = np.concatenate([[0], x])
        ev = np.column_stack([init, ev])
    else:
        x_e = x
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.errorbar(x, per_update.mean(0), yerr=per_update.std(0), capsize=3, marker="o", ms=3,
                label="exploratory rollouts (mean of each update)")
    ax.errorbar(x_e, ev.mean(0), yerr=ev.std(0), capsize=3, marker="s", ms=3, alpha=0.8,
                label="noise-free policy (0: the initial policy)")
    ax.set_xlabel("rollouts")
    ax.set_ylabel("cost (Eq. 40-41)")
    ax.set_title(f"Ball drop, PI$^2$: mean and std over {len(runs)} runs ({k} rollouts per update)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_fig5(s: dict, bounds: list[float], path: Path, control: dict | None = None) -> None:
    """Every exploratory torso pitch of run ``s`` (thin), its learned one (thick), the bounds, and
    the exploratory ones of the plain-DMP control run with the same seed (another colour)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tp = torso_pitch(s)
    t0 = torso_pitch(s, "initial_positions")
    dt = s["learned_dt"]
    t = np.arange(len(tp)) * dt
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    if control is not None:
        first = True
        for r in control["records"]:
            c = record_torso_pitch(control, r)
            if r["exploratory"] and c.size:
                ax.plot(np.arange(len(c)) * dt, c, color="tab:red", lw=0.5, alpha=0.35,
                        label="plain DMP, exploratory (same seed, same noise)" if first else None)
                first = False
    first = True
    for r in s["records"]:
        c = record_torso_pitch(s, r)
        if r["exploratory"] and c.size:
            ax.plot(np.arange(len(c)) * dt, c, color="tab:blue", lw=0.5, alpha=0.35,
                    label="CDMP, exploratory" if first else None)
            first = False
    ax.plot(t, t0, lw=1.2, ls=":", color="k", label="initial policy")
    ax.plot(t, tp, lw=2.5, color="tab:green",
            label=f"CDMP learned (seed {s['seed']}): min {tp.min():.3f}, max {tp.max():.3f} rad")
    for b, name in zip(bounds, ("lower", "upper")):
        ax.axhline(b, color="k", ls="--", lw=1)
        ax.text(t[-1], b, f" {name} {b:+.2f}", va="bottom", ha="right")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torso pitch [rad]")
    ax.set_title("Torso pitch during learning (paper Fig. 5: learned extremes -0.25, 0.29 rad)")
    lo = min(bounds[0], ax.get_ylim()[0]) - 0.03
    ax.set_ylim(lo, max(bounds[1], ax.get_ylim()[1]) + 0.05)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def snapshots(s: dict, out: Path, settle: float, stride: int) -> dict:
    """Execute the initial and the learned policy in pybullet and render the end of each drop."""
    from sim_bridge.config import load_robot, load_scenes
    from sim_bridge.rollout import Simulation, execute_rollout, trajectory_from_arrays
    from sim_bridge.snapshot import snapshot
    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    sim = Simulation(cfg, load_scenes(str(ROOT / "config" / "scenes.toml")))
    names = s["joint_names"]
    res = {}
    for key, fname in (("initial_positions", "fig4c_before.png"), ("learned_positions", "fig4d_after.png")):
        P = np.asarray(s[key], dtype=float).reshape(-1, len(names))
        times = np.arange(len(P)) * s["learned_dt"]
        r = execute_rollout(sim, "ball_drop", trajectory_from_arrays(names, times, P), settle_time=settle,
                            sample_stride=stride, release_ball=True)
        snapshot(sim, out / fname, target=(0.31, 0.10, 0.70), distance=0.55, yaw=100.0, pitch=-40.0)
        res[fname] = {"task_success": bool(r.task_success), "ball_final": [float(v) for v in r.ball_final]}
    sim.close()
    return res


def fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def min_jerk_via(t: np.ndarray, times: list[float], values: list[float]) -> np.ndarray:
    """Piecewise minimum-jerk profile through (times, values), at rest at every via point."""
    out = np.empty_like(t)
    for k in range(len(times) - 1):
        a, b = times[k], times[k + 1]
        m = (t >= a) & (t <= b)
        u = (t[m] - a) / (b - a)
        out[m] = values[k] + (values[k + 1] - values[k]) * (10 * u**3 - 15 * u**4 + 6 * u**5)
    return out


def paper_swing_check(s: dict, settle: float, stride: int, weights: dict) -> dict:
    """What the paper's Fig. 5 motion would cost here: the learned trajectory of ``s`` executed in
    pybullet as learned, and with its torso pitch replaced by a swing through the paper's extremes
    (+0.29 rad at 0.7 s, -0.25 rad at 1.4 s, back to the learned end at 2 s); the cost terms of
    Eq. 40-41 of both and whether the ball lands in the cup."""
    from sim_bridge.config import load_robot, load_scenes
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
    res = {}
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


def table(summary: dict) -> str:
    f = summary["first_success_rollouts"]
    rows = [
        ("first successful rollout (per run)", "about 12", ", ".join("-" if v is None else str(v) for v in f)),
        ("first successful rollout, mean / median", "about 12",
         f"{summary['first_success_rollouts_mean']} / {summary['first_success_rollouts_median']}"),
        ("learned policy drops the ball in the cup", "yes (Fig. 4d)", f"{summary['final_success_rate'] * 100:.0f} % of runs"),
        ("initial policy drops the ball in the cup", "no (Fig. 4c)",
         f"{sum(summary['initial_policy_success'])} of {len(summary['initial_policy_success'])} runs"),
        ("final cost (noise-free), mean +- std", "(Fig. 6)",
         f"{summary['final_cost_mean']:.2f} +- {summary['final_cost_std']:.2f}" if summary["final_cost_mean"] is not None else "-"),
        ("CDMP exploratory samples outside the limits (sent + measured)", "0 (bounded)",
         f"{summary['exploratory_limit_violations']} in {summary['exploratory_rollouts']} rollouts"),
        ("torso pitch min / max of the learned trajectories [rad]", "-0.25 / 0.29",
         f"{summary['torso_pitch_min']:.3f} / {summary['torso_pitch_max']:.3f}"),
        ("torso pitch min / max of the exploratory rollouts [rad]", "-",
         f"{fmt(summary.get('exploratory_torso_pitch_min'))} / {fmt(summary.get('exploratory_torso_pitch_max'))}"),
        ("torso pitch bounds [rad]", "[-0.27, 0.32]", str(summary["torso_pitch_bounds"])),
        ("runs x updates x rollouts", "10 x ? x 5",
         f"{summary['runs']} x {summary['updates']} x {summary['rollouts_per_update']}"),
    ]
    if "dmp_control_rollouts" in summary:
        rows += [
            ("plain-DMP control: exploratory rollouts outside the limits", "(DMPs cannot bound)",
             f"{summary['dmp_control_rollouts_outside']} of {summary['dmp_control_rollouts']}"),
            ("plain-DMP control: samples outside, largest excess [rad]", "-",
             f"{summary['dmp_control_samples_outside']}, {summary['dmp_control_max_excess_rad']:.3f}"
             f" (measured: {summary['dmp_control_measured_samples_outside']},"
             f" {summary['dmp_control_measured_max_excess_rad']:.3f})"),
            ("plain-DMP control: exploratory torso pitch min / max [rad]", "-",
             f"{fmt(summary['dmp_control_exploratory_torso_pitch_min'])} /"
             f" {fmt(summary['dmp_control_exploratory_torso_pitch_max'])}"),
        ]
    if "paper_swing_check" in summary:
        sw = summary["paper_swing_check"]
        rows.append(("the learned motion with the paper's torso swing (-0.25 .. 0.29): cost, ball in cup", "-",
                     f"{sw['paper_swing']['total_cost_without_theta']:.2f} vs {sw['learned']['total_cost_without_theta']:.2f}"
                     f" as learned; {'in' if sw['paper_swing']['ball_in_cup'] else 'misses'}"))
    if "speedup" in summary:
        sp = summary["speedup"]
        rows.append(("one learning run, 1 bridge vs 2 bridges", "-",
                     f"{sp['wall_s_1']:.1f} s vs {sp['wall_s_n']:.1f} s: x{sp['speedup']:.2f}"))
    lines = ["# Ball drop with PI² (paper Sec. IV-C, Fig. 4c-d, 5, 6)", "",
             "| quantity | paper | ours |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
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
    ok = [s for s in runs if s["eval_success"] and s["eval_success"][-1]] or runs
    best = max(ok, key=lambda s: float(np.ptp(torso_pitch(s))))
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


if __name__ == "__main__":
    raise SystemExit(main())
