#!/usr/bin/env python3
"""cdmp's Python API (`import cdmp`) against movement_primitives 0.9.1 and pydmps 0.2 in one process.

The work of bench_vs_python.sh: imitate one 7-DoF demonstration (2 s at 1 kHz) with 50 basis
functions per DoF, then roll out 2000 steps of 1 ms (the first rollout of the fresh primitive).
Each library runs the same number of repetitions per round, the libraries taking turns over the
rounds; the figures are medians over the rounds' medians. Printed last:

    ratio_py_vs_pydmps: X                (pydmps' imitate + rollout time over ours)
    ratio_py_vs_movement_primitives: X   (movement_primitives' imitate + rollout time over ours)

both for the plain DMP (the peers bound nothing); `ratio_py_cdmp_vs_movement_primitives` above
them is the same with our bounded CDMP (limits 0.5 rad around the demonstration's range), and
`ratio_rust_vs_movement_primitives` the same work through the Rust binary (`cdmp bench-rollout`,
as bench_vs_python.sh runs it) in the same rounds: what the bindings cost is the gap between the two.

    python launch_scripts/bench_python_api.py [--cdmp BIN] [--reps 30] [--rounds 6] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

import cdmp  # noqa: E402
from cdmp_experiments.bench_vs_python import (  # noqa: E402
    DT,
    N_BASIS,
    N_DOFS,
    STEPS,
    bench_movement_primitives,
    bench_pydmps,
    demonstration,
)
from cdmp_experiments.bench_vs_python import bench_cdmp as bench_rust  # noqa: E402


def bench_cdmp(t: np.ndarray, y: np.ndarray, reps: int, bounded: bool) -> dict[str, float]:
    """`cdmp.Primitive.imitate` then the fresh primitive's first `rollout`: median times [s] over
    ``reps`` and the final error of the last rollout [rad]."""
    limits = (y.min(axis=0) - 0.5, y.max(axis=0) + 0.5) if bounded else None
    t_im: list[float] = []
    t_ro: list[float] = []
    tr = None
    for _ in range(reps):
        t0 = time.perf_counter()
        p = cdmp.Primitive.imitate(t, y, limits=limits, n_basis=N_BASIS)
        t1 = time.perf_counter()
        tr = p.rollout(y[0], y[-1], dt=DT)
        t2 = time.perf_counter()
        t_im.append(t1 - t0)
        t_ro.append(t2 - t1)
    assert tr is not None and tr.positions.shape == (STEPS + 1, N_DOFS)
    return {"imitate_s": statistics.median(t_im), "rollout_s": statistics.median(t_ro),
            "final_error": float(np.abs(tr.positions[-1] - y[-1]).max())}


def combine(rounds: list[dict[str, float]]) -> dict[str, float]:
    """Median over the rounds of every figure."""
    return {k: statistics.median(r[k] for r in rounds) for k in rounds[0]}


def main(argv: list[str] | None = None) -> int:
    """The command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cdmp", default=os.environ.get("CDMP_BIN", "target/release/cdmp"),
                    help="the Rust binary timed alongside (skipped when absent)")
    ap.add_argument("--reps", type=int, default=30, help="repetitions per library (median reported)")
    ap.add_argument("--rounds", type=int, default=6, help="the libraries take turns this many times")
    ap.add_argument("--json", help="also write the results to this file")
    a = ap.parse_args(argv)
    t, y = demonstration()
    reps = max(a.reps, 6)
    rounds = max(1, min(a.rounds, reps))
    per_round = -(-reps // rounds)
    print(f"cdmp {cdmp.__version__} (Python API) vs movement_primitives and pydmps, one process: "
          f"{N_DOFS} DoF, {N_BASIS} basis functions per DoF, imitate {len(t)} samples, roll out "
          f"{STEPS} steps of {DT * 1e3:.0f} ms; median of {rounds * per_round} repetitions in {rounds} rounds",
          flush=True)
    runs: dict[str, list[dict[str, float]]] = {"cdmp": [], "cdmp (CDMP)": [], "movement_primitives": [],
                                               "pydmps": []}
    rust = os.path.exists(a.cdmp)
    if rust:
        runs["cdmp (Rust binary)"] = []
    for r in range(rounds):
        if rust:
            cli = bench_rust(a.cdmp, t, y, per_round)
            runs["cdmp (Rust binary)"].append({k: cli[k] for k in ("imitate_s", "rollout_s", "final_error")})
        runs["cdmp"].append(bench_cdmp(t, y, per_round, bounded=False))
        runs["cdmp (CDMP)"].append(bench_cdmp(t, y, per_round, bounded=True))
        mp = bench_movement_primitives(t, y, per_round)
        runs["movement_primitives"].append({k: mp[k] for k in ("imitate_s", "rollout_s", "final_error")})
        runs["pydmps"].append(bench_pydmps(t, y, per_round))
        ours = runs["cdmp"][-1]
        print(f"round {r + 1}/{rounds}: cdmp {(ours['imitate_s'] + ours['rollout_s']) * 1e3:.3f} ms, "
              f"movement_primitives {(mp['imitate_s'] + mp['rollout_s']) * 1e3:.1f} ms", flush=True)
    res = {name: combine(rs) for name, rs in runs.items()}
    print(f"{'library':<22}{'imitate [ms]':>14}{'rollout [ms]':>14}{'total [ms]':>12}{'final error [rad]':>20}")
    for name, f in res.items():
        both = f["imitate_s"] + f["rollout_s"]
        print(f"{name:<22}{f['imitate_s'] * 1e3:>14.3f}{f['rollout_s'] * 1e3:>14.3f}{both * 1e3:>12.3f}"
              f"{f['final_error']:>20.2e}")

    def total(name: str) -> float:
        return res[name]["imitate_s"] + res[name]["rollout_s"]

    ratios: dict[str, Any] = {} if not rust else {
        "ratio_rust_vs_movement_primitives": total("movement_primitives") / total("cdmp (Rust binary)")}
    ratios |= {
        "imitate_py_vs_movement_primitives": res["movement_primitives"]["imitate_s"] / res["cdmp"]["imitate_s"],
        "rollout_py_vs_movement_primitives": res["movement_primitives"]["rollout_s"] / res["cdmp"]["rollout_s"],
        "ratio_py_cdmp_vs_movement_primitives": total("movement_primitives") / total("cdmp (CDMP)"),
        "ratio_py_vs_pydmps": total("pydmps") / total("cdmp"),
        "ratio_py_vs_movement_primitives": total("movement_primitives") / total("cdmp"),
    }
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"results": res, "ratios": ratios, "repetitions": rounds * per_round}, fh, indent=2)
    for k, v in ratios.items():
        print(f"{k}: {v:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
