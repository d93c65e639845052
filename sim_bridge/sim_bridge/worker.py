"""Rollouts in a separate process (own pybullet world, own core): the live simulation of the node
keeps real time while a rollout runs as fast as the second core allows. Plain data over a Pipe."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from .config import ObstacleSpec
from .control import JointTrajectoryData
from .rollout import RolloutResult


@dataclass
class RolloutJob:
    scene: str
    traj: JointTrajectoryData
    settle_time: float
    sample_stride: int
    release_ball: bool
    extra_obstacles: list[ObstacleSpec]


def _serve(conn: Connection, robot_path: str, scenes_path: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent decides when we stop
    from .config import load_robot, load_scenes
    from .rollout import Simulation, execute_rollout

    sim = Simulation(load_robot(robot_path), load_scenes(scenes_path))
    conn.send("ready")
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            break
        if job is None:
            break
        try:
            res: Any = execute_rollout(sim, job.scene, job.traj, job.settle_time, job.sample_stride,
                                       job.release_ball, job.extra_obstacles)
        except Exception as e:  # noqa: BLE001 - reported to the caller
            res = RolloutResult(False, f"rollout failed: {type(e).__name__}: {e}")
        conn.send(res)
    sim.close()


class RolloutWorker:
    """A child process running ``execute_rollout`` jobs one at a time (restarted if it dies)."""

    def __init__(self, robot_path: str, scenes_path: str) -> None:
        self.robot_path, self.scenes_path = robot_path, scenes_path
        self._lock = threading.Lock()
        self._proc: mp.process.BaseProcess | None = None
        self._conn: Connection | None = None
        self._start()

    def _start(self) -> None:
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self.robot_path, self.scenes_path),
                                 name="sim_bridge_rollouts", daemon=True)
        self._proc.start()
        child.close()
        self._conn = parent
        if not parent.poll(60.0) or parent.recv() != "ready":
            raise RuntimeError("rollout worker did not start within 60 s")

    def run(self, job: RolloutJob, timeout: float) -> RolloutResult:
        with self._lock:
            if self._proc is None or not self._proc.is_alive():
                self._start()
            assert self._conn is not None
            try:
                self._conn.send(job)
                if not self._conn.poll(timeout):
                    self._kill()
                    return RolloutResult(False, f"rollout timed out after {timeout:.1f} s (worker restarted)")
                return self._conn.recv()
            except (EOFError, OSError, BrokenPipeError) as e:
                self._kill()
                return RolloutResult(False, f"rollout worker died: {e} (restarted on the next call)")

    def _kill(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            self._proc.kill()
            self._proc.join(2.0)
        self._proc = None

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                try:
                    self._conn.send(None)
                except (OSError, BrokenPipeError):
                    pass
            if self._proc is not None:
                self._proc.join(3.0)
                if self._proc.is_alive() and self._proc.pid is not None:
                    os.kill(self._proc.pid, signal.SIGKILL)
                    self._proc.join(1.0)
            self._proc = None
