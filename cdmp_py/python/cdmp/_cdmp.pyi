"""Type stubs of the native module `cdmp._cdmp` (re-exported by `cdmp`)."""
from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

FloatArray: TypeAlias = NDArray[np.float64]
Limits: TypeAlias = tuple[ArrayLike, ArrayLike]
# a Python coupling: (t [s], y [rad], dy [rad/s]) -> joint accelerations [rad/s^2], one per DoF
CouplingFn: TypeAlias = Callable[[float, FloatArray, FloatArray], ArrayLike]
CouplingTerm: TypeAlias = ConstantCoupling | SphereField | BoxField | CouplingFn
CouplingArg: TypeAlias = CouplingTerm | Sequence[CouplingTerm] | None

class Trajectory:
    """A sampled joint-space trajectory."""

    @property
    def times(self) -> FloatArray:
        """Sample times [s], ``(n,)``, starting at 0."""
    @property
    def positions(self) -> FloatArray:
        """Positions [rad], ``(n, n_dofs)``."""
    @property
    def velocities(self) -> FloatArray:
        """Velocities [rad/s], ``(n, n_dofs)``."""
    @property
    def accelerations(self) -> FloatArray:
        """Accelerations [rad/s^2], ``(n, n_dofs)``."""
    @property
    def n_dofs(self) -> int: ...
    def __len__(self) -> int: ...

