"""The online closed loop of the reaching experiment (the node's link coupling from the bridge's
live distances) and the loop latency, stimulus to response."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim_bridge.testing import node_config
from sim_bridge.values import nanoseconds, seconds

from .board import Board, board_marker, board_near_home, ee_of
from .common import GOAL, LINK, ONLINE, ONLINE_RAW, Failure, link_influence, log, lower_of, upper_of
from .metrics import Trace, latency_stats, online_result, online_summary
from .rig import CpuLoad, Session, wait

# the contrast run: distances as measured, no reaction to samples, segments started on receipt
UNCOMPENSATED = {"latency_compensation": "false", "react_to_distances": "false", "stamp_segments": "false"}
# the loop's features one at a time (issue 28 item 5): (tag, label, the one node.toml value changed)
ONE_OFF = (
    ("online_no_latency_compensation", "online, only latency compensation off", {"latency_compensation": "false"}),
    ("online_no_damping", "online, only the link damping off (the paper's pure field)", {"link_damping": "0.0"}),
    ("online_no_stamping", "online, only segment stamps off (start on receipt)", {"stamp_segments": "false"}),
)


def start_online_node(ses: Session, tag: str, keys: dict[str, str]) -> str:
    """The node in online mode with the node.toml values ``keys``, as process ``node_<tag>``."""
    name = f"node_{tag}"
    cfg = node_config(ses.logs / f"{name}.toml", mode='"online"', **keys)
    return ses.start_node(name, cfg, f"the online-mode node ({tag})")


def online_reach(ses: Session, board: Board, names: list[str], duration: float, settle: float, tag: str,
                 keys: dict[str, str]) -> dict[str, Any]:
    """The node in online mode (link coupling from the bridge's live distances), the reaching goal:
    what the bridge measured, the node's counts and every streamed point checked."""
    from sim_bridge.client import ARM_JOINTS, HOME

    rig, c = ses.rig, ses.rig.c
    node = start_online_node(ses, tag, keys)
    try:
        rig.reset_home(ARM_JOINTS, HOME)
        rig.publish_board(board)
        n_st = len(c.statuses)
        n_tr = len(c.trajectories)
        st_on = c.wait_status(c.publish_goal_point(*GOAL), timeout=10.0, final=False)
        if st_on is None or not st_on.accepted:
            raise Failure(f"online goal point not accepted: {st_on}")
        if st_on.values.get("link_coupling") != "on":
            raise Failure(f"the online motion started without link coupling (no fresh bridge distances): {st_on}")
        # the motion starts with its first segment (a new node's first sample can come late)
        wait(lambda: len(c.trajectories) > n_tr, 10.0, "the first segment of the online motion")
        t_go = c.trajectories[n_tr][0]
        fin = wait(lambda: next((x for x in c.statuses[n_st:] if x.values.get("online") == "finished"), None),
                   duration + 15.0, "the online motion to finish")
        t_on, d_on = rig.record_live(t_go, max(time.monotonic() - t_go, duration) + settle)
        wait(lambda: rig.active_q(names) is not None, 5.0, "final /joint_states")
        qf = rig.active_q(names)
        assert qf is not None
        segs = [(t, m) for t, m in c.trajectories[n_tr:]]
        # every streamed segment (receive time, stamp, points) and the live distances, for diagnostics
        (ses.logs / f"{tag}_segments.json").write_text(json.dumps({
            "t_go": t_go, "offset_ns": time.time_ns() - time.monotonic_ns(),
            "segments": [{"rx": t, "stamp_ns": nanoseconds(m.header.stamp),
                          "t": [seconds(p.time_from_start) for p in m.points],
                          "q": [list(p.positions) for p in m.points]} for t, m in segs],
            "distances": [[float(x), float(y)] for x, y in zip(t_on, d_on)]}))
        pts = np.array([list(p.positions) for _, m in segs for p in m.points])
        lo_c, hi_c = np.array(lower_of(names)), np.array(upper_of(names))
        return online_result((t_on, d_on), fin.values, [t for t, _ in segs], pts, lo_c, hi_c, ee_of(names, qf),
                             keys, link_influence())
    finally:
        ses.procs.stop(node)


def measure_loop_latency(ses: Session, trials: int, clearance: float = 0.005) -> dict[str, Any]:
    """Loop latency, stimulus to response: the arm at rest at home under a running online motion
    (goal = home, so its segments are constant); a board appears ``clearance`` inside the link's
    influence zone. From the stamp of the bridge's first distance sample with the board in the zone
    (the simulated instant, on the system clock) to the arrival of the first segment whose points
    react to it (a nonzero acceleration), received here on the same host as the bridge."""
    from visualization_msgs.msg import Marker

    from sim_bridge.client import ARM_JOINTS, HOME

    rig, c = ses.rig, ses.rig.c
    influence = link_influence()
    board = board_near_home(clearance)
    node = start_online_node(ses, "latency", {"duration_s": "0.5"})
    off = time.time_ns() - time.monotonic_ns()     # system clock - monotonic clock [ns]
    lat: list[float] = []
    missed = 0
    try:
        for i in range(trials):
            # every trial from home at rest, so that the board is `clearance` away and the
            # segments before the stimulus are constant (zero accelerations)
            rig.reset_home(ARM_JOINTS, HOME, settle=0.05)
            n_st, n_tr = len(c.statuses), len(c.trajectories)
            st = c.wait_status(c.publish_goal(ARM_JOINTS, list(HOME)), timeout=5.0, final=False)
            if st is None or not st.accepted:
                raise Failure(f"latency trial {i}: goal not accepted: {st}")
            wait(lambda: len(c.trajectories) > n_tr, 5.0, "the first segment of the latency trial")
            n_s = len(rig.samples)
            rig.publish_board(board)
            (k_s,) = wait(lambda: next(((k,) for k in range(n_s, len(rig.samples))
                                        if rig.samples[k][2].get(LINK, math.inf) < influence), None),
                          5.0, "a distance sample with the board inside the influence zone")
            stamp = rig.samples[k_s][1]
            ms = wait(lambda: _response_ms(c.trajectories[n_tr:], stamp, off),
                      5.0, "a segment reacting to the board")[0]
            lat.append(ms)
            m = board_marker(board)
            m.action = Marker.DELETE
            st = c.wait_status(c.publish_markers([m]), timeout=5.0)
            if st is None or not st.accepted:
                raise Failure(f"latency trial {i}: board delete not accepted: {st}")
            if not c.wait_until(lambda: any(x.values.get("online") == "finished"
                                            for x in c.statuses[n_st:]), 5.0):
                missed += 1
    finally:
        ses.procs.stop(node)
    return latency_stats(lat, missed, board["source"])


def _response_ms(segments: list[tuple[float, Any]], stamp_ns: int, offset_ns: int) -> tuple[float] | None:
    """(ms from the stimulus' stamp to the arrival of the first segment after it with a nonzero
    acceleration,) or None; ``offset_ns`` = system clock - monotonic clock."""
    for t_rx, m in segments:
        rx_ns = int(t_rx * 1e9) + offset_ns
        if rx_ns > stamp_ns and any(abs(a) > 1e-9 for p in m.points for a in p.accelerations):
            return ((rx_ns - stamp_ns) / 1e6,)
    return None


@dataclass
class OnlinePart:
    """7. The headline: the node in online mode, its link coupling from the bridge's live
    distances (closed loop), the contrast without latency compensation, the loop latency; all next
    to ``cpu_load`` CPU-bound processes."""

    board: Board
    names: list[str]
    duration: float
    settle: float
    cpu_load: int = 0
    contrast: bool = True
    latency_trials: int = 30
    online_keys: dict[str, str] = field(default_factory=dict)
    one_off: bool = True

    def run(self, ses: Session) -> tuple[dict[str, Any], dict[str, Trace]]:
        """(summary keys, live traces by label); stops the plan-mode nodes first."""
        for name in ("node", "node_strong"):
            ses.procs.stop(name)
        res: dict[str, Any] = {"online_cpu_load_processes": self.cpu_load}
        traces: dict[str, Trace] = {}
        runs = [("online", ONLINE, dict(self.online_keys))]
        if self.contrast:
            runs.append(("online_uncompensated", ONLINE_RAW, dict(UNCOMPENSATED)))
            if self.one_off:
                runs += [(tag, label, {**self.online_keys, **keys}) for tag, label, keys in ONE_OFF]
        with CpuLoad(self.cpu_load):
            for tag, label, keys in runs:
                r = online_reach(ses, self.board, self.names, self.duration, self.settle, tag, keys)
                traces[label] = r.pop("trace")
                res[tag] = r
                log(f"{label}: final {r['link_distance_m']:+.4f} m, min {r['link_distance_min_m']:+.4f} m, "
                    f"ripple {r['ripple_m']}, stale events {r['stale_events']}, ee error {r['ee_error_m']:.4f} m, "
                    f"{r['points_outside_limits']} of {r['points']} points outside")
            if self.latency_trials > 0:
                lat = measure_loop_latency(ses, self.latency_trials)
                res.update(lat)
                log(f"loop latency: p50 {lat['loop_latency_p50_ms']:.1f} ms, p99 "
                    f"{lat['loop_latency_p99_ms']:.1f} ms over {lat['loop_latency_trials']} trials")
        res.update(online_summary(res, self.contrast))
        return res, traces
