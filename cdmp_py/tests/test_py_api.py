"""The API's faces agree: online steps give the rollout's samples, arrays of any numeric kind go
in, couplings through a URDF chain act inside the limits, primitives pickle."""
from __future__ import annotations

import pickle

import numpy as np
from numpy.typing import NDArray
from py_helpers import ARM_JOINTS, ARM_URDF, outside, same_bits

import cdmp

T = np.linspace(0.0, 1.0, 101)
Y = np.stack([0.5 * T, 0.2 + 0.3 * T**2, -0.4 * np.sin(np.pi * T)], axis=1)
LIM = ([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0])


def test_integrator_steps_are_the_rollout_samples() -> None:
    p = cdmp.Primitive.imitate(T, Y, limits=LIM, n_basis=20)
    start, goal = [0.05, 0.1, 0.0], [0.8, 0.9, -0.2]
    tr = p.rollout(start, goal, dt=1e-3, start_velocity=[0.2, 0.0, -0.1])
    it = p.integrator(start, goal, start_velocity=[0.2, 0.0, -0.1])
    for k in range(len(tr) - 1):
        y, dy, ddy = it.step(1e-3)
        assert same_bits(y, tr.positions[k]) and same_bits(dy, tr.velocities[k])
        assert same_bits(ddy, tr.accelerations[k])
    y, dy, _ = it.current()
    assert same_bits(y, tr.positions[-1]) and same_bits(tr.times, np.arange(len(tr)) * 1e-3)
    assert tr.positions.shape == tr.velocities.shape == tr.accelerations.shape == (1001, 3)
    assert same_bits(tr.velocities[0], [0.2, 0.0, -0.1])


def test_array_likes_of_any_kind_give_the_same_primitive() -> None:
    a = cdmp.Primitive.imitate(T, Y, limits=LIM, n_basis=15)
    b = cdmp.Primitive.imitate(T.tolist(), np.asfortranarray(Y).tolist(), limits=(-1, 1), n_basis=15)
    c = cdmp.Primitive.imitate(T, np.asfortranarray(Y),
                               limits=(np.array([-1, -1, -1]), (1, 1, 1)), n_basis=15)
    assert a == b == c
    assert cdmp.Primitive.imitate(T[::2], Y[::2], limits=LIM, n_basis=15) == cdmp.Primitive.imitate(
        T[::2].copy(), Y[::2].copy(), limits=LIM, n_basis=15)
    one = cdmp.Primitive.imitate(T, Y[:, 0], n_basis=15)  # (n,) positions: one DoF
    assert one.n_dofs == 1 and not one.is_bounded and one.limits is None
    assert a.weights.shape == (3, 15) and a.limits is not None and same_bits(a.limits[0], [-1, -1, -1])
    assert a.plain().with_limits(LIM) == a and not a.plain().is_bounded  # the weights stay in DMP space


def test_a_python_coupling_sees_time_state_and_moves_the_plan() -> None:
    p = cdmp.Primitive.imitate(T, Y, limits=LIM, n_basis=20)
    seen: list[tuple[float, tuple[int, ...], tuple[int, ...]]] = []

    def field(t: float, y: NDArray[np.float64], dy: NDArray[np.float64]) -> list[float]:
        seen.append((t, y.shape, dy.shape))
        return [0.0, 0.0, 500.0]

    tr = p.rollout(dt=1e-2, coupling=field)
    free = p.rollout(dt=1e-2)
    assert len(seen) == len(tr) - 1 + 1  # one call per step and one for the last sample
    assert seen[0] == (0.0, (3,), (3,)) and abs(seen[1][0] - 1e-2) < 1e-15
    assert same_bits(tr.positions[:, :2], free.positions[:, :2])
    assert (tr.positions[1:, 2] > free.positions[1:, 2]).all()
    assert outside(tr.positions, *LIM) == 0


def arm_primitive() -> tuple[cdmp.Chain, cdmp.Primitive, NDArray[np.float64], NDArray[np.float64]]:
    chain = cdmp.Chain(ARM_URDF, ARM_JOINTS)
    start, goal = np.array([0.1, -0.4, 0.8, 0.3]), np.array([0.9, -0.1, 0.4, -0.2])
    lower, upper = chain.urdf_limits()
    lim = (np.maximum(lower, -1.2), np.minimum(upper, 1.2))
    return chain, cdmp.Primitive.min_jerk(start, goal, 1.0, limits=lim, n_basis=20), lower, upper


def test_the_sphere_field_pushes_the_hand_and_the_bound_holds() -> None:
    chain, p, _, _ = arm_primitive()
    assert p.limits is not None
    lo, hi = p.limits
    free = p.rollout(dt=2e-3)
    mid = chain.link_position(free.positions[len(free) // 2], "hand")
    sphere = cdmp.SphereField(chain, "hand", centre=mid + [0.0, 0.0, 0.05], radius=0.02, influence=0.2, strength=5.0)
    tr = p.rollout(dt=2e-3, coupling=sphere)

    def gap(traj: cdmp.Trajectory) -> float:
        centre = mid + [0.0, 0.0, 0.05]
        return min(float(np.linalg.norm(chain.link_position(q, "hand") - centre)) for q in traj.positions)

    assert gap(tr) > gap(free) + 1e-3
    assert outside(tr.positions, lo, hi) == 0
    strong = cdmp.SphereField(chain, "hand", centre=mid, radius=0.02, influence=0.3, strength=1e7)
    assert outside(p.rollout(dt=2e-3, coupling=[strong, sphere]).positions, lo, hi) == 0
    assert outside(p.plain().rollout(dt=2e-3, coupling=strong).positions, lo, hi) > 0


def test_the_box_field_keeps_a_link_off_a_box_and_the_bound_holds() -> None:
    chain, p, _, _ = arm_primitive()
    assert p.limits is not None
    lo, hi = p.limits
    free = p.rollout(dt=2e-3)
    q_mid = free.positions[len(free) // 2]
    elbow = chain.link_position(q_mid, "c")
    box = (elbow + [0.0, 0.0, 0.06], [0.05, 0.05, 0.02])
    field = cdmp.BoxField(chain, "hand", capsules=[("c", "c", "d", 0.02)], boxes=[box], strength=20.0,
                          influence=0.08)
    tr = p.rollout(dt=2e-3, coupling=field)
    d_free = min(field.min_distance(q) for q in free.positions)
    d_cpl = min(field.min_distance(q) for q in tr.positions)
    assert d_cpl > d_free
    assert outside(tr.positions, lo, hi) == 0


def test_primitives_pickle_through_their_json() -> None:
    p = cdmp.Primitive.imitate(T, Y, limits=LIM, n_basis=12, velocity_limits=[1, 1, 1], acceleration_limits=[9, 9, 9])
    q = pickle.loads(pickle.dumps(p))
    assert q == p and q is not p and repr(q).startswith("Primitive(CDMP, n_dofs=3")
