"""cdmp: Constrained Dynamic Movement Primitives (Duan et al.) from the Rust core.

A `Primitive` imitated with ``limits=(lower, upper)`` is a CDMP: every position it rolls out lies
strictly inside the limits (and, with velocity and acceleration limits, every velocity and
acceleration inside those), whatever the weights, goals, exploration noise or coupling terms.
``limits=None`` gives the plain DMP of Ijspeert et al. 2013. Arrays in and out are numpy arrays of
float64, shaped ``(samples, dofs)``. Bad input raises ``ValueError`` with the core's message
naming the field, the DoF and the value.

    >>> import numpy as np, cdmp
    >>> t = np.linspace(0.0, 1.0, 101)
    >>> y = np.stack([0.5 * t, 0.2 + 0.3 * t**2], axis=1)
    >>> p = cdmp.Primitive.imitate(t, y, limits=([-1.0, -1.0], [1.0, 1.0]))
    >>> tr = p.rollout([0.0, 0.2], [0.9, 0.8])
    >>> bool((np.abs(tr.positions) < 1.0).all())
    True
"""
from __future__ import annotations

from ._cdmp import (
    BoxField,
    Chain,
    ConstantCoupling,
    Integrator,
    Pi2,
    Primitive,
    SphereField,
    Trajectory,
    __version__,
)

__all__ = [
    "BoxField",
    "Chain",
    "ConstantCoupling",
    "Integrator",
    "Pi2",
    "Primitive",
    "SphereField",
    "Trajectory",
    "__version__",
]
