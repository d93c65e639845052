"""The reaching experiment's steps (see cdmp_experiments.reach.cli for what each measures) and
`run`, which does them in order and returns the summary."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim_bridge.testing import bridge_argv, node_config
from sim_bridge.values import floats

from .board import Board, board_in_sim, board_of_scene, hull_distances
from .common import GOAL, PAPER, ROOT, STRONG_DT, WITH, WITHOUT, Failure, log, strong_factor
from .metrics import Trace, strong_field_at_config, widest_excursion_joint
from .online import OnlinePart, measure_loop_latency
from .plots import plot_distances, plot_strong
from .rig import CpuLoad, Procs, Rig, Session, traj_arrays, trajectory_msg
from .summary import MEASURED_IN_ONLINE, PlanModeResults, plan_summary


@dataclass
class Options:
    """The experiment's settings (reach_e2e.py's flags)."""

    board_kind: str = "sim"          # "sim": calibrated at the node's posture; "scene": the scene's board
    settle: float = 1.0              # time after the motion before measuring [s]
    strong: float = 500.0            # factor of the very strong field in the simulator
    only: str = "all"                # "all" | "online" | "latency"
    cpu_load: int = 0                # CPU-bound processes next to the online part
    contrast: bool = True            # the online contrast run without latency compensation
    latency_trials: int = 30         # loop-latency trials (0 = none)
    online_keys: dict[str, str] | None = None  # node.toml values of the online headline run
    one_off: bool = True             # with the contrast: each loop feature off alone (three more runs)


@dataclass
class UncoupledPlan:
    """1. The node's plan T0 without an obstacle."""

    msg: Any                 # the JointTrajectory
    names: list[str]         # its joints
    times: np.ndarray
    positions: np.ndarray    # points x joints
    status: dict[str, str]

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def _ros_env(domain_id: int) -> dict[str, str]:
    """The environment of the processes started here (and this process's ROS settings)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return env


def _cdmp_bin() -> str:
    cdmp_bin = os.environ.get("CDMP_BIN", str(ROOT / "target" / "release" / "cdmp"))
    if not Path(cdmp_bin).exists():
        raise Failure(f"{cdmp_bin} missing: run launch_scripts/setup.sh (cargo build --release)")
    return cdmp_bin


def wait_ready(rig: Rig, procs: Procs) -> None:
    """The node matched and fed by the bridge's joint states, or Failure."""
    c = rig.c
    if not c.wait_connected(60.0):
        procs.check()
        raise Failure("the node's topics did not match within 60 s")
    if not c.wait_ready(90.0):
        procs.check()
        raise Failure("the node did not get the bridge's /joint_states within 90 s")
    procs.check()
    log("node ready; bridge publishing /joint_states")


def latency_only(ses: Session, opt: Options) -> dict[str, Any]:
    """--only latency: the loop-latency trials alone."""
    ses.procs.stop("node")
    with CpuLoad(opt.cpu_load):
        lat = measure_loop_latency(ses, opt.latency_trials)
    log(f"loop latency: p50 {lat['loop_latency_p50_ms']:.1f} ms, p99 {lat['loop_latency_p99_ms']:.1f} ms, "
        f"max {lat['loop_latency_max_ms']:.1f} ms over {lat['loop_latency_trials']} trials")
    return {**lat, "online_cpu_load_processes": opt.cpu_load}


def uncoupled_plan(ses: Session, s: dict[str, Any]) -> UncoupledPlan:
    """1. The uncoupled plan T0; the live bridge tracks it (no board yet)."""
    from sim_bridge.client import ARM_JOINTS, HOME

    ses.rig.reset_home(ARM_JOINTS, HOME)
    msg, st0, _ = ses.rig.plan()
    tt0, p0 = traj_arrays(msg)
    t0 = UncoupledPlan(msg, list(msg.joint_names), tt0, p0, st0)
    s["node_status_without"] = st0
    s["node_ee_final_without"] = floats(st0["ee_final"]) if "ee_final" in st0 else None
    s["q_goal_rad"] = p0[-1].tolist()
    s["joints"] = t0.names
    log(f"uncoupled plan: {len(msg.points)} points over {t0.duration:.2f} s, status {st0.get('link_coupling')}")
    time.sleep(t0.duration + 0.5)
    return t0


def choose_board(kind: str, t0: UncoupledPlan, s: dict[str, Any]) -> Board:
    """2. One board for node and bridge."""
    board = board_in_sim(t0.positions[-1].tolist(), 0.0137) if kind == "sim" else board_of_scene()
    s["board"] = board
    log(f"board: {board['source']}: position {np.round(board['position'], 4).tolist()}")
    return board


