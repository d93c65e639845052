"""Skill files: `cdmp.primitive` documents round-trip, a node-format `cdmp.skill` file (written by the
core's `Skill::to_json`, as the node saves them: fixture from cdmp_py/tests/fixtures.rs) loads, and a
primitive written here is read by the core's loaders (the Rust test reads python_primitive.json)."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from py_helpers import FIXTURES, load_fixture, outside, per_sample_cost, same_bits

import cdmp


def python_primitive() -> dict[str, Any]:
    """A CDMP with velocity and acceleration limits imitated here from a demonstration the core's
    tests do not use, and its rollout toward a goal near the limits."""
    t = np.linspace(0.0, 1.5, 151)
    u = t / t[-1]
    y = np.stack([0.4 * np.sin(2.5 * u) + 0.1 * u**2, -0.3 + 0.6 * u**3 - 0.2 * np.sin(np.pi * u)], axis=1)
    p = cdmp.Primitive.imitate(t, y, limits=([-0.5, -0.9], [0.9, 0.6]), n_basis=20,
                               velocity_limits=[1.0, 1.2], acceleration_limits=[8.0, 9.0])
    start, goal, dt = [0.0, -0.3], [0.899, 0.599], 0.01
    tr = p.rollout(start, goal, dt=dt)
    return {"primitive": json.loads(p.to_json()), "start": start, "goal": goal, "dt": dt,
            "positions": tr.positions.ravel().tolist(), "velocities": tr.velocities.ravel().tolist()}


def test_the_primitive_file_for_the_core_is_current() -> None:
    """python_primitive.json is what this package writes now (the Rust test reads it with the core's
    loaders and checks the rollout's bits); CDMP_REGEN_FIXTURES=1 rewrites it."""
    doc = python_primitive()
    path = FIXTURES / "python_primitive.json"
    if os.environ.get("CDMP_REGEN_FIXTURES") == "1":
        path.write_text(json.dumps(doc, indent=1) + "\n")
    assert json.loads(path.read_text()) == doc
    assert outside(np.reshape(doc["positions"], (-1, 2)), [-0.5, -0.9], [0.9, 0.6]) == 0


def test_round_trip_keeps_every_bit(tmp_path: Path) -> None:
    p = cdmp.Primitive.from_json(json.dumps(python_primitive()["primitive"]))
    q = cdmp.Primitive.from_json(p.to_json())
    assert q == p and json.loads(q.to_json())["format"] == "cdmp.primitive"
    p.save(tmp_path / "skill.json")
    r = cdmp.Primitive.load(tmp_path / "skill.json")
    assert r == p
    a, b = p.rollout([0.1, 0.0], [0.5, 0.5]), r.rollout([0.1, 0.0], [0.5, 0.5])
    assert same_bits(a.positions, b.positions) and same_bits(a.accelerations, b.accelerations)
    assert r.velocity_limits is not None and r.acceleration_limits is not None
    assert same_bits(r.velocity_limits, [1.0, 1.2]) and same_bits(r.acceleration_limits, [8.0, 9.0])


def test_a_node_skill_file_loads_as_its_learned_primitive() -> None:
    skill = load_fixture("skill_node.json")
    assert skill["format"] == "cdmp.skill"
    p = cdmp.Primitive.load(FIXTURES / "skill_node.json")
    assert p == cdmp.Primitive.from_json(json.dumps(skill["primitive"]))
    # it is the primitive of the PI² reference session after its updates, learned goal included
    ref = load_fixture("pi2_reference.json")
    assert same_bits(p.weights, ref["updates"][-1]["weights"])
    assert same_bits(p.goal, skill["goal"])
    # and it plans: the node's learned trajectory is this primitive's rollout (to rounding: the file
    # keeps the goal in joint space, the learner in exogenous space)
    tr = p.rollout(skill["start"], skill["goal"], dt=skill["learned_dt"])
    assert np.allclose(tr.positions.ravel(), skill["learned_positions"], rtol=0, atol=1e-9)
    lower, upper = p.limits or ([-np.inf], [np.inf])
    assert outside(tr.positions, lower, upper) == 0
    assert per_sample_cost(tr.positions, np.array(ref["session"]["target"])).sum() > 0


def test_broken_documents_are_refused_with_the_reason(tmp_path: Path) -> None:
    good = json.loads(cdmp.Primitive.min_jerk([0.0], [0.5], 1.0, limits=([-1], [1]), n_basis=5).to_json())
    with pytest.raises(ValueError, match="primitive JSON"):
        cdmp.Primitive.from_json("{not json")
    with pytest.raises(ValueError, match="format 'cdmp.other'"):
        cdmp.Primitive.from_json(json.dumps({**good, "format": "cdmp.other"}))
    with pytest.raises(ValueError, match="primitive.weights has length 4, expected 5"):
        cdmp.Primitive.from_json(json.dumps({**good, "weights": good["weights"][:4]}))
    skill = load_fixture("skill_node.json")
    with pytest.raises(ValueError, match="skill"):
        cdmp.Primitive.from_json(json.dumps({**skill, "primitive": {**skill["primitive"], "tau": -1.0}}))
    with pytest.raises(ValueError, match="cannot read"):
        cdmp.Primitive.load(tmp_path / "missing.json")
