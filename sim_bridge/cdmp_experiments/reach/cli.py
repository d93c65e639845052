"""Reaching with link obstacle avoidance (paper IV-B, Fig. 4a-b) end to end, measured in the simulator.

    python launch_scripts/reach_e2e.py --out DIR [--domain-id N] [--board sim|scene]

(after `source launch_scripts/env.sh`; `launch_scripts/reach.sh --out DIR` does both). Starts the sim
bridge (`python -m sim_bridge.node`, live scene "empty") and the cdmp node (`cdmp node`, plan mode) on
one private ROS_DOMAIN_ID, then:

1. Sends the Cartesian goal (0.350, 0.091, 0.853) m on /cdmp/goal_point with no obstacle: the node's
   uncoupled plan T0 (IK inside the limits, CDMP).
2. Places ONE board for node and bridge: by default (`--board sim`) a 12 x 12 x 1 cm board at the
   final pose of the upper arm of T0, perpendicular to the arm's final motion and penetrated by
   1.37 cm by the arm's convex hull *in pybullet* (sim_bridge.scenegen.reaching_board, the procedure
   of config/scenes.toml's reaching board, applied to the node's IK posture; the scene's own board is
   calibrated for the bridge's IK posture, which differs). `--board scene` uses the scene's board as
   it is. The board goes to both on /cdmp/obstacles (one marker).
3. Replays T0 in the live simulation and records /cdmp/link_distances (l_upper_arm): the distance
   without coupling; snapshot (Fig. 4a).
4. Sends the goal again: the node couples its upper-arm capsule model to the board (Eq. 8-12);
   the bridge tracks T1 live; distance with coupling; snapshot (Fig. 4b).
5. T0 and T1 through /sim/execute_rollout (fresh pybullet world, board mirrored): measured joint
   positions, end-effector path, smallest distance over all monitored links, limit violations.
6. A very strong field (`--strong-factor`, default 500 x the link strength): the node restarted with
   `link_field_factor` = that factor plans T2 (CDMP); `cdmp reach-model --board <the same board>
   --strong-factor F --dump-trajectories` gives the plain DMP under the same field (the node never
   publishes an unbounded trajectory). Both run through /sim/execute_rollout, whose hard stops are the
   CDMP limits widened by 0.5 rad: the measured limit violations (physics steps at 1 kHz with a joint
   outside the CDMP limits). At config/robot.toml's `strong_factor` (1000) the CDMP reference is still
   inside the limits but moves at ~110 rad/s and ~7e4 rad/s^2, which computed torque cannot track: the
   measured joints then leave the limits too; that pair (reach-model CDMP and DMP) is executed and
   reported under `strong_field_at_config_factor`.
7. With `--online`: the node restarted in online mode (link coupling from the bridge's live
   /cdmp/link_distances instead of the capsule model), same goal: keys `*_online`.

Writes DIR/summary.json (keys `paper_<name>` next to `<name>` for launch_scripts/report.py; the lists
`deviations_from_paper` and `by_construction`, reach/deviations.py),
DIR/reach_sim_link_distance.png, DIR/reach_sim_strong_field.png, DIR/snapshot_*.png (start, end
without coupling = Fig. 4a, end with coupling = Fig. 4b), DIR/reach_model_distance_same_board.png
(the capsule model's distances to the same board) and DIR/logs/ (process logs, node configs,
reach-model output).
Exit code 0 when everything ran (the numbers are judged by tests/test_reach_e2e.py), 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import tomllib
from pathlib import Path
from types import FrameType

from .common import PAPER, ROOT, Failure, log
from .deviations import by_construction, deviations_from_paper
from .run import Options, run


def parse_keys(text: str) -> dict[str, str]:
    """``"horizon_s=0.2,react_to_distances=false"`` -> {"horizon_s": "0.2", ...} (node.toml values)."""
    return dict(kv.split("=", 1) for kv in text.split(",") if kv)


def main(argv: list[str] | None = None) -> int:
    """reach_e2e.py's command line; exit code 0 when everything ran, 1 otherwise."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: env, else 100 + pid %% 100)")
    ap.add_argument("--board", choices=("sim", "scene"), default="sim")
    ap.add_argument("--settle", type=float, default=1.0, help="time after the motion before measuring [s]")
    ap.add_argument("--online", action="store_true", help="(kept for old command lines: the online loop always runs)")
    ap.add_argument("--only", choices=("all", "online", "latency"), default="all",
                    help="online: only the online closed loop (with its contrast and latency trials); "
                         "latency: only the loop-latency trials (launch_scripts/bench_loop_latency.sh)")
    ap.add_argument("--cpu-load", type=int, default=0, metavar="N",
                    help="run the online part next to N CPU-bound processes (robustness under load)")
    ap.add_argument("--no-contrast", action="store_true",
                    help="skip the online contrast run without latency compensation")
    ap.add_argument("--no-one-off", action="store_true",
                    help="skip the three online runs with one loop feature off each (latency compensation, "
                         "link damping, segment stamps)")
    ap.add_argument("--online-keys", default="", metavar="K=V,...",
                    help="node.toml values for the online headline run, e.g. horizon_s=0.2 (experiments)")
    ap.add_argument("--latency-trials", type=int, default=30, metavar="N",
                    help="loop-latency trials (board appearing at rest; 0 = none)")
    ap.add_argument("--strong-factor", type=float, default=500.0,
                    help="factor of the very strong field in the simulator (default 500: at robot.toml's 1000 the "
                         "CDMP reference stays inside but is too fast for the plant; that case is reported too)")
    a = ap.parse_args(argv)
    domain = a.domain_id if a.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID") or 100 + os.getpid() % 100)
    out = a.out.resolve()
    out.mkdir(parents=True, exist_ok=True)

    def on_term(signum: int, _frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, on_term)
    try:
        keys = parse_keys(a.online_keys)
        s = run(out, domain, Options(a.board, a.settle, a.strong_factor, a.only, a.cpu_load, not a.no_contrast,
                                     a.latency_trials, keys, not a.no_one_off))
    except Failure as e:
        log(f"FAILED: {e}")
        return 1
    robot = tomllib.loads((ROOT / "config" / "robot.toml").read_text())
    node = tomllib.loads((ROOT / "config" / "node.toml").read_text())
    node.setdefault("online", {}).update(parse_keys(a.online_keys))  # the headline run's values
    if a.only != "latency":
        s["deviations_from_paper"] = deviations_from_paper(robot, node, s)
        s["by_construction"] = by_construction(robot, s)
    (out / "summary.json").write_text(json.dumps(s, indent=2) + "\n")
    shown = ("link_distance_without_m", "link_distance_with_m", "ee_final", "strong_field_cdmp_violations",
            "strong_field_dmp_violations") if a.only == "all" else ()
    if a.only != "latency":
        log(f"online closed loop: final distance {s['link_distance_with_m_online']:+.4f} m (paper "
            f"{PAPER['link_distance_with_m']:+.4f}), ripple {s['online_ripple_m']}, "
            f"stale events {s['online_stale_events']}")
    for k in shown:
        log(f"{k}: ours {s[k]}, paper {s['paper_' + k]}")
    log(f"wrote {out / 'summary.json'} ({s['wall_time_s']} s)")
    return 0
