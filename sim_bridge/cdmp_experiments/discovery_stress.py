"""Discovery under start-up races: how often an rclpy participant that starts together with the
nodes never matches all of their endpoints (vendor/README.md).

Each round starts, on a private ROS domain, the sim bridge (two iCub arms), two cdmp nodes (/left,
/right) and at once an rclpy client, optionally with CPU hogs running; it then waits up to
`--deadline` s for the client to see every endpoint of both nodes and stops everything. Prints one
line per round and, last, `missed: M of N`.

    source launch_scripts/env.sh
    $CDMP_VENV/bin/python launch_scripts/discovery_stress.py --rounds 12 --load 3 --range SUBNET

`--bin` runs another cdmp binary (for a before/after comparison).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sim_bridge.testing import REPO, Processes, bridge_argv, new_domain_id, ros_env_for


def view(c: Any) -> dict[str, Any]:
    """What the client sees of the two nodes."""
    n = c.node
    return {
        "goal_matched": c.pub_goal.get_subscription_count(),
        "goal_readers": [n.count_subscribers(f"/{s}/goal") for s in ("left", "right")],
        "status_writers": [n.count_publishers(f"/{s}/status") for s in ("left", "right")],
        "joint_states_readers": n.count_subscribers("/joint_states"),
    }


DESCRIPTION = (__doc__ or "").splitlines()[0]


# each node reads /joint_states twice: its measured state and the skill recorder (~/record_demonstration)
COMPLETE: dict[str, Any] = {"goal_matched": 1, "goal_readers": [1, 1], "status_writers": [1, 1],
                            "joint_states_readers": 4}


def one_round(cdmp_bin: Path, deadline: float, discovery_range: str) -> tuple[bool, float, dict[str, Any]]:
    """One round on a fresh domain: (complete, seconds waited, what the client saw)."""
    domain = new_domain_id()
    env = ros_env_for(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range  # this process's rclpy client
    from sim_bridge.client import CdmpClient

    with tempfile.TemporaryDirectory() as tmp:
        procs = Processes(Path(tmp), env)
        c = None
        try:
            procs.start("bridge", bridge_argv(config="config/robots/icub_two_arms.toml"))
            for side in ("left", "right"):
                procs.start(f"node_{side}", [cdmp_bin, "node", "--config",
                                             REPO / "config" / "nodes" / f"icub_{side}_arm.toml",
                                             "--ros-args", "-r", f"__ns:=/{side}"])
            t0 = time.monotonic()
            c = CdmpClient(domain_id=domain, name="stress_client", ns="/right",
                           trajectory_topic="/cdmp/trajectory", link_distances_topic="/cdmp/link_distances")
            v = view(c)
            while v != COMPLETE and time.monotonic() - t0 < deadline:
                time.sleep(0.1)
                v = view(c)
            return v == COMPLETE, time.monotonic() - t0, v
        finally:
            if c is not None:
                c.close()
            procs.stop_all()


def main(argv: list[str] | None = None) -> int:
    """discovery_stress.py's command line."""
    ap = argparse.ArgumentParser(description=DESCRIPTION)
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--load", type=int, default=0, help="CPU hogs running during the rounds")
    ap.add_argument("--range", default="LOCALHOST", choices=["LOCALHOST", "SUBNET"],
                    help="ROS_AUTOMATIC_DISCOVERY_RANGE of every process")
    ap.add_argument("--deadline", type=float, default=20.0, help="seconds to wait for complete discovery")
    ap.add_argument("--bin", type=Path, default=REPO / "target" / "release" / "cdmp")
    a = ap.parse_args(argv)
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(a.load)]
    missed = 0
    try:
        for r in range(a.rounds):
            ok, t, v = one_round(a.bin, a.deadline, a.range)
            missed += not ok
            print(f"round {r + 1}: {'complete' if ok else 'MISSED'} after {t:.1f} s {'' if ok else v}", flush=True)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    print(f"missed: {missed} of {a.rounds} (range {a.range}, {a.load} CPU hogs, binary {a.bin})")
    return 0


