#!/usr/bin/env python3
"""The example of docs/python.md, run end to end; writes the page's figure.

    python cdmp_py/examples/python_example.py [OUT_PNG]     (default docs/python_example.png)

A 2-DoF demonstration is imitated as a CDMP inside [-1, 1] rad (with velocity and acceleration
limits) and as the plain DMP with the same weights; both are rolled out toward a goal near the
upper limit under the same strong push (a Python coupling). Prints the extremes of each.
"""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

import cdmp  # noqa: E402


def main(argv: list[str]) -> int:
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parents[2] / "docs" / "python_example.png"
    # --- the example of docs/python.md ---
    times = np.linspace(0.0, 1.0, 101)  # 1 s at 100 Hz, 2 joints
    positions = np.stack([0.5 * times, 0.2 + 0.3 * times**2], axis=1)
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    p = cdmp.Primitive.imitate(times, positions, limits=(lower, upper), n_basis=50,
                               velocity_limits=[2.0, 2.0], acceleration_limits=[20.0, 20.0])
    tr = p.rollout(start=[0.0, 0.2], goal=[0.95, 0.9], dt=1e-3, duration=1.5)

    def push(t: float, y: NDArray[np.float64], dy: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([30.0, 60.0]) * np.sin(2 * np.pi * t)  # any Python callable: (t, y, dy) -> ddq

    pushed = p.rollout([0.0, 0.2], [0.95, 0.9], duration=1.5, coupling=push)
    plain = p.plain().rollout([0.0, 0.2], [0.95, 0.9], duration=1.5, coupling=push)
    it = p.integrator([0.0, 0.2], [0.95, 0.9])
    y, dy, ddy = it.step(1e-3)  # online: one step at a time
    again = cdmp.Primitive.from_json(p.to_json())  # the node's skill format
    assert again == p
    # --- end of the example ---
    for name, t in (("CDMP", tr), ("CDMP pushed", pushed), ("plain DMP pushed", plain)):
        print(f"{name:<18} max position {t.positions.max(axis=0).round(4)}, "
              f"max |velocity| {np.abs(t.velocities).max(axis=0).round(3)}")
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for i, ax in enumerate(axes):
        ax.axhspan(upper[i], 1.6, color="0.9")
        ax.axhline(upper[i], color="k", lw=0.8, ls="--")
        ax.plot(times, positions[:, i], "k:", lw=1.5, label="demonstration")
        ax.plot(tr.times, tr.positions[:, i], label="CDMP, new goal")
        ax.plot(pushed.times, pushed.positions[:, i], label="CDMP, pushed")
        ax.plot(plain.times, plain.positions[:, i], label="plain DMP, same push")
        ax.set_title(f"DoF {i}: upper limit {upper[i]:g} rad")
        ax.set_xlabel("t [s]")
    axes[0].set_ylabel("position [rad]")
    axes[0].set_ylim(-0.1, 1.6)
    axes[1].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
