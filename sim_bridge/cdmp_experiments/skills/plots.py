"""The skills experiment's figures (matplotlib, Agg): the demonstration and every execution's
reference for the demonstrated joints with their limits and the plain-DMP contrast, and the final
errors against the tolerance."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .design import CONTRAST_DT_S, DEMO_JOINTS, Demonstration

JOINTS_PNG = "skills_joints.png"
BARS_PNG = "skills_bars.png"
TOLERANCE = 0.01


def plot_joints(path: Path, demo: Demonstration, records: list[dict[str, Any]], joints: list[str],
                lower: np.ndarray, upper: np.ndarray, contrast: dict[str, np.ndarray]) -> None:
    """One panel per demonstrated joint: the demonstration (black), each execution's reference as
    received (solid, at its receive time), the plain DMP toward the same goal (dashed, same colour),
    the limits (red); the y range is cut 0.5 rad beyond the limits (the plain DMP goes further)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(DEMO_JOINTS), 1, figsize=(10, 3.2 * len(DEMO_JOINTS)), sharex=True)
    colors = plt.get_cmap("tab20")
    for k, (ax, name) in enumerate(zip(axes, DEMO_JOINTS)):
        j = joints.index(name)
        ax.plot(demo.times, demo.positions[:, k], color="black", lw=2.5, label="demonstration (taught)")
        for i, r in enumerate(records):
            col = colors(i % 20)
            first = True
            for tr in r["trajectories"]:
                if not tr["times"]:
                    continue
                t = np.asarray(tr["times"]) + tr["received_s"] - r["trajectories"][0]["received_s"]
                ax.plot(t, np.asarray(tr["positions"])[:, j], color=col, lw=1.3,
                        label=(f"{i + 1}: {r['label']}" if first and k == 0 else None))
                first = False
            c = contrast.get(r["label"])
            if c is not None:
                ax.plot(np.arange(len(c)) * CONTRAST_DT_S, c[:, k], color=col, lw=1.0, ls="--")
        ax.axhline(upper[j], color="red", lw=1.0)
        ax.axhline(lower[j], color="red", lw=1.0)
        span = upper[j] - lower[j]
        ax.set_ylim(lower[j] - 0.25 * span, upper[j] + 0.25 * span)
        ax.set_ylabel(f"{name} [rad]")
        ax.grid(alpha=0.3)
    axes[0].plot([], [], color="gray", ls="--", label="plain DMP, same goal and start (contrast)")
    axes[0].plot([], [], color="red", label="URDF limits")
    handles, labels = axes[0].get_legend_handles_labels()
    axes[-1].legend(handles, labels, fontsize=6.5, loc="upper right", ncol=2)  # the roll panel's empty top
    axes[0].set_title("skill 'wave' taught once, executed toward new goals and durations (CDMP, node)")
    axes[-1].set_xlabel("time since the execution's first trajectory [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_bars(path: Path, records: list[dict[str, Any]]) -> None:
    """Final joint error (every execution) and end-effector error (Cartesian ones) against 0.01."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4))
    x = np.arange(len(records))
    fe = [r["final_error_rad"] for r in records]
    ee = [r["ee_error_m"] if r["ee_error_m"] is not None else float("nan") for r in records]
    ax.bar(x - 0.2, fe, 0.4, label="final_error_rad [rad] (measured, result)")
    ax.bar(x + 0.2, ee, 0.4, label="ee_error_m [m] (Cartesian goals)")
    ax.axhline(TOLERANCE, color="red", ls="--", label="bar: 0.01")
    ax.set_xticks(x, [f"{i + 1}" for i in range(len(records))])
    ax.set_xlabel("execution (" + "; ".join(f"{i + 1}: {r['kind']}" for i, r in enumerate(records)) + ")",
                  fontsize=7)
    ax.set_yscale("log")
    ax.set_ylim(1e-7, float(np.nanmax([TOLERANCE * 3, *fe, *ee])))
    ax.legend(fontsize=8)
    ax.set_title("errors at the end of each execution")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
