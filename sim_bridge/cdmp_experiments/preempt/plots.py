"""The preemption experiment's figure: one joint's reference velocity at 1 kHz across several
preemptions, the CDMP run against the contrast whose plans start at rest (and the online run)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim_bridge.reflog import ReferenceLogData


@dataclass
class VelocityTrace:
    """One run's reference velocity of one joint over a window, times from its first trajectory."""

    label: str
    t: np.ndarray
    v: np.ndarray
    arrivals: np.ndarray     # the goals' trajectories (plan mode) inside the window [s]
    jumps: int               # velocity jumps of this joint inside the window


def first_arrival(log: ReferenceLogData) -> float:
    """Simulated time of the first accepted trajectory (the first goal's), else the log's start."""
    acc = [e.t for e in log.events if e.accepted]
    return float(acc[0]) if acc else float(log.t[0]) if len(log) else 0.0


def trace(log: ReferenceLogData, joint: int, window: tuple[float, float], label: str, a_max: float,
          arrivals: bool = True, tolerance: float = 1.01) -> VelocityTrace:
    """``joint``'s reference velocity within ``window`` [s after the first trajectory]."""
    t0 = first_arrival(log)
    x = log.t - t0
    sel = (x >= window[0]) & (x <= window[1])
    v = log.dq_ref[sel, joint]
    dt = np.diff(x[sel])
    jumps = int((np.abs(np.diff(v)) > a_max * dt * tolerance).sum()) if v.size > 1 else 0
    ev = np.array([e.t - t0 for e in log.events if e.accepted]) if arrivals else np.zeros(0)
    ev = ev[(ev >= window[0]) & (ev <= window[1])] if ev.size else ev
    return VelocityTrace(label, x[sel], v, ev, jumps)


def busiest_joint(log: ReferenceLogData, window: tuple[float, float]) -> int:
    """The joint whose reference moves fastest within ``window`` (the clearest picture)."""
    x = log.t - first_arrival(log)
    sel = (x >= window[0]) & (x <= window[1])
    if not sel.any():
        return 0
    return int(np.abs(log.dq_ref[sel]).max(axis=0).argmax())


def plot_velocity(path: Path, joint: str, a_max: float, plan: list[VelocityTrace],
                  online: VelocityTrace | None) -> Path:
    """Top: the plan-mode runs overlaid (CDMP, contrast), the goals' arrivals as ticks; bottom: the
    online run. The legend gives each trace's velocity jumps in the window."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = 2 if online is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(11, 3.6 * rows), dpi=110, squeeze=False)
    ax = axes[0, 0]
    colors = ["tab:red", "tab:blue", "tab:gray"]
    for i, tr in enumerate(plan):
        ax.plot(tr.t, tr.v, color=colors[i % len(colors)], lw=1.6 if i == 0 else 1.1,
                label=f"{tr.label} ({tr.jumps} velocity jumps > a_max dt)")
    if plan:
        for x in plan[0].arrivals:
            ax.axvline(x, color="k", lw=0.5, ls=":")
    ax.set_ylabel(f"{joint} reference velocity [rad/s]")
    ax.set_title(f"Plan mode: a new joint goal every 0.3-1.2 s (dotted: trajectory arrivals); a_max = {a_max:g} "
                 "rad/s^2", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    if online is not None:
        az = axes[1, 0]
        az.plot(online.t, online.v, color="tab:green", lw=1.2,
                label=f"{online.label} ({online.jumps} velocity jumps > a_max dt)")
        az.set_ylabel(f"{joint} reference velocity [rad/s]")
        az.set_title("Online mode: streamed segments spliced, the same goal sequence", fontsize=10)
        az.grid(alpha=0.3)
        az.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time since the first goal's trajectory [s] (bridge reference at 1 kHz)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
