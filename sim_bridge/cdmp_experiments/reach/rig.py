"""The ROS side of the reaching experiment: the cdmp client plus what the experiment needs from
the bridge (its services, joint states and link distances), trajectories to and from messages,
and the processes and CPU load it runs next to."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from sim_bridge.testing import Processes, WaitTimeout, wait_for
from sim_bridge.values import nanoseconds, seconds

from .board import Board, board_marker
from .common import BOARD_OID, GOAL, LINK, Failure

# a record of the live link distance: (times since its start [s], l_upper_arm distances [m])
Trace = tuple[np.ndarray, np.ndarray]


def wait(pred: Callable[[], Any], timeout: float, what: str, interval: float = 0.02) -> Any:
    """``sim_bridge.testing.wait_for``, failing the experiment with a Failure."""
    try:
        return wait_for(pred, timeout, what, interval)
    except WaitTimeout as e:
        raise Failure(str(e)) from None


class Procs(Processes):
    """``sim_bridge.testing.Processes`` whose ``check`` fails the experiment with a Failure."""

    def check(self) -> None:
        try:
            super().check()
        except RuntimeError as e:
            raise Failure(str(e)) from None


class Rig:
    """The cdmp_client plus what the experiment needs from the bridge."""

    def __init__(self, domain_id: int) -> None:
        from cdmp_msgs.msg import LinkDistanceArray
        from cdmp_msgs.srv import ExecuteRollout
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory

        from sim_bridge.client import CdmpClient

        self.c = CdmpClient(domain_id=domain_id, name="reach_e2e")
        n = self.c.node
        # every sample: (receive time [monotonic s], header stamp [ns, system clock], {link: distance})
        self.samples: list[tuple[float, int, dict[str, float]]] = []
        self.q: dict[str, float] = {}
        self.q_time = 0.0
        n.create_subscription(LinkDistanceArray, "/cdmp/link_distances", self._on_ld, 50)
        n.create_subscription(JointState, "/joint_states", self._on_js, 10)
        self.pub_traj = n.create_publisher(JointTrajectory, "/cdmp/trajectory",
                                           QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.srv_reset = n.create_client(Trigger, "/sim/reset")
        self.srv_snapshot = n.create_client(Trigger, "/sim/snapshot")
        self.srv_rollout = n.create_client(ExecuteRollout, "/sim/execute_rollout")
        self.Trigger, self.ExecuteRollout = Trigger, ExecuteRollout

    def _on_ld(self, msg: Any) -> None:
        now = time.monotonic()
        d = {x.link_name: float(x.distance) for x in msg.distances if x.obstacle_id == BOARD_OID}
        self.samples.append((now, nanoseconds(msg.header.stamp), d))

    def _on_js(self, msg: Any) -> None:
        self.q = dict(zip(msg.name, msg.position))
        self.q_time = time.monotonic()

    def close(self) -> None:
        self.c.close()

    def call(self, client: Any, req: Any, timeout: float) -> Any:
        if not client.wait_for_service(timeout_sec=timeout):
            raise Failure(f"service {client.srv_name} not available within {timeout} s")
        fut = client.call_async(req)
        wait(fut.done, timeout, f"reply of {client.srv_name}")
        return fut.result()

    def active_q(self, names: list[str]) -> np.ndarray | None:
        if not self.q or time.monotonic() - self.q_time > 0.5:
            return None
        return np.array([self.q.get(j, math.nan) for j in names])

    def reset_home(self, names: list[str], home: list[float], settle: float = 0.3) -> None:
        r = self.call(self.srv_reset, self.Trigger.Request(), 20.0)
        if not r.success:
            raise Failure(f"/sim/reset: {r.message}")
        h = np.array(home)

        def at_home() -> bool:
            q = self.active_q(names)
            return q is not None and bool(np.all(np.abs(q - h) < 1e-3))

        wait(at_home, 10.0, "/joint_states at home after /sim/reset")
        time.sleep(settle)  # the node's start state: fresh joint states at home

    def snapshot(self, dest: Path) -> Path:
        r = self.call(self.srv_snapshot, self.Trigger.Request(), 30.0)
        if not r.success:
            raise Failure(f"/sim/snapshot: {r.message}")
        shutil.copyfile(r.message, dest)
        return dest

    def publish_board(self, board: Board, timeout: float = 15.0) -> dict[str, str]:
        st = self.c.wait_status(self.c.publish_markers([board_marker(board)]), timeout=timeout)
        if st is None or not st.accepted:
            raise Failure(f"node did not accept the board marker: {st}")
        n0 = len(self.samples)
        wait(lambda: any(LINK in d for _, _, d in self.samples[n0:]), timeout,
             f"the bridge's /cdmp/link_distances for {BOARD_OID}")
        return dict(st.values)

    def plan(self, timeout: float = 20.0) -> tuple[Any, dict[str, str], float]:
        """Goal point -> (trajectory, status values, receive time)."""
        n0 = len(self.c.trajectories)
        st = self.c.wait_status(self.c.publish_goal_point(*GOAL), timeout=timeout)
        if st is None or not st.accepted:
            raise Failure(f"goal point {GOAL} not accepted: {st}")
        if not self.c.wait_until(lambda: len(self.c.trajectories) > n0, timeout):
            raise Failure("no /cdmp/trajectory after the accepted goal point")
        t_rx, msg = self.c.trajectories[n0]
        return msg, dict(st.values), float(t_rx)

    def record_live(self, t0: float, duration: float) -> Trace:
        """(times since t0, l_upper_arm distances) of /cdmp/link_distances between t0 and t0 + duration
        (monotonic s), each sample at the instant it was taken in the bridge (its header stamp on the
        system clock, same host), not when this process got to it."""
        end = t0 + duration
        wait(lambda: time.monotonic() >= end, duration + 5.0, "the end of the live motion")
        off = time.time_ns() - time.monotonic_ns()
        rows = [(t, d[LINK]) for t, d in (((stamp - off) / 1e9 - t0, d) for _, stamp, d in list(self.samples))
                if 0.0 <= t <= duration and LINK in d]
        if len(rows) < 10:
            raise Failure(f"only {len(rows)} /cdmp/link_distances samples of {LINK} during the live motion")
        a = np.array(rows)
        return a[:, 0], a[:, 1]

    def rollout(self, traj: Any, settle: float, stride: int = 10) -> dict[str, Any]:
        req = self.ExecuteRollout.Request()
        req.scene, req.trajectory, req.settle_time = "empty", traj, float(settle)
        req.sample_stride, req.release_ball = stride, False
        r = self.call(self.srv_rollout, req, 120.0)
        if not r.success:
            raise Failure(f"/sim/execute_rollout: {r.message}")
        n = len(r.joint_names)
        return {"dt": r.dt, "joints": list(r.joint_names),
                "positions": np.array(r.positions).reshape(-1, n),
                "ee_path": np.array([[p.x, p.y, p.z] for p in r.ee_path]),
                "min_link_distance": r.min_link_distance, "limit_violations": int(r.limit_violations),
                "max_limit_violation": r.max_limit_violation, "tracking_rmse": r.tracking_rmse,
                "wall_time": r.wall_time, "sim_time": r.sim_time}


def trajectory_msg(names: list[str], d: dict[str, Any]) -> Any:
    """A JointTrajectory of ``names`` from a dump of `cdmp reach-model --dump-trajectories`
    (times, positions, velocities, accelerations)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    m = JointTrajectory()
    m.joint_names = list(names)
    for t, p, v, a in zip(d["times"], d["positions"], d["velocities"], d["accelerations"]):
        ns = int(round(t * 1e9))
        m.points.append(JointTrajectoryPoint(positions=[float(x) for x in p], velocities=[float(x) for x in v],
                                             accelerations=[float(x) for x in a],
                                             time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
    return m


def traj_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], positions (points x joints)) of a JointTrajectory."""
    t = np.array([seconds(p.time_from_start) for p in msg.points])
    return t, np.array([list(p.positions) for p in msg.points])


class CpuLoad:
    """``n`` CPU-bound processes (``while True: pass``) for the lifetime of the context."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.procs: list[subprocess.Popen[bytes]] = []

    def __enter__(self) -> CpuLoad:
        for _ in range(self.n):
            self.procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait(5.0)


class Session:
    """The running experiment: the rig, its processes, the cdmp binary and the log folder."""

    def __init__(self, rig: Rig, procs: Procs, cdmp_bin: str, logs: Path) -> None:
        self.rig, self.procs, self.cdmp_bin, self.logs = rig, procs, cdmp_bin, logs

    def start_node(self, name: str, config: Path, what: str) -> str:
        """Starts `cdmp node --config config` as process ``name`` and waits until it is connected and
        has the bridge's joint states; Failure naming ``what`` otherwise."""
        self.procs.start(name, [self.cdmp_bin, "node", "--config", str(config)])
        if not self.rig.c.wait_connected(60.0) or not self.rig.c.wait_ready(60.0):
            self.procs.check()
            raise Failure(f"{what} did not come up")
        return name
