"""Shared pieces of the tests of the Python package `cdmp` (cdmp_py/tests)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FIXTURES = Path(__file__).resolve().parent / "fixtures"

# a spatial 4-joint arm, redundant for a 3-D end-effector position (the core's doctest arm)
ARM_URDF = """<robot name="arm">
  <link name="root_link"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <link name="hand"/>
  <joint name="j1" type="revolute"><parent link="root_link"/><child link="a"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><origin xyz="0.3 0 0"/><parent link="b"/><child link="c"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j4" type="revolute"><origin xyz="0.3 0 0"/><parent link="c"/><child link="d"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="h" type="fixed"><origin xyz="0.2 0 0"/><parent link="d"/><child link="hand"/></joint>
</robot>"""
ARM_JOINTS = ["j1", "j2", "j3", "j4"]


def load_fixture(name: str) -> Any:
    """A JSON fixture of cdmp_py/tests/fixtures."""
    return json.loads((FIXTURES / name).read_text())


def bits(a: ArrayLike) -> NDArray[np.uint64]:
    """The IEEE bit patterns of ``a`` (as float64), for bit-for-bit comparisons."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).ravel().view(np.uint64)


def same_bits(a: ArrayLike, b: ArrayLike) -> bool:
    """True when ``a`` and ``b`` hold the same float64 values bit for bit."""
    x, y = bits(a), bits(b)
    return x.shape == y.shape and bool(np.array_equal(x, y))


def per_sample_cost(positions: NDArray[np.float64], target: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sum_i (y_i - target_i)^2`` per sample, the products added in DoF order from 0 (as the Rust
    fixture generator adds them: the same bits)."""
    c = np.zeros(positions.shape[0])
    for i in range(positions.shape[1]):
        d = positions[:, i] - target[i]
        c = c + d * d
    return c


def outside(positions: NDArray[np.float64], lower: ArrayLike, upper: ArrayLike) -> int:
    """Samples with some DoF outside the closed interval ``[lower, upper]`` (or not finite)."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    bad = ~np.isfinite(positions) | (positions < lo) | (positions > hi)
    return int(bad.any(axis=1).sum())
