"""The simulated robot (the iCub, or any URDF arm): pybullet (DIRECT by default), fixed base,
REP-103 world frame.

* The URDF is the one of sim_bridge.robots.ensure_urdf (the cleaned iCub, a prepared
  pybullet_data copy, or the configured file as it is), loaded with URDF_USE_INERTIA_FROM_FILE
  (else the mass matrix is off by ~10 %). ``robot.base_link`` is placed at ``robot.base_position`` /
  ``robot.base_yaw`` (loadURDF's basePosition is the URDF root's frame, not the base's inertial frame).
* Joint and link damping zeroed (model and plant agree), default velocity motors disabled: every
  movable joint is torque controlled. The active joints follow the reference; all others are held at
  home under the same computed-torque law (control.py).
* Hard joint stops of the active joints = CDMP limits widened by ``joint_stop_margin``, so that limit
  violations of an unbounded DMP happen and are measured. ``Plant.joint_stops`` reports them.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import ConfigError, RobotConfig
from .robots import ensure_urdf, link_offset


@contextmanager
def quiet_stdio() -> Iterator[None]:
    """Silence C-level stdout/stderr (pybullet's b3Warning/b3Printf noise) for the block."""
    if os.environ.get("SIM_BRIDGE_VERBOSE_PYBULLET") == "1":
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


with quiet_stdio():  # "pybullet build time: ..." on import
    import pybullet as pb


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def root_pose(cfg: RobotConfig, urdf: Path) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """World pose (position, quaternion x y z w) of the URDF root frame that puts ``robot.base_link``
    at ``robot.base_position`` / ``robot.base_yaw``. Exactly the configured pose when base_link is the
    root or sits on it through identity joints (the iCub's world -> root_link, a prepared copy's
    world -> panda_link0); else the configured pose times the inverse of the root -> base_link
    transform at home, which must be a rotation about z (pybullet's inverse dynamics takes gravity
    along the base's z axis)."""
    target_p, target_o = tuple(cfg.base_position), yaw_quaternion(cfg.base_yaw)
    R, p = link_offset(urdf, cfg.base_link, cfg.home, cfg.active_joints)
    if np.array_equal(R, np.eye(3)) and not p.any():
        return target_p, target_o  # type: ignore[return-value]
    if abs(R[2, 2] - 1.0) > 1e-12:
        raise ConfigError(f"robot.base_link = {cfg.base_link!r}: its frame is tilted against the URDF root's "
                          "(only rotations about z are supported: the base stays upright)")
    off_o = yaw_quaternion(math.atan2(R[1, 0], R[0, 0]))
    inv_p, inv_o = pb.invertTransform(p.tolist(), off_o)
    pos, orn = pb.multiplyTransforms(target_p, target_o, inv_p, inv_o)
    return tuple(pos), tuple(orn)


@dataclass(frozen=True)
class JointStop:
    joint: str
    cdmp_lower: float
    cdmp_upper: float
    stop_lower: float
    stop_upper: float


class Plant:
    """One pybullet world holding the robot. All calls go to this instance's own physics client."""

    def __init__(self, cfg: RobotConfig, gui: bool = False) -> None:
        self.cfg = cfg
        self.dt = cfg.dt
        urdf = ensure_urdf(cfg)
        self.urdf = urdf
        self.base_position, self.base_orientation = root_pose(cfg, urdf)
        with quiet_stdio():
            self.cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.cid < 0:
            raise RuntimeError("pybullet: could not connect")
        c = self.cid
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(self.dt, physicsClientId=c)
        pb.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=c)
        with quiet_stdio():
            self.robot = pb.loadURDF(str(urdf), basePosition=self.base_position,
                                     baseOrientation=self.base_orientation, useFixedBase=True,
                                     flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        self.joint_index: dict[str, int] = {}
        base_name = pb.getBodyInfo(self.robot, physicsClientId=c)[0].decode()
        self.link_index: dict[str, int] = {"world": -1, base_name: -1}
        # pybullet reports the base at its inertial frame: the base link's frame in it
        inertial = pb.getDynamicsInfo(self.robot, -1, physicsClientId=c)
        self._base_inertial: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        if any(inertial[3]) or tuple(inertial[4]) != (0.0, 0.0, 0.0, 1.0):
            self._base_inertial = pb.invertTransform(inertial[3], inertial[4])
        self.movable: list[int] = []          # pybullet joint indices of movable joints, in DoF order
        self.movable_names: list[str] = []
        self.urdf_limits: dict[str, tuple[float, float]] = {}
        for j in range(pb.getNumJoints(self.robot, physicsClientId=c)):
            info = pb.getJointInfo(self.robot, j, physicsClientId=c)
            name, jtype, link = info[1].decode(), info[2], info[12].decode()
            self.joint_index[name] = j
            self.link_index[link] = j
            if jtype in (pb.JOINT_REVOLUTE, pb.JOINT_PRISMATIC):
                self.movable.append(j)
                self.movable_names.append(name)
                self.urdf_limits[name] = (float(info[8]), float(info[9]))
        self.dof = len(self.movable)
        self.dof_of = {n: i for i, n in enumerate(self.movable_names)}
        for jn in cfg.active_joints:
            if jn not in self.dof_of:
                raise ConfigError(f"robot.active_joints: {jn!r} is not a movable joint of {cfg.model} ({urdf})")
        for l in (cfg.end_effector, *cfg.monitored_links):
            if l not in self.link_index:
                raise ConfigError(f"robot config: link {l!r} (robot.end_effector / robot.monitored_links) "
                                  f"is not in {urdf}")
        self.active_dofs = np.array([self.dof_of[j] for j in cfg.active_joints], dtype=int)
        self.ee_link = self.link_index[cfg.end_effector]
        self.home = np.array([cfg.home_of(n) for n in self.movable_names])

        # zero damping everywhere, disable the default velocity motors
        for link in range(-1, pb.getNumJoints(self.robot, physicsClientId=c)):
            pb.changeDynamics(self.robot, link, linearDamping=0.0, angularDamping=0.0,
                              jointDamping=0.0, physicsClientId=c)
        pb.setJointMotorControlArray(self.robot, self.movable, pb.VELOCITY_CONTROL,
                                     forces=[0.0] * self.dof, physicsClientId=c)
        # widened hard stops of the active joints
        self.joint_stops: list[JointStop] = []
        m = cfg.joint_stop_margin
        for jn in cfg.active_joints:
            lo, hi = cfg.limits.get(jn, self.urdf_limits[jn])
            slo, shi = lo - m, hi + m
            pb.changeDynamics(self.robot, self.joint_index[jn], jointLowerLimit=slo, jointUpperLimit=shi,
                              physicsClientId=c)
            self.joint_stops.append(JointStop(jn, lo, hi, slo, shi))
        self.cdmp_lower = np.array([s.cdmp_lower for s in self.joint_stops])
        self.cdmp_upper = np.array([s.cdmp_upper for s in self.joint_stops])
        # the robot collides with nothing (no self collision, obstacles are measured, not touched);
        # getClosestPoints ignores these masks
        for link in range(-1, pb.getNumJoints(self.robot, physicsClientId=c)):
            pb.setCollisionFilterGroupMask(self.robot, link, 0, 0, physicsClientId=c)
        self.reset(self.home)
        with quiet_stdio():  # the first dynamics/Jacobian calls print "axis of motion not a unit axis"
            self.mass_matrix(self.home)
            self.bias(self.home, np.zeros(self.dof))
            self.jacobian_active(self.home)

    # -- state -------------------------------------------------------------------------------
    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Set all movable joints (length ``dof``) to ``q`` (and ``dq``, default 0)."""
        dq = np.zeros(self.dof) if dq is None else dq
        for i, j in enumerate(self.movable):
            pb.resetJointState(self.robot, j, float(q[i]), float(dq[i]), physicsClientId=self.cid)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) of all movable joints, length ``dof``."""
        s = pb.getJointStates(self.robot, self.movable, physicsClientId=self.cid)
        return np.array([x[0] for x in s]), np.array([x[1] for x in s])

    def full_from_active(self, q_active: Sequence[float] | np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        q = (self.home if base is None else base).copy()
        q[self.active_dofs] = np.asarray(q_active, dtype=float)
        return q

    # -- dynamics ----------------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return np.array(pb.calculateMassMatrix(self.robot, q.tolist(), physicsClientId=self.cid))

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """h(q, dq): Coriolis, centrifugal and gravity torques (inverse dynamics at zero acceleration)."""
        return np.asarray(pb.calculateInverseDynamics(self.robot, q.tolist(), dq.tolist(),
                                                      [0.0] * self.dof, physicsClientId=self.cid))

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """M(q) qdd + h(q, dq) (recursive Newton-Euler)."""
        return np.array(pb.calculateInverseDynamics(self.robot, q.tolist(), dq.tolist(), qdd.tolist(),
                                                    physicsClientId=self.cid))

    def apply_torques(self, tau: np.ndarray) -> None:
        pb.setJointMotorControlArray(self.robot, self.movable, pb.TORQUE_CONTROL, forces=tau.tolist(),
                                     physicsClientId=self.cid)

    def step(self) -> None:
        pb.stepSimulation(physicsClientId=self.cid)

    # -- kinematics --------------------------------------------------------------------------
    def link_pose(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and quaternion (x, y, z, w) of a link's URDF frame (current state)."""
        if link == -1:
            p, o = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.cid)
            if self._base_inertial is not None:   # inertial frame -> the base link's own frame
                p, o = pb.multiplyTransforms(p, o, *self._base_inertial)
            return np.array(p), np.array(o)
        s = pb.getLinkState(self.robot, link, computeForwardKinematics=True, physicsClientId=self.cid)
        return np.array(s[4]), np.array(s[5])

    def ee_position(self) -> np.ndarray:
        return self.link_pose(self.ee_link)[0]

    def fk(self, q: np.ndarray, link: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pose of ``link`` (default end effector) at posture q (all movable joints); leaves q set."""
        self.reset(q)
        return self.link_pose(self.ee_link if link is None else link)

    def jacobian_active(self, q: np.ndarray, link: int | None = None) -> np.ndarray:
        """3 x n_active position Jacobian of a link frame origin, world frame, at posture q."""
        link = self.ee_link if link is None else link
        jl, _ = pb.calculateJacobian(self.robot, link, [0.0, 0.0, 0.0], q.tolist(), [0.0] * self.dof,
                                     [0.0] * self.dof, physicsClientId=self.cid)
        R = np.array(pb.getMatrixFromQuaternion(self.base_orientation)).reshape(3, 3)
        return (R @ np.asarray(jl))[:, self.active_dofs]

    def ik(self, target: Sequence[float], q0: np.ndarray | None = None, iters: int = 300,
           tol: float = 1e-5, damping: float = 1e-3, limit_margin: float = 0.02) -> tuple[np.ndarray, float]:
        """Damped least-squares position IK of the end effector over the active joints, kept inside the
        CDMP limits shrunk by ``limit_margin``. Returns (q of all movable joints, final error [m])."""
        q = (self.home if q0 is None else q0).copy()
        lo, hi = self.cdmp_lower + limit_margin, self.cdmp_upper - limit_margin
        t = np.asarray(target, dtype=float)
        err = math.inf
        for _ in range(iters):
            x = self.fk(q)[0]
            e = t - x
            err = float(np.linalg.norm(e))
            if err < tol:
                break
            J = self.jacobian_active(q)
            dqa = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(3), e)
            qa = np.clip(q[self.active_dofs] + dqa, lo, hi)
            q[self.active_dofs] = qa
        self.reset(q)
        return q, err

    def close(self) -> None:
        if self.cid >= 0:
            try:
                pb.disconnect(physicsClientId=self.cid)
            except pb.error:
                pass
            self.cid = -1

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
