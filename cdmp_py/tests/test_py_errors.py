"""Bad input raises ValueError with the core's message naming the field, the DoF and the value; an
exception in a Python coupling propagates; nothing crashes."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray
from py_helpers import ARM_JOINTS, ARM_URDF

import cdmp

T = np.linspace(0.0, 1.0, 50)
Y = np.stack([0.5 * T, 0.2 + 0.3 * T**2], axis=1)
LIM = ([-1.0, -1.0], [1.0, 1.0])


def cdmp2() -> cdmp.Primitive:
    return cdmp.Primitive.imitate(T, Y, limits=LIM, n_basis=10)


@pytest.mark.parametrize("call, message", [
    (lambda: cdmp.Primitive.imitate(T, np.where(T[:, None] > 0.5, np.nan, Y)),
     r"demonstration.positions\[25\]\[0\] is not finite: NaN"),
    (lambda: cdmp.Primitive.imitate(T, Y[:40]), "positions has 40 samples"),
    (lambda: cdmp.Primitive.imitate(T[::-1], Y), "demonstration.times: not strictly increasing at sample 1"),
    (lambda: cdmp.Primitive.imitate(T, Y, limits=([-1.0, 0.5], [1.0, 0.5])),
     "limits of DoF 1: lower 0.5 must be < upper 0.5"),
    (lambda: cdmp.Primitive.imitate(T, Y, limits=([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0])),
     "limits.lower has length 3, expected 2"),
    (lambda: cdmp.Primitive.imitate(T, Y, limits=([-1.0, 0.3], [1.0, 1.0])),
     r"demonstration.positions\[0\] of DoF 1 = 0.2 is not strictly inside the limits \[0.3, 1\]"),
    (lambda: cdmp.Primitive.imitate(T, Y, limits=[-1.0, 1.0, 2.0]),  # type: ignore[arg-type]
     r"limits: expected a \(lower, upper\) pair"),
    (lambda: cdmp.Primitive.imitate(T, Y, n_basis=0), "dmp.n_basis = 0"),
    (lambda: cdmp.Primitive.imitate(T, Y, velocity_limits=[1.0, 1.0]), "acceleration_limits is missing"),
    (lambda: cdmp.Primitive.imitate(T, Y, velocity_limits=[1, 1], acceleration_limits=[1, 1]),
     "kinematic limits need position limits"),
    (lambda: cdmp.Primitive.imitate(T, Y, limits=LIM, velocity_limits=[1, -1], acceleration_limits=[1, 1]),
     r"kinematic_limits.v_max"),
    (lambda: cdmp.Primitive.imitate("abc", Y), "times: expected an array of numbers"),
    (lambda: cdmp2().rollout([0.0, 0.2], [0.5, 1.0]),
     r"goal of DoF 1 = 1 is not strictly inside the limits \[-1, 1\]"),
    (lambda: cdmp2().rollout([0.0, 0.2, 0.0], [0.5, 0.5]), "start has length 3, expected 2"),
    (lambda: cdmp2().rollout([0.0, math.inf], [0.5, 0.5]), r"start\[1\] is not finite: inf"),
    (lambda: cdmp2().rollout(dt=0.0), "dt = 0 is invalid"),
    (lambda: cdmp2().rollout(tau=-1.0), "tau = -1 is invalid"),
    (lambda: cdmp2().rollout(duration=math.nan), "duration = NaN is invalid"),
    (lambda: cdmp2().rollout(start_velocity=[0.0]), "start_velocity has length 1, expected 2"),
    (lambda: cdmp2().rollout(coupling=3.0),  # type: ignore[arg-type]
     "coupling: expected None, a cdmp coupling"),
    (lambda: cdmp2().rollout(coupling=cdmp.ConstantCoupling([1.0, 2.0, 3.0])),
     "the ConstantCoupling acts on 3 joints, the primitive has 2 DoFs"),
    (lambda: cdmp2().rollout(coupling=lambda t, y, dy: [1.0]), r"coupling\(t, y, dy\) has length 1, expected 2"),
    (lambda: cdmp2().rollout(coupling=lambda t, y, dy: "up"), r"coupling\(t, y, dy\): expected an array"),
    (lambda: cdmp2().integrator().step(-1e-3), "dt = -0.001 is invalid"),
    (lambda: cdmp2().integrator().set_goal([2.0, 0.0]), "goal of DoF 0 = 2 is not strictly inside"),
    (lambda: cdmp2().set_weights(np.zeros(3)), "weights has length 3, expected 20"),
    (lambda: cdmp.Primitive.min_jerk([0.0], [0.5], -1.0), "duration = -1 is invalid"),
    (lambda: cdmp.Pi2(cdmp2(), rollouts=1), "pi2.rollouts_per_update = 1 is invalid"),
    (lambda: cdmp.Pi2(cdmp2(), shape_std=-1.0), "pi2.shape_noise_std = -1 is invalid"),
    (lambda: cdmp.Pi2(cdmp2(), noise_mode="sometimes"), "noise_mode = 'sometimes' is invalid"),
    (lambda: cdmp.Pi2(cdmp2(), goal=[0.5, 1.5]), "goal of DoF 1 = 1.5 is not strictly inside"),
    (lambda: cdmp.Chain("/no/such/arm.urdf", ["j1"]), "urdf: cannot read '/no/such/arm.urdf'"),
    (lambda: cdmp.Chain(ARM_URDF, ["j1", "elbow"]), "unknown joint 'elbow'"),
    (lambda: cdmp.SphereField(cdmp.Chain(ARM_URDF, ARM_JOINTS), "hand", [0, 0, 0], 0.1, 0.0, 1.0),
     "influence = 0 is invalid"),
    (lambda: cdmp.SphereField(cdmp.Chain(ARM_URDF, ARM_JOINTS), "paw", [0, 0, 0], 0.1, 0.2, 1.0),
     "unknown link 'paw'"),
    (lambda: cdmp.BoxField(cdmp.Chain(ARM_URDF, ARM_JOINTS), "hand", [("c", "c", "d", 0.05)],
                           [([0.5, 0, 0], [0.1, 0.0, 0.1])], 1.0, 0.1),
     r"boxes\[0\]: box.half_extents\[1\] = 0 is invalid"),
    (lambda: cdmp.BoxField(cdmp.Chain(ARM_URDF, ARM_JOINTS), "hand", [("c", "c", "d", 0.05)],
                           [([0.5, 0, 0], [0.1, 0.1, 0.1])], 1.0, 0.1, potential="cubic"),
     "potential = 'cubic' is invalid"),
])
def test_bad_input_is_a_value_error_naming_the_culprit(call: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()  # type: ignore[operator]


def test_an_exception_in_a_python_coupling_propagates_and_the_primitive_still_works() -> None:
    p = cdmp2()
    calls = []

    def broken(t: float, y: NDArray[np.float64], dy: NDArray[np.float64]) -> NDArray[np.float64]:
        calls.append(t)
        if t > 0.1:
            raise ZeroDivisionError("the user's field")
        return np.zeros(2)

    with pytest.raises(ZeroDivisionError, match="the user's field"):
        p.rollout(coupling=broken)
    n_calls = len(calls)
    assert 100 <= n_calls <= 102  # called once per step until it raised, then no more
    it = p.integrator()
    with pytest.raises(ZeroDivisionError):
        for _ in range(200):
            it.step(1e-3, coupling=broken)
    assert 0.1 <= it.time <= 0.103
    assert len(p.rollout().positions) == 1001  # the primitive is unharmed