def live_without_and_with(ses: Session, out: Path, board: Board, t0: UncoupledPlan, settle: float,
                          s: dict[str, Any]) -> tuple[dict[str, Trace], Any, dict[str, str]]:
    """3.-4. T0 replayed live with the board (no coupling), then the coupled plan T1 tracked live;
    snapshots. Returns (live records, T1, T1's status values)."""
    from sim_bridge.client import ARM_JOINTS, HOME

    rig = ses.rig
    rig.reset_home(ARM_JOINTS, HOME)
    s["node_status_obstacles"] = rig.publish_board(board)
    rig.snapshot(out / "snapshot_start.png")
    # 3. live replay of T0 with the board (distance without coupling)
    t0.msg.header.stamp.sec, t0.msg.header.stamp.nanosec = 0, 0
    t_send = time.monotonic()
    rig.pub_traj.publish(t0.msg)
    live: dict[str, Trace] = {WITHOUT: rig.record_live(t_send, t0.duration + settle)}
    rig.snapshot(out / "snapshot_without_coupling.png")
    # 4. coupled plan, tracked live
    rig.reset_home(ARM_JOINTS, HOME)
    t1_msg, st1, t_rx = rig.plan()
    tt1, _ = traj_arrays(t1_msg)
    s["node_status_with"] = st1
    log(f"coupled plan: link_coupling={st1.get('link_coupling')}, model distance final "
        f"{st1.get('link_distance_final_m')} m, ee_final {st1.get('ee_final')}")
    live[WITH] = rig.record_live(t_rx, float(tt1[-1]) + settle)
    rig.snapshot(out / "snapshot_with_coupling.png")
    return live, t1_msg, st1


@dataclass
class StrongPlan:
    """6. The node's CDMP under the strong field."""

    times: np.ndarray
    positions: np.ndarray
    status: dict[str, str]
    rollout: dict[str, Any]


def strong_field_node(ses: Session, board: Board, sf: float, settle: float, live: dict[str, Trace],
                      s: dict[str, Any]) -> StrongPlan:
    """6. The node restarted with link_field_factor = ``sf`` at the strong-field plan period: its
    plan T2 tracked live and executed through /sim/execute_rollout."""
    from sim_bridge.client import ARM_JOINTS, HOME

    rig = ses.rig
    ses.procs.stop("node")
    cfg = node_config(ses.logs / "node_strong.toml", link_field_factor=repr(sf), dt_s=repr(STRONG_DT))
    ses.start_node("node_strong", cfg, "the strong-field node")
    rig.reset_home(ARM_JOINTS, HOME)
    rig.publish_board(board)
    t2_msg, st2, t2_rx = rig.plan()
    tt2, p2 = traj_arrays(t2_msg)
    s["node_status_strong"] = st2
    live[f"field x{sf:g} (CDMP)"] = rig.record_live(t2_rx, float(tt2[-1]) + settle)
    return StrongPlan(tt2, p2, st2, rig.rollout(t2_msg, settle))