class Integrator:
    """The online integrator of a primitive: one non-allocating core step per call."""

    def step(self, dt: float, coupling: CouplingArg = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(y, dy, ddy)`` at the current time, then advance by ``dt`` [s]."""
    def current(self, coupling: CouplingArg = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(y, dy, ddy)`` at the current time without advancing."""
    def set_goal(self, goal: ArrayLike) -> None:
        """Move the goal [rad] while running (inside the limits for a CDMP)."""
    @property
    def time(self) -> float: ...
    @property
    def phase(self) -> float: ...
    @property
    def tau(self) -> float: ...
    @property
    def n_dofs(self) -> int: ...

class Primitive:
    """A DMP or, with limits, a CDMP."""

    @staticmethod
    def imitate(
        times: ArrayLike,
        positions: ArrayLike,
        limits: Limits | None = None,
        n_basis: int = 50,
        velocity_limits: ArrayLike | None = None,
        acceleration_limits: ArrayLike | None = None,
        *,
        velocities: ArrayLike | None = None,
        accelerations: ArrayLike | None = None,
        boundary_margin: float | None = None,
    ) -> Primitive:
        """Learn from a demonstration: ``times`` ``(n,)`` [s], ``positions`` ``(n, dofs)`` [rad]."""
    @staticmethod
    def min_jerk(
        start: ArrayLike, goal: ArrayLike, duration: float, limits: Limits | None = None, n_basis: int = 50
    ) -> Primitive:
        """The straight minimum-jerk line from ``start`` to ``goal`` over ``duration`` [s]."""
    def rollout(
        self,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        dt: float = 1e-3,
        duration: float | None = None,
        tau: float | None = None,
        start_velocity: ArrayLike | None = None,
        coupling: CouplingArg = None,
        substeps: int = 1,
    ) -> Trajectory:
        """A whole plan from ``start`` to ``goal`` sampled every ``dt`` [s]."""
    def integrator(
        self,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        tau: float | None = None,
        start_velocity: ArrayLike | None = None,
    ) -> Integrator:
        """The online integrator from ``start`` to ``goal``."""
    def to_json(self) -> str:
        """The ``cdmp.primitive`` JSON document (the node's skill format)."""
    @staticmethod
    def from_json(text: str) -> Primitive:
        """Parse a ``cdmp.primitive`` document, or the learned primitive of a ``cdmp.skill`` one."""
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Primitive:
        """Read a ``cdmp.primitive`` or ``cdmp.skill`` file."""
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the ``cdmp.primitive`` document."""
    def plain(self) -> Primitive:
        """The plain DMP with the same weights (no limits)."""
    def with_limits(self, limits: Limits) -> Primitive:
        """The same weights as a CDMP inside ``limits``."""
    def with_kinematic_limits(
        self, velocity_limits: ArrayLike | None, acceleration_limits: ArrayLike | None
    ) -> Primitive:
        """This CDMP with velocity [rad/s] and acceleration [rad/s^2] limits."""
    def set_weights(self, weights: ArrayLike) -> None:
        """Replace the weights, ``(n_dofs, n_basis)``."""
    @property
    def n_dofs(self) -> int: ...
    @property
    def n_basis(self) -> int: ...
    @property
    def tau(self) -> float: ...
    @property
    def start(self) -> FloatArray: ...
    @property
    def goal(self) -> FloatArray: ...
    @property
    def weights(self) -> FloatArray: ...
    @property
    def limits(self) -> tuple[FloatArray, FloatArray] | None: ...
    @property
    def velocity_limits(self) -> FloatArray | None: ...
    @property
    def acceleration_limits(self) -> FloatArray | None: ...
    @property
    def is_bounded(self) -> bool: ...
    def __eq__(self, other: object) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str]]: ...

class Chain:
    """A kinematic chain from a URDF (a path or the URDF text)."""

    def __init__(
        self,
        urdf: str,
        joints: Sequence[str],
        base_position: ArrayLike | None = None,
        base_yaw: float = 0.0,
        base_link: str = "root_link",
        home: dict[str, float] | None = None,
    ) -> None: ...
    @property
    def n_dofs(self) -> int: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def home(self) -> FloatArray: ...
    def urdf_limits(self) -> tuple[FloatArray, FloatArray]: ...
    def link_position(self, q: ArrayLike, link: str) -> FloatArray: ...

class ConstantCoupling:
    """A constant joint acceleration [rad/s^2]."""

    def __init__(self, ddq: ArrayLike) -> None: ...
    @property
    def ddq(self) -> FloatArray: ...

class SphereField:
    """A sphere repelling the end effector (Eq. 7), mapped into joint space by the chain."""

    def __init__(
        self,
        chain: Chain,
        end_effector: str,
        centre: ArrayLike,
        radius: float,
        influence: float,
        strength: float,
        min_gap: float = 1e-3,
    ) -> None: ...

class BoxField:
    """Link capsules kept away from boxes (Eq. 12), in the null space of the end effector."""

    def __init__(
        self,
        chain: Chain,
        end_effector: str,
        capsules: Sequence[tuple[str, str, str, float]],
        boxes: Sequence[tuple[ArrayLike, ArrayLike] | tuple[ArrayLike, ArrayLike, float]],
        strength: float,
        influence: float,
        potential: str = "constant",
    ) -> None: ...
    def min_distance(self, q: ArrayLike) -> float: ...

class Pi2:
    """PI² over the shape weights and goal of a primitive, costs computed by the caller."""

    def __init__(
        self,
        primitive: Primitive,
        shape_std: float = 20.0,
        goal_std: float = 0.05,
        rollouts: int = 5,
        seed: int = 1,
        *,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        dt: float = 1e-3,
        duration: float | None = None,
        tau: float | None = None,
        noise_decay: float = 0.98,
        h: float = 10.0,
        control_cost: float = 0.0,
        noise_mode: str = "per_rollout",
        parameter_units: str = "forcing",
        theta_norm: str = "noisy",
        learn_shape: bool = True,
        learn_goal: bool = True,
        update_stride: int = 1,
        dof_noise_scale: ArrayLike | None = None,
        coupling: CouplingArg = None,
    ) -> None: ...
    def explore(self, with_evaluation: bool = False) -> list[Trajectory]:
        """The rollouts of the next update, to score."""
    def apply(
        self, costs: ArrayLike, terminal: ArrayLike | None = None, success: Sequence[bool] | None = None
    ) -> dict[str, Any]:
        """The update from the costs of the pending batch."""
    def current_trajectory(self) -> Trajectory: ...
    def learned_primitive(self) -> Primitive: ...
    @property
    def theta_norms(self) -> FloatArray: ...
    @property
    def primitive(self) -> Primitive: ...
    @property
    def goal(self) -> FloatArray: ...
    @property
    def goal_dmp_space(self) -> FloatArray: ...
    @property
    def parameters(self) -> FloatArray: ...
    @property
    def updates(self) -> int: ...
