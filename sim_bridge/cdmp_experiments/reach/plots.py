"""The reaching experiment's figures: the live distances (reach_sim_link_distance.png) and the
strong field's joint against its limits (reach_sim_strong_field.png)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import LINK, ONLINE, ONLINE_RAW, SETTLE_S, WITH, WITHOUT, link_influence
from .metrics import Trace, ripple


def plot_distances(path: Path, live: dict[str, Trace], replay: dict[str, Trace], factor: float) -> None:
    """Left: every live distance record (and replays); right: the same around the influence
    distance after contact, where ripple and chatter show."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, az) = plt.subplots(1, 2, figsize=(13, 4.8), dpi=110, gridspec_kw={"width_ratios": [1.4, 1]})
    colors = {WITHOUT: "tab:blue", WITH: "tab:red",
              f"field x{factor:g} (CDMP)": "tab:orange", ONLINE: "tab:green", ONLINE_RAW: "tab:purple"}
    extra = ["tab:olive", "tab:cyan", "tab:brown", "tab:pink", "tab:gray"]
    for k in live:
        if k not in colors:
            colors[k] = extra[(len(colors) - 5) % len(extra)]
    for k, (t, d) in live.items():
        ax.plot(t, d * 100, color=colors.get(k, "k"), lw=2, label=f"{k}: live /cdmp/link_distances")
    for k, (t, d) in replay.items():
        ax.plot(t, d * 100, color=colors.get(k, "k"), lw=1, ls="--", label=f"{k}: execute_rollout, replayed")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.axhline(-1.37, color="tab:blue", lw=0.6, ls=":", label="paper, without: -1.37 cm")
    ax.axhline(1.03, color="tab:red", lw=0.6, ls=":", label="paper, with: +1.03 cm")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{LINK} to board, signed [cm]")
    ax.set_title("Reaching with link avoidance in pybullet: upper arm (convex hull) to board", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6.5, loc="upper right")
    influence = link_influence()
    for k in [ONLINE, ONLINE_RAW, WITH] + [k for k in live if k not in (ONLINE, ONLINE_RAW, WITH)]:
        if k not in live or not k.startswith(("online", WITH)):
            continue
        t, d = live[k]
        p2p, t_c = ripple(t, d, influence)
        rip, _ = ripple(t, d, influence, SETTLE_S)
        if t_c is None or p2p is None:
            continue
        sel = t >= t_c - 0.2
        rip_text = "n/a" if rip is None else f"{rip * 1000:.2f}"
        az.plot(t[sel], d[sel] * 1000, color=colors[k], lw=1.6, marker=".", ms=2.5,
                label=f"{k}: ripple {rip_text} mm (from {SETTLE_S:g} s after contact), "
                      f"{p2p * 1000:.2f} mm from contact")
        az.axvline(t_c + SETTLE_S, color=colors[k], lw=0.6, ls=":")
    az.axhline(influence * 1000, color="k", lw=0.8, ls="--", label=f"influence distance {influence * 1000:g} mm")
    az.set_xlabel("time [s]")
    az.set_ylabel("distance [mm]")
    az.set_title("After first contact with the influence zone (100 Hz samples; dotted: ripple window)", fontsize=10)
    az.grid(alpha=0.3)
    az.legend(fontsize=6.5, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_strong(path: Path, joint: str, dt: float, cdmp: np.ndarray, dmp: np.ndarray,
                lo: float, hi: float, stop: float, t_ref: Trace | None, factor: float) -> None:
    """One joint of the strong field: the plain DMP and the CDMP measured, the CDMP's reference,
    the CDMP limits and the plant's hard stops."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    ax.plot(np.arange(len(dmp)) * dt, dmp, color="tab:blue", lw=2, label="plain DMP, measured in pybullet")
    ax.plot(np.arange(len(cdmp)) * dt, cdmp, color="tab:red", lw=2, label="CDMP (node), measured in pybullet")
    if t_ref is not None:
        ax.plot(t_ref[0], t_ref[1], color="tab:red", lw=0.8, ls="--", label="CDMP (node), reference")
    for v, lab in ((lo, "CDMP limits"), (hi, None)):
        ax.axhline(v, color="k", ls="--", lw=1, label=lab)
    for v, lab in ((lo - stop, f"hard stops (limits +- {stop:g} rad)"), (hi + stop, None)):
        ax.axhline(v, color="grey", ls=":", lw=1, label=lab)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{joint} [rad]")
    ax.set_title(f"Field x{factor:g}: {joint}, CDMP vs plain DMP (simulator)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
