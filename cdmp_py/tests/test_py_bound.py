"""The guarantee through the Python API: every sample of a CDMP inside its limits (and inside its
velocity and acceleration limits when set) under random weights, goals on the edge of the limits,
exploration noise and couplings up to 1e8; the plain DMP with the same weights, the control, leaves
them."""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from py_helpers import outside

import cdmp

N_CASES = 60


def random_case(rng: np.random.Generator) -> tuple[cdmp.Primitive, NDArray[np.float64], NDArray[np.float64],
                                                   tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """A 3-DoF CDMP imitated from a random smooth demonstration, random weights up to 1e4, a start
    and a goal within 1e-3 of the limits."""
    n = 3
    lower = rng.uniform(-2.0, 0.0, n)
    upper = lower + rng.uniform(0.5, 3.0, n)
    t = np.linspace(0.0, rng.uniform(0.5, 2.0), 60)
    u = t / t[-1]
    a = lower + (upper - lower) * rng.uniform(0.2, 0.8, n)
    b = lower + (upper - lower) * rng.uniform(0.2, 0.8, n)
    y = a + (b - a) * (10 * u**3 - 15 * u**4 + 6 * u**5)[:, None] + 0.05 * np.sin(3 * np.pi * u)[:, None]
    p = cdmp.Primitive.imitate(t, y, limits=(lower, upper), n_basis=int(rng.integers(5, 40)))
    p.set_weights(rng.normal(0.0, 10.0 ** rng.uniform(0, 4), (n, p.n_basis)))
    edge = rng.uniform(1e-4, 1e-3, n)
    start = np.where(rng.random(n) < 0.5, lower + edge, upper - edge)
    goal = np.where(rng.random(n) < 0.5, lower + edge, upper - edge)
    return p, start, goal, (lower, upper)


def random_coupling(rng: np.random.Generator, n: int) -> Any:
    """A constant push, a state-dependent Python field, or both, of strength up to 1e8."""
    scale = 10.0 ** rng.uniform(2, 8)
    push = rng.normal(0.0, scale, n)
    const = cdmp.ConstantCoupling(push)

    def field(t: float, y: NDArray[np.float64], dy: NDArray[np.float64]) -> NDArray[np.float64]:
        return push * np.sin(7.0 * t) - 50.0 * dy

    return [const, field, [const, field]][int(rng.integers(0, 3))]


def test_random_weights_goals_and_couplings_stay_inside_and_the_plain_dmp_does_not() -> None:
    rng = np.random.default_rng(30)
    plain_cases_outside = 0
    for _ in range(N_CASES):
        p, start, goal, (lower, upper) = random_case(rng)
        coupling = random_coupling(rng, p.n_dofs)
        tr = p.rollout(start, goal, dt=2e-3, tau=rng.uniform(0.3, 2.0), coupling=coupling)
        assert outside(tr.positions, lower, upper) == 0
        assert np.isfinite(tr.velocities).all() and np.isfinite(tr.accelerations).all()
        plain = p.plain().rollout(start, goal, dt=2e-3, tau=tr.times[-1], coupling=coupling)
        plain_cases_outside += outside(plain.positions, lower, upper) > 0
    # the control: the same weights, goals and couplings without the bound leave the limits
    assert plain_cases_outside >= N_CASES * 0.9, plain_cases_outside


def test_velocity_and_acceleration_limits_hold_too() -> None:
    rng = np.random.default_rng(31)
    for _ in range(20):
        p, start, goal, (lower, upper) = random_case(rng)
        v_max, a_max = rng.uniform(0.2, 2.0, 3), rng.uniform(1.0, 20.0, 3)
        q = p.with_kinematic_limits(v_max, a_max)
        coupling = random_coupling(rng, 3)
        tr = q.rollout(start, goal, dt=1e-3, duration=3.0, coupling=coupling)
        assert outside(tr.positions, lower, upper) == 0
        assert (np.abs(tr.velocities) <= v_max * (1 + 1e-8)).all()
        assert (np.abs(tr.accelerations) <= a_max * (1 + 1e-8)).all()
        plain = p.plain().rollout(start, goal, dt=1e-3, duration=3.0, coupling=coupling)
        assert (np.abs(plain.velocities) > v_max).any()


def test_online_steps_with_a_moving_goal_stay_inside() -> None:
    rng = np.random.default_rng(32)
    for _ in range(10):
        p, start, goal, (lower, upper) = random_case(rng)
        it = p.integrator(start, goal)
        field = cdmp.ConstantCoupling(rng.normal(0.0, 1e6, 3))
        for k in range(1500):
            if k == 500:
                it.set_goal(lower + 0.999 * (upper - lower))
            y, dy, ddy = it.step(1e-3, coupling=field)
            assert outside(y[None, :], lower, upper) == 0
            assert np.isfinite(dy).all() and np.isfinite(ddy).all()


def test_pi2_exploration_noise_stays_inside_and_the_plain_dmp_does_not() -> None:
    rng = np.random.default_rng(33)
    p, start, goal, (lower, upper) = random_case(rng)
    pi2 = cdmp.Pi2(p, shape_std=1e5, goal_std=5.0, rollouts=8, seed=4, start=start, goal=goal, dt=5e-3,
                   noise_mode="per_step")
    plain = cdmp.Pi2(p.plain(), shape_std=1e5, goal_std=5.0, rollouts=8, seed=4, start=start, goal=goal, dt=5e-3,
                     noise_mode="per_step")
    for _ in range(3):
        batch = pi2.explore()
        assert all(outside(tr.positions, lower, upper) == 0 for tr in batch)
        pi2.apply(rng.random(len(batch)))
    assert sum(outside(tr.positions, lower, upper) > 0 for tr in plain.explore()) >= 6
