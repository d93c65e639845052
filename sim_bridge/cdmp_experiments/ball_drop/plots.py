"""The ball-drop figures: the cost over the rollouts (Fig. 6) and the torso pitch (Fig. 5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .summary import Skill, record_torso_pitch, torso_pitch


def plot_fig6(runs: list[Skill], path: Path) -> None:
    """Mean and std of the cost against rollouts over the runs (paper Fig. 6)."""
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


def plot_fig5(s: Skill, bounds: list[float], path: Path, control: Skill | None = None) -> None:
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
