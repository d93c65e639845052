"""Latency of the cdmp node over real DDS: goal published -> trajectory received.

Starts `target/release/cdmp node` on a private ROS_DOMAIN_ID for each point rate, streams
/joint_states, sends N goals one after another (each after the previous trajectory arrived, plus
a small gap so that the node's plan-rate limit never delays a goal), and records the time from
just before `publish()` of the goal to the arrival of the matching /cdmp/trajectory in an rclpy
callback (raw subscription: no Python deserialisation inside the measurement). Replies are
matched to goals by the trajectory's final position, not by order.

Prints a table and writes JSON (--out).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sim_bridge.config import repo_root

ROOT = repo_root()
DESCRIPTION = (__doc__ or "").split("\n\n")[0]


def percentile(xs: list[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ``xs``, linearly interpolated."""
    xs = sorted(xs)
    k = (len(xs) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def match_latencies(sent: list[tuple[float, float]],
                    received: list[tuple[float, float]]) -> tuple[list[float], int]:
    """Goals ``sent`` as (publish time, goal) against trajectories ``received`` as (arrival time,
    final position of the goal's joint): (latency [ms] of each matched goal, goals without a reply).
    A goal's reply is the first trajectory arriving after it whose end is within 2e-3 of the goal."""
    lat: list[float] = []
    unmatched = 0
    for t0, q in sent:
        hit = next((t for t, end in received if t >= t0 and abs(end - q) < 2e-3), None)
        if hit is None:
            unmatched += 1
        else:
            lat.append((hit - t0) * 1e3)
    return lat, unmatched


def rate_result(planner: str, dt: float, duration: float, points: int | None, n_goals: int, lat: list[float],
                unmatched: int, size: int, plan_us: list[float]) -> dict[str, Any]:
    """The JSON record of one node's run: its settings and the latency statistics [ms]."""
    return {
        "planner": planner, "dt_s": dt, "duration_s": duration, "points": points, "goals": n_goals, "matched": len(lat),
        "unmatched": unmatched, "message_bytes": size,
        "p50_ms": percentile(lat, 0.5), "p99_ms": percentile(lat, 0.99),
        "mean_ms": statistics.fmean(lat), "max_ms": max(lat), "min_ms": min(lat),
        "node_plan_p50_us": percentile(plan_us, 0.5) if plan_us else None,
    }


def table(results: list[dict[str, Any]]) -> list[str]:
    """The printed table: a header and one line per record of ``rate_result``."""
    lines = [f"{'planner':>12} {'points':>7} {'rate':>6} {'bytes':>8} {'p50 ms':>8} {'p99 ms':>8} {'mean ms':>8} "
             f"{'max ms':>8} {'plan us':>8} {'matched':>8}"]
    for r in results:
        lines.append(f"{r['planner']:>12} {r['points']:>7} {round(1 / r['dt_s']):>5}Hz {r['message_bytes']:>8} "
                     f"{r['p50_ms']:>8.3f} {r['p99_ms']:>8.3f} {r['mean_ms']:>8.3f} {r['max_ms']:>8.3f} "
                     f"{r['node_plan_p50_us']:>8.0f} {r['matched']:>4}/{r['goals']}")
    return lines


def config_text(dt: float, duration: float, planner: str) -> str:
    """config/node.toml with the planner, the point period and the plan duration replaced."""
    text = (ROOT / "config" / "node.toml").read_text()
    text = re.sub(r'(?m)^planner\s*=\s*"[a-z_]+"', f'planner = "{planner}"', text)
    text = re.sub(r"(?m)^dt_s\s*=.*$", f"dt_s = {dt}", text)
    text = re.sub(r"(?m)^duration_s\s*=.*$", f"duration_s = {duration}", text)
    # the copy lives in a temporary directory: point it at the repository's robot config
    return text.replace('robot = "robot.toml"', f'robot = "{ROOT / "config" / "robot.toml"}"')


def run_rate(binary: Path, planner: str, dt: float, duration: float, n_goals: int, gap: float, domain: int,
             log_dir: Path) -> dict[str, Any]:
    """One node (planner, point period ``dt``) on ``domain``: ``n_goals`` goals, their latencies."""
    # rclpy here, not at the top: the pure parts above import without a ROS environment
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    from sim_bridge import client as cdmp_client

    cfg = log_dir / f"node_dt{dt}.toml"
    cfg.write_text(config_text(dt, duration, planner))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    log = open(log_dir / f"node_dt{dt}.log", "wb")
    node = subprocess.Popen([str(binary), "node", "--config", str(cfg)], env=env, stdout=log,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    client = None
    try:
        client = cdmp_client.CdmpClient(domain_id=domain, name="bench_latency", raw_trajectories=True)
        client.start_joint_states(cdmp_client.ARM_JOINTS, cdmp_client.HOME, rate=50.0)
        if not client.wait_connected(timeout=30.0):
            log.flush()
            raise RuntimeError(f"node not found on domain {domain}; its log:\n"
                               + (log_dir / f"node_dt{dt}.log").read_text(errors="replace"))
        # warm-up: the first samples after matching can be late (recipes/ros2.md)
        for _ in range(3):
            n = len(client.trajectories)
            client.publish_goal(["l_elbow"], [1.0])
            client.wait_until(lambda: len(client.trajectories) > n, 5.0)
            time.sleep(0.05)
        goals = [0.4 + 1.2 * ((k * 37) % n_goals) / n_goals for k in range(n_goals)]
        sent: list[tuple[float, float]] = []
        for q in goals:
            n = len(client.trajectories)
            t0 = time.monotonic()
            client.publish_goal(["l_elbow"], [q])
            sent.append((t0, q))
            if not client.wait_until(lambda: len(client.trajectories) > n, 5.0):
                print(f"  no trajectory for goal {q}", file=sys.stderr)
            time.sleep(gap)
        received = [(t, deserialize_message(raw, JointTrajectory)) for t, raw in client.trajectories[3:]]
        lat, unmatched = match_latencies(sent, [(t, float(tr.points[-1].positions[6])) for t, tr in received])
        points = len(received[0][1].points) if received and sent else None
        plan_us = [float(s.values["plan_us"]) for s in client.statuses if "plan_us" in s.values][3:]
        size = len(client.trajectories[-1][1]) if client.trajectories else 0
        return rate_result(planner, dt, duration, points, n_goals, lat, unmatched, size, plan_us)
    finally:
        if client is not None:
            client.close()
        node.send_signal(signal.SIGINT)
        try:
            node.wait(timeout=5)
        except subprocess.TimeoutExpired:
            node.kill()
        log.close()


def main(argv: list[str] | None = None) -> int:
    """bench_latency.py's command line: 0 when every goal was answered."""
    ap = argparse.ArgumentParser(description=DESCRIPTION)
    ap.add_argument("--goals", type=int, default=200)
    ap.add_argument("--duration", type=float, default=2.0, help="plan duration [s]")
    ap.add_argument("--rates", default="100,1000", help="trajectory point rates [Hz]")
    ap.add_argument("--planners", default="cdmp,cdmp_cached", help="plan.planner values to compare")
    ap.add_argument("--gap", type=float, default=0.01, help="pause between goals [s]")
    ap.add_argument("--out", type=Path, default=None, help="JSON output file")
    ap.add_argument("--bin", type=Path, default=ROOT / "target" / "release" / "cdmp")
    args = ap.parse_args(argv)
    domain = 100 + (os.getpid() * 11) % 120
    results: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        i = 0
        for planner in args.planners.split(","):
            for hz in (float(r) for r in args.rates.split(",")):
                results.append(run_rate(args.bin, planner, 1.0 / hz, args.duration, args.goals, args.gap,
                                        (domain - 100 + i) % 120 + 100, Path(tmp)))
                i += 1
    for line in table(results):
        print(line)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"results": results, "cores": os.cpu_count()}, indent=2))
    return 0 if all(r["unmatched"] == 0 for r in results) else 1


