"""PI² through `cdmp.Pi2`: the same bits as the core's session with the same seed (the fixture
`pi2_reference.json` is written and checked by the Rust test `cdmp_py/tests/fixtures.rs`)."""
from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from py_helpers import load_fixture, outside, per_sample_cost, same_bits

import cdmp


def reference_learner(seed: int | None = None) -> tuple[cdmp.Pi2, dict[str, Any]]:
    """The fixture's session set up through the Python API (and the fixture)."""
    ref = load_fixture("pi2_reference.json")
    s = ref["session"]
    p = cdmp.Primitive.min_jerk(s["start"], s["goal"], s["duration"], limits=(s["limits"][0], s["limits"][1]),
                                n_basis=s["n_basis"])
    assert p == cdmp.Primitive.from_json(json.dumps(ref["primitive"]))
    pi2 = cdmp.Pi2(p, shape_std=s["shape_std"], goal_std=s["goal_std"], rollouts=s["rollouts"],
                   seed=s["seed"] if seed is None else seed, noise_decay=s["noise_decay"], dt=s["dt"])
    return pi2, ref


def test_the_session_matches_the_rust_session_bit_for_bit() -> None:
    pi2, ref = reference_learner()
    target = np.array(ref["session"]["target"])
    lower, upper = ref["session"]["limits"]
    assert len(ref["updates"]) == ref["session"]["updates"] > 0
    for k, u in enumerate(ref["updates"]):
        batch = pi2.explore()
        assert len(batch) == ref["session"]["rollouts"]
        for r, (tr, want) in enumerate(zip(batch, u["rollout_positions"])):
            assert same_bits(tr.positions, want), f"update {k + 1}, rollout {r}: positions differ"
            assert outside(tr.positions, lower, upper) == 0
        report = pi2.apply(np.stack([per_sample_cost(tr.positions, target) for tr in batch]))
        assert report["update"] == k + 1 == pi2.updates
        assert same_bits(report["rollout_costs"], u["rollout_costs"])
        assert same_bits(pi2.primitive.weights, u["weights"]), f"update {k + 1}: weights differ"
        assert same_bits(pi2.goal, u["goal"]), f"update {k + 1}: goal differs"


def test_another_seed_explores_elsewhere() -> None:
    pi2, ref = reference_learner(seed=ref_seed() + 1)
    first = pi2.explore()[0]
    assert not same_bits(first.positions, ref["updates"][0]["rollout_positions"][0])


def ref_seed() -> int:
    return int(load_fixture("pi2_reference.json")["session"]["seed"])


def test_learning_lowers_the_cost_and_totals_work_too() -> None:
    pi2, ref = reference_learner()
    target = np.array(ref["session"]["target"])
    before = per_sample_cost(pi2.current_trajectory().positions, target).sum()
    for _ in range(8):
        batch = pi2.explore()
        pi2.apply([per_sample_cost(tr.positions, target).sum() for tr in batch])  # totals only
    after = per_sample_cost(pi2.current_trajectory().positions, target).sum()
    assert after < before
    learned = pi2.learned_primitive()
    assert same_bits(learned.goal, pi2.goal)
    assert same_bits(learned.weights, pi2.primitive.weights)


def test_with_evaluation_puts_the_noise_free_rollout_first() -> None:
    pi2, _ = reference_learner()
    batch = pi2.explore(with_evaluation=True)
    assert len(batch) == 6 and len(pi2.theta_norms) == 6
    assert same_bits(batch[0].positions, pi2.current_trajectory().positions)
    report = pi2.apply(np.arange(6.0))
    assert report["eval_cost"] == 0.0 and len(report["rollout_costs"]) == 5


def test_bad_costs_name_the_field_and_keep_the_batch() -> None:
    pi2, _ = reference_learner()
    with pytest.raises(ValueError, match="call explore"):
        pi2.apply(np.zeros(5))
    batch = pi2.explore()
    with pytest.raises(ValueError, match=r"costs has shape \[4\]"):
        pi2.apply(np.zeros(4))
    with pytest.raises(ValueError, match=r"costs\[2\]\[7\] is not finite"):
        costs = np.zeros((5, len(batch[0])))
        costs[2, 7] = np.nan
        pi2.apply(costs)
    pi2.apply(np.zeros(5))  # the batch is still pending after a refused call
    assert pi2.updates == 1
