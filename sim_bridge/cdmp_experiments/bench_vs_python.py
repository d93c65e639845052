"""Side-by-side benchmark: cdmp against movement_primitives 0.9.1 and pydmps 0.2, same work, one run.

Work: imitate one 7-DoF demonstration (2 s, sampled at 1 kHz) with 50 basis functions per DoF, then
roll out 2000 steps of 1 ms. Each library is timed over the same number of repetitions, the libraries
taking turns in rounds (so that the machine's speed drifts hit them alike); medians over the rounds'
medians are compared. The last three lines, each movement_primitives' rollout time over ours:
- `ratio_cdmp_cached_vs_movement_primitives: X`: the bounded CDMP rolled out again on the same grid,
  as PI² and the cached planner do; its basis activations come from the primitive's phase table, so
  it does less work per step than the peer, which computes its basis at every step;
- `ratio_cdmp_fresh_vs_movement_primitives: X`: the first rollout of a freshly imitated bounded CDMP,
  which computes its basis activations at every step as the peer does (the like-for-like figure);
- `ratio_vs_movement_primitives: X`: the first rollout of a freshly imitated plain DMP (as the peers
  do it).
Also printed: the DMP rolled out repeatedly (`rollout_repeated_vs_...`) and the CDMP one
`Integrator::step` at a time (`steps_cdmp_vs_...`).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

N_DOFS, N_BASIS, DT, STEPS = 7, 50, 1e-3, 2000
T = TypeVar("T")


def demonstration() -> tuple[np.ndarray, np.ndarray]:
    """The same 7-DoF demonstration as cdmp/benches/dmp.rs: times (n,), positions (n, 7)."""
    t = np.linspace(0.0, STEPS * DT, STEPS + 1)
    u = t / t[-1]
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    i = np.arange(N_DOFS)
    y = 0.1 * i + (0.3 + 0.05 * i) * mj[:, None] + 0.1 * np.sin(np.pi * u)[:, None] ** 2
    return t, y


def median_time(fn: Callable[[], T], reps: int) -> tuple[float, T]:
    """(median wall seconds of ``reps`` calls of ``fn``, the last call's result); ``reps`` >= 1."""
    times: list[float] = []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def bench_movement_primitives(t: np.ndarray, y: np.ndarray, reps: int) -> dict[str, float]:
    """movement_primitives' DMP: imitation and first rollout times [s], the rollout's errors."""
    from movement_primitives.dmp import DMP

    def imitate() -> DMP:
        dmp = DMP(n_dims=N_DOFS, execution_time=STEPS * DT, dt=DT, n_weights_per_dim=N_BASIS)
        dmp.imitate(t, y)
        dmp.configure(start_y=y[0], goal_y=y[-1])
        return dmp

    t_im, dmp = median_time(imitate, reps)
    t_ro, (_, yr) = median_time(lambda: dmp.open_loop(), reps)
    return {"imitate_s": t_im, "rollout_s": t_ro, "final_error": float(np.abs(yr[-1] - y[-1]).max()),
            "rmse": float(np.sqrt(np.mean((yr[: len(y)] - y[: len(yr)]) ** 2)))}


def bench_pydmps(t: np.ndarray, y: np.ndarray, reps: int) -> dict[str, float]:
    """pydmps' discrete DMPs: imitation and rollout times [s], the final error."""
    import pydmps.dmp_discrete

    # pydmps runs on a normalised run time of 1.0: dt = 1/2000 gives the same 2000 steps
    def imitate() -> Any:  # a pydmps.dmp_discrete.DMPs_discrete (untyped)
        d = pydmps.dmp_discrete.DMPs_discrete(n_dmps=N_DOFS, n_bfs=N_BASIS, dt=1.0 / STEPS)
        d.imitate_path(y_des=y.T.copy())
        return d

    t_im, d = median_time(imitate, reps)

    def rollout() -> np.ndarray:
        d.reset_state()
        yr, _, _ = d.rollout()
        return yr

    t_ro, yr = median_time(rollout, reps)
    return {"imitate_s": t_im, "rollout_s": t_ro, "final_error": float(np.abs(yr[-1] - y[-1]).max())}


def bench_cdmp(binary: str, t: np.ndarray, y: np.ndarray, reps: int) -> dict[str, float]:
    """`cdmp bench-rollout` on the demonstration: its timings [s] and the rollout's errors."""
    with tempfile.TemporaryDirectory() as tmp:
        demo = os.path.join(tmp, "demo.json")
        dump = os.path.join(tmp, "rollout.json")
        with open(demo, "w") as f:
            json.dump({"times": t.tolist(), "positions": y.tolist()}, f)
        out = subprocess.run(
            [binary, "bench-rollout", "--demo", demo, "--n-basis", str(N_BASIS), "--dt", str(DT),
             "--steps", str(STEPS), "--reps", str(reps), "--dump", dump],
            check=True, capture_output=True, text=True,
        )
        r = json.loads(out.stdout.strip().splitlines()[-1])
        with open(dump) as f:
            yr = np.array(json.load(f)).reshape(-1, N_DOFS)
    r["final_error"] = float(np.abs(yr[-1] - y[-1]).max())
    r["rmse"] = float(np.sqrt(np.mean((yr[: len(y)] - y[: len(yr)]) ** 2)))
    return r


def combine_rounds(runs: dict[str, list[dict[str, float]]], reps: int) -> dict[str, dict[str, float]]:
    """Each library's figures over the rounds ``runs`` (library -> one dict per round): the median
    of every float, the last round's value of anything else, and ``reps`` (repetitions in all)."""
    res = {name: {k: (statistics.median(x[k] for x in rs) if isinstance(rs[0][k], float) else rs[-1][k])
                  for k in rs[0]} for name, rs in runs.items()}
    for name in res:
        res[name]["reps"] = reps
    return res


def speed_ratios(res: dict[str, dict[str, float]]) -> dict[str, float]:
    """The peers' times over cdmp's (``combine_rounds``' result): > 1 where cdmp is faster."""
    ours, mp, pd = res["cdmp"], res["movement_primitives"], res["pydmps"]
    return {
        "rollout_vs_movement_primitives": mp["rollout_s"] / ours["rollout_s"],
        "rollout_repeated_vs_movement_primitives": mp["rollout_s"] / ours["rollout_repeated_s"],
        # the CDMP rolled out again on its phase table / the first rollout of a fresh CDMP
        "rollout_cdmp_cached_vs_movement_primitives": mp["rollout_s"] / ours["rollout_cdmp_s"],
        "rollout_cdmp_fresh_vs_movement_primitives": mp["rollout_s"] / ours["rollout_cdmp_first_s"],
        "steps_cdmp_vs_movement_primitives": mp["rollout_s"] / ours["steps_cdmp_s"],
        "rollout_vs_pydmps": pd["rollout_s"] / ours["rollout_s"],
        "imitate_vs_movement_primitives": mp["imitate_s"] / ours["imitate_s"],
        "imitate_vs_pydmps": pd["imitate_s"] / ours["imitate_s"],
        "total_vs_movement_primitives": (mp["imitate_s"] + mp["rollout_s"]) / (ours["imitate_s"] + ours["rollout_s"]),
    }


def main(argv: list[str] | None = None) -> int:
    """bench_vs_python.py's command line."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cdmp", default=os.environ.get("CDMP_BIN", "target/release/cdmp"))
    ap.add_argument("--reps", type=int, default=30, help="repetitions per library (median reported)")
    ap.add_argument("--rounds", type=int, default=6,
                    help="the libraries take turns this many times (the repetitions are split among them)")
    ap.add_argument("--json", help="also write the results to this file")
    a = ap.parse_args(argv)
    t, y = demonstration()
    # the libraries take turns, `a.rounds` times, so that the machine's speed swings (this VM's
    # run 2x apart within minutes) hit all of them alike; medians over the rounds' medians
    reps = max(a.reps, 30)
    rounds = max(1, min(a.rounds, reps))
    per_round = -(-reps // rounds)
    print(f"work: {N_DOFS} DoF, {N_BASIS} basis functions per DoF, imitate {len(t)} samples, "
          f"roll out {STEPS} steps of {DT * 1e3:.0f} ms; median of {rounds * per_round} repetitions "
          f"in {rounds} rounds", flush=True)
    runs: dict[str, list[dict[str, float]]] = {"cdmp": [], "movement_primitives": [], "pydmps": []}
    for r in range(rounds):
        runs["cdmp"].append(bench_cdmp(a.cdmp, t, y, per_round))
        runs["movement_primitives"].append(bench_movement_primitives(t, y, per_round))
        runs["pydmps"].append(bench_pydmps(t, y, per_round))
        print(f"round {r + 1}/{rounds}: cdmp {runs['cdmp'][-1]['rollout_s'] * 1e3:.3f} ms, movement_primitives "
              f"{runs['movement_primitives'][-1]['rollout_s'] * 1e3:.1f} ms", flush=True)
    res = combine_rounds(runs, rounds * per_round)
    print(f"{'library':<22}{'imitate [ms]':>14}{'rollout [ms]':>14}{'final error [rad]':>20}")
    for name, fig in res.items():
        print(f"{name:<22}{fig['imitate_s'] * 1e3:>14.3f}{fig['rollout_s'] * 1e3:>14.3f}{fig['final_error']:>20.2e}")
    ours = res["cdmp"]
    print(f"{'cdmp, DMP repeated':<22}{'':>14}{ours['rollout_repeated_s'] * 1e3:>14.3f}")
    print(f"{'cdmp, CDMP cached':<22}{'':>14}{ours['rollout_cdmp_s'] * 1e3:>14.3f}")
    print(f"{'cdmp, CDMP fresh':<22}{'':>14}{ours['rollout_cdmp_first_s'] * 1e3:>14.3f}")
    print(f"{'cdmp (CDMP, step())':<22}{'':>14}{ours['steps_cdmp_s'] * 1e3:>14.3f}")
    ratios = speed_ratios(res)
    for k, v in ratios.items():
        print(f"{k}: {v:.1f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"results": res, "ratios": ratios}, f, indent=2)
    print(f"ratio_cdmp_cached_vs_movement_primitives: {ratios['rollout_cdmp_cached_vs_movement_primitives']:.1f}")
    print(f"ratio_cdmp_fresh_vs_movement_primitives: {ratios['rollout_cdmp_fresh_vs_movement_primitives']:.1f}")
    print(f"ratio_vs_movement_primitives: {ratios['rollout_vs_movement_primitives']:.1f}")
    return 0