def reach_model(cdmp_bin: str, board: Board, factor: float, duration: float,
                d: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """`cdmp reach-model` on the same board at the field ``factor``: (summary, trajectory dumps)."""
    b = board
    subprocess.run([cdmp_bin, "reach-model", "--out", str(d), "--config", str(ROOT / "config/robot.toml"),
                    "--board", *[f"{v:.9g}" for v in (*b["position"], *b["orientation"], *b["size"])],
                    "--strong-factor", f"{factor:g}", "--dump-trajectories", "--dump-dt", f"{STRONG_DT:g}",
                    "--duration", f"{duration:g}", "--settle", "1"],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, timeout=120, cwd=str(ROOT))
    return json.loads((d / "summary.json").read_text()), json.loads((d / "trajectories.json").read_text())


def run(out: Path, domain_id: int, opt: Options) -> dict[str, Any]:
    """The whole experiment (or its online or latency part, ``opt.only``); the summary."""
    t_start = time.monotonic()
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    snaps = out / "logs" / "snapshots"
    snaps.mkdir(exist_ok=True)
    env = _ros_env(domain_id)
    cdmp_bin = _cdmp_bin()
    procs = Procs(logs, env)
    rig: Rig | None = None
    s: dict[str, Any] = {"experiment": "reaching with link obstacle avoidance (paper IV-B, Fig. 4a-b), "
                                       "node + pybullet bridge over DDS",
                         "goal_m": list(GOAL), "ros_domain_id": domain_id}
    try:
        log(f"starting the bridge and the node on ROS_DOMAIN_ID={domain_id} (logs in {logs})")
        procs.start("bridge", bridge_argv(scene="empty", extra_args=["--ros-args", "-p", f"snapshot_dir:={snaps}"]))
        procs.start("node", [cdmp_bin, "node", "--config", str(node_config(logs / "node.toml"))])
        rig = Rig(domain_id)
        wait_ready(rig, procs)
        ses = Session(rig, procs, cdmp_bin, logs)
        if opt.only == "latency":
            s.update(latency_only(ses, opt))
        elif opt.only == "online":
            s.update(online_only(ses, out, opt))
        else:
            s.update(plan_and_online(ses, out, opt, s))
        s["wall_time_s"] = round(time.monotonic() - t_start, 1)
        return s
    finally:
        if rig is not None:
            try:
                rig.close()
            except Exception as e:  # noqa: BLE001
                log(f"closing the client: {e}")
        procs.stop_all()


def _online_part(opt: Options, board: Board, t0: UncoupledPlan) -> OnlinePart:
    return OnlinePart(board, t0.names, t0.duration, opt.settle, opt.cpu_load, opt.contrast, opt.latency_trials,
                      dict(opt.online_keys or {}), opt.one_off)


def online_only(ses: Session, out: Path, opt: Options) -> dict[str, Any]:
    """--only online: T0, the board, then the online part alone."""
    s: dict[str, Any] = {}
    t0 = uncoupled_plan(ses, s)
    board = choose_board(opt.board_kind, t0, s)
    online, traces = _online_part(opt, board, t0).run(ses)
    s.update(online)
    for k in ("link_distance_with_m_online", "ee_final_online"):
        s[f"paper_{k}"] = PAPER[k]
    s["measured_in"] = MEASURED_IN_ONLINE
    plot_distances(out / "reach_sim_link_distance.png", traces, {}, opt.strong)
    s["files"] = sorted(p.name for p in out.glob("*.png"))
    return s


def plan_and_online(ses: Session, out: Path, opt: Options, s: dict[str, Any]) -> dict[str, Any]:
    """Steps 1-7 (the default): plan mode without and with coupling, the rollouts, the strong
    field, the online part; the plots. Returns the keys after those ``s`` got on the way."""
    rig, sf, settle = ses.rig, opt.strong, opt.settle
    t0 = uncoupled_plan(ses, s)
    board = choose_board(opt.board_kind, t0, s)
    live, t1_msg, st1 = live_without_and_with(ses, out, board, t0, settle, s)
    # 5. rollouts of T0 and T1 in a fresh world
    r0 = rig.rollout(t0.msg, settle)
    r1 = rig.rollout(t1_msg, settle)
    log(f"rollouts: min link distance without {r0['min_link_distance']:+.4f}, with {r1['min_link_distance']:+.4f} m")
    # 6. strong field: node (CDMP) and reach-model (plain DMP), same board
    sf_config = strong_factor()
    t2 = strong_field_node(ses, board, sf, settle, live, s)
    # 7. online mode (the headline): after the rollouts below (its latency trials replace the board)
    rm, dumps = reach_model(ses.cdmp_bin, board, sf, t0.duration, ses.logs / "reach_model")
    r_dmp = rig.rollout(trajectory_msg(dumps["joints"], dumps["strong_dmp"]), settle)
    r_cdmp_model = rig.rollout(trajectory_msg(dumps["joints"], dumps["strong_cdmp"]), settle)
    extreme: dict[str, Any] = {}
    if sf_config != sf:
        # the config's factor (x1000): the CDMP reference is bounded, the plant cannot follow it
        rmx, dx = reach_model(ses.cdmp_bin, board, sf_config, t0.duration, ses.logs / f"reach_model_x{sf_config:g}")
        rx_c = rig.rollout(trajectory_msg(dx["joints"], dx["strong_cdmp"]), settle)
        rx_d = rig.rollout(trajectory_msg(dx["joints"], dx["strong_dmp"]), settle)
        extreme = strong_field_at_config(sf_config, rmx, dx, rx_c, rx_d)
    log(f"strong field: violations CDMP (node) {t2.rollout['limit_violations']}, CDMP (reach-model) "
        f"{r_cdmp_model['limit_violations']}, plain DMP {r_dmp['limit_violations']}")
    online, traces = _online_part(opt, board, t0).run(ses)
    live.update(traces)
    # replayed per-link distances along the measured rollouts
    replay = {k: (np.arange(len(r["positions"])) * r["dt"], hull_distances(board, r["joints"], r["positions"]))
              for k, r in ((WITHOUT, r0), (WITH, r1))}
    lo, hi = np.array(dumps["lower"]), np.array(dumps["upper"])
    res = plan_summary(PlanModeResults(live, replay, r0, r1, t2.rollout, r_dmp, r_cdmp_model, st1, t2.status, rm,
                                       lo, hi, t0.positions[-1], t2.positions, sf, sf_config, extreme, online))
    # plots
    plot_distances(out / "reach_sim_link_distance.png", live, replay, sf)
    pd, pc = r_dmp["positions"], t2.rollout["positions"]
    w = widest_excursion_joint(lo, hi, pd)
    res["strong_field_plot_joint"] = t0.names[w]
    plot_strong(out / "reach_sim_strong_field.png", t0.names[w], r_dmp["dt"], pc[:, w], pd[:, w],
                float(lo[w]), float(hi[w]), 0.5, (t2.times, t2.positions[:, w]), sf)
    # the kinematic model's view of the same board (capsule model; cdmp reach-model --board)
    shutil.copyfile(ses.logs / "reach_model" / "reach_model_distance.png", out / "reach_model_distance_same_board.png")
    res["files"] = sorted(p.name for p in out.glob("*.png"))
    return res
