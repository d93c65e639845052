"""The ball-drop summary (cdmp_experiments.ball_drop.summary) on synthetic skill files: no ROS, no
pybullet."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cdmp_experiments.ball_drop.deviations import (
    activation_sum_range,
    by_construction,
    deviations_from_paper,
    effective_settings,
    rollouts_at_band,
    start_posture_variant,
    theta_norms,
)
from cdmp_experiments.ball_drop.summary import (
    PAPER,
    control_stats,
    exploratory_range,
    fmt,
    load_runs,
    record_torso_pitch,
    summarize,
    table,
    torso_pitch,
    widest_successful_run,
)

JOINTS = ["torso_pitch", "l_elbow"]
BOUNDS = [-0.27, 0.32]


def record(pitch: list[float] | None, exploratory: bool = True, sent: int = 0, bridge: int = 0,
           **extra: Any) -> dict[str, Any]:
    """A rollout record of a skill file (its positions: torso pitch ``pitch``, elbow 1.0)."""
    r: dict[str, Any] = {"exploratory": exploratory, "sent_limit_violations": sent,
                         "bridge_limit_violations": bridge, "wall_time": 2.0, "success": False, "cost": 3.0}
    if pitch is not None:
        r["positions"] = [v for p in pitch for v in (p, 1.0)]
    r.update(extra)
    return r


def skill(seed: int, learned: list[float], records: list[dict[str, Any]], first: int | None,
          success: list[bool], costs: list[float]) -> dict[str, Any]:
    return {"seed": seed, "joint_names": JOINTS, "learned_positions": [v for p in learned for v in (p, 1.0)],
            "records": records, "first_success_rollout": first, "eval_success": success, "eval_costs": costs,
            "rollouts_per_update": 2, "updates_done": 3, "rollout_success": [0, 0, 1, 1, 0, 1],
            "initial_eval": {"success": False, "cost": 8.0}, "wall_time_s": 30.0, "_path": f"run{seed}.json"}


def runs() -> list[dict[str, Any]]:
    a = skill(1, [0.0, 0.2, 0.1], [record([0.0, 0.25]), record([-0.1, 0.05], sent=0, bridge=1),
                                   record(None, exploratory=False)], 7, [False, True], [4.0, 1.0])
    b = skill(2, [0.0, -0.2, 0.3], [record([0.3, -0.2], measured_limit_violations=2,
                                           measured_max_excess_rad=0.01)], None, [False, False], [5.0, 3.0])
    return [a, b]


def test_load_runs_sorts_by_seed(tmp_path: Path) -> None:
    for s in runs():
        data = {k: v for k, v in s.items() if k != "_path"}
        (tmp_path / f"z{3 - s['seed']}.json").write_text(json.dumps(data))
    loaded = load_runs([str(p) for p in tmp_path.glob("*.json")])
    assert [s["seed"] for s in loaded] == [1, 2]
    assert loaded[0]["_path"].endswith("z2.json")


def test_torso_pitch_and_the_widest_successful_run() -> None:
    a, b = runs()
    np.testing.assert_allclose(torso_pitch(a), [0.0, 0.2, 0.1])
    np.testing.assert_allclose(record_torso_pitch(a, a["records"][1]), [-0.1, 0.05])
    assert record_torso_pitch(a, a["records"][2]).size == 0
    # b swings wider, but only a succeeded in its last evaluation
    assert widest_successful_run([a, b]) is a
    assert widest_successful_run([dict(a, eval_success=[False]), b]) is b


def test_exploratory_range() -> None:
    assert exploratory_range(runs()) == (-0.2, 0.3)
    assert exploratory_range([skill(1, [0.0], [record(None)], None, [], [])]) == (None, None)


def test_summarize() -> None:
    s = summarize(runs(), BOUNDS, {"wall_s_1": 10.0, "wall_s_n": 6.0, "speedup": 1.67})
    assert s["runs"] == 2 and s["updates"] == 3 and s["rollouts_per_update"] == 2 and s["seeds"] == [1, 2]
    assert s["first_success_rollouts"] == [7, None] and s["first_success_rollouts_median"] == 7.0
    assert s["runs_without_success"] == 1
    assert s["final_success"] == [True, False] and s["final_success_rate"] == 0.5
    assert s["final_update_rollout_success_rate"] == pytest.approx(0.5)
    assert s["final_cost_mean"] == pytest.approx(2.0) and s["final_cost_std"] == pytest.approx(1.0)
    assert s["initial_policy_success"] == [False, False] and s["initial_policy_cost_mean"] == 8.0
    assert s["exploratory_rollouts"] == 3
    assert s["exploratory_limit_violations"] == 3  # 0 sent + 1 by the bridge + 2 measured
    assert s["exploratory_limit_violations_measured"] == 1
    assert s["exploratory_limit_violations_measured_task_limits"] == 2
    assert s["exploratory_max_excess_measured_rad"] == 0.01
    assert s["exploratory_torso_pitch_closest_to_bound_rad"] == pytest.approx(0.02)
    assert s["torso_pitch_min"] == pytest.approx(-0.2) and s["torso_pitch_max"] == pytest.approx(0.3)
    assert s["torso_pitch_max_per_run"] == [pytest.approx(0.2), pytest.approx(0.3)]
    assert s["rollout_wall_time_s_mean"] == 2.0 and s["skill_files"] == ["run1.json", "run2.json"]
    assert all(s[f"paper_{k}"] == v for k, v in PAPER.items())
    assert s["speedup"]["speedup"] == 1.67 and "dmp_control_runs" not in s


def test_summarize_no_runs() -> None:
    s = summarize([], BOUNDS, None)
    assert s["runs"] == 0 and s["final_success_rate"] == 0.0 and s["torso_pitch_min"] is None
    assert s["exploratory_torso_pitch_closest_to_bound_rad"] is None and "speedup" not in s


def test_control_stats() -> None:
    ctrl = [skill(5, [0.0], [record([0.5, 0.0], sent=3, sent_max_excess_rad=0.18),
                             record([0.1], sent=0)], None, [False], [9.0]),
            skill(6, [0.0], [record([-0.4], sent=1, sent_max_excess_rad=0.13,
                                    measured_limit_violations=4, measured_max_excess_rad=0.2)], 4, [True], [2.0])]
    c = control_stats(ctrl)
    assert c["dmp_control_runs"] == 2 and c["dmp_control_rollouts"] == 3
    assert c["dmp_control_rollouts_outside"] == 2 and c["dmp_control_samples_outside"] == 4
    assert c["dmp_control_max_excess_rad"] == 0.18
    assert c["dmp_control_measured_samples_outside"] == 4 and c["dmp_control_measured_max_excess_rad"] == 0.2
    assert c["dmp_control_exploratory_torso_pitch_min"] == pytest.approx(-0.4)
    assert c["dmp_control_exploratory_torso_pitch_max"] == pytest.approx(0.5)
    assert c["dmp_control_first_success_rollouts"] == [None, 4]
    assert c["dmp_control_first_success_rollouts_median"] == 4.0
    assert c["dmp_control_final_success_rate"] == 0.5
    s = summarize(runs(), BOUNDS, None, control=ctrl)
    assert s["dmp_control_rollouts_outside"] == 2


def test_table() -> None:
    ctrl = [skill(5, [0.0], [record([0.5], sent=3, sent_max_excess_rad=0.18)], None, [False], [9.0])]
    s = summarize(runs(), BOUNDS, {"wall_s_1": 10.0, "wall_s_n": 6.0, "speedup": 1.667}, control=ctrl)
    text = table(s)
    assert text.startswith("# Ball drop with PI²") and text.endswith("|\n")
    assert "| first successful rollout (per run) | about 12 | 7, - |" in text
    assert "| learned policy drops the ball in the cup | yes (Fig. 4d) | 50 % of runs |" in text
    assert "| final cost (noise-free), mean +- std | (Fig. 6) | 2.00 +- 1.00 |" in text
    assert "3 in 3 rollouts" in text and "-0.200 / 0.300" in text
    assert "| plain-DMP control: exploratory rollouts outside the limits | (DMPs cannot bound) | 1 of 1 |" in text
    assert "10.0 s vs 6.0 s: x1.67" in text
    assert "paper's torso swing" not in table(summarize(runs(), BOUNDS, None))


def test_fmt() -> None:
    assert fmt(None) == "-" and fmt(0.12345) == "0.123"


LEARN: dict[str, Any] = {"ball_drop": {
    "torso_pitch_bounds": [-0.27, 0.32], "forcing_scaling": "fixed", "cup_estimate_offset": [0.0, -0.1, 0.0],
    "duration": 2.0, "dt": 0.01, "pi2": {"parameter_units": "state", "h": 10.0}}}
ROBOT: dict[str, Any] = {"kinematic_limits": {"position_margin": 0.002, "default_velocity": 5.1,
                                              "default_acceleration": 25.0}}
SCENE: dict[str, Any] = {"start": {"torso_pitch": -0.1546}, "cup": {"position": [0.318, 0.113, 0.670]}}


def with_primitive(s: dict[str, Any], weights: list[float]) -> dict[str, Any]:
    """``s`` with a learned primitive of 2 basis functions per joint (the DMP defaults of [3])."""
    cfg = {"alpha_z": 25.0, "beta_z": 6.25, "alpha_s": 25.0 / 3.0, "width_factor": 1.0}
    return dict(s, primitive={"config": cfg, "weights": weights, "tau": 2.0})


def test_effective_settings_apply_the_runs_sets() -> None:
    e = effective_settings(LEARN, ["ball_drop.pi2.h=5", "ball_drop.forcing_scaling=goal_minus_start",
                                   "ball_drop.start_torso_pitch=0.25", "ball_drop.new.key=word"])
    assert e["ball_drop"]["pi2"]["h"] == 5 and e["ball_drop"]["forcing_scaling"] == "goal_minus_start"
    assert e["ball_drop"]["start_torso_pitch"] == 0.25 and e["ball_drop"]["new"]["key"] == "word"
    assert LEARN["ball_drop"]["pi2"]["h"] == 10.0  # the input is not changed
    with pytest.raises(ValueError, match="KEY=VALUE"):
        effective_settings(LEARN, ["ball_drop.pi2.h"])


def test_theta_norms_and_activation_sums() -> None:
    s = with_primitive(runs()[0], [1.0, 2.0, 3.0, 4.0])
    forcing, state = theta_norms(s)
    assert forcing == pytest.approx(30.0)
    c1 = np.exp(-25.0 / 3.0)  # the second centre; the first is 1
    k = 25.0 * 6.25
    assert state == pytest.approx(((1.0**2 + 3.0**2) + (2.0 * c1) ** 2 + (4.0 * c1) ** 2) / k**2)
    lo, hi = activation_sum_range(s, 2.0, 0.01)
    # at t = 0 (s = 1, the first centre): 1 + exp(-1) from the neighbour one spacing away
    assert lo == pytest.approx(1.0 + np.exp(-1.0)) and lo < hi < 2.0


def test_rollouts_at_the_braking_band() -> None:
    a = skill(1, [0.0], [record([-0.1, -0.268]), record([-0.26]), record(None), record([-0.2679], exploratory=False)],
              None, [], [])
    assert rollouts_at_band([a], -0.268) == (1, 2)


def test_deviations_and_by_construction() -> None:
    rs = [with_primitive(r, [1.0, 2.0, 3.0, 4.0]) for r in runs()]
    s = summarize(rs, BOUNDS, None)
    devs = deviations_from_paper(LEARN, ROBOT, SCENE, rs, s)
    assert all(set(d) >= {"what", "paper", "ours", "why", "effect", "where"} for d in devs)
    text = " ".join(d["what"] for d in devs)
    for word in ("braking", "Eq. 24", "state units", "Eq. 36", "cup estimate", "start posture", "board"):
        assert word in text, word
    brake = next(d for d in devs if "braking" in d["what"])
    assert "-0.268" in brake["effect"] and "0 of 3 exploratory rollouts" in brake["effect"]
    assert next(d for d in devs if "Eq. 24" in d["what"])["variant"] == "forcing_goal_minus_start"
    bc = {b["key"]: b for b in by_construction(LEARN, ROBOT, s)}
    assert "-0.27 + 0.002 = -0.268" in bc["exploratory_torso_pitch_min"]["set_by"]
    assert bc["initial_policy_success"]["value"] == "0 of 2"
    assert bc["first_success_rollouts_mean"]["contrast"] == {"key": "first_success_rollouts_median", "value": 7.0}
    assert bc["exploratory_limit_violations"]["contrast"]["value"] == "not run (--no-control)"
    s["by_construction"] = list(bc.values())
    s["deviations_from_paper"] = devs
    text = table(s)
    assert "| 0 (bounded) | 3 in 3 rollouts † |" in text and "† `exploratory_torso_pitch_min`: set by" in text
    assert "## Deviations from the paper" in text and "\\|dq\\|" in text  # pipes escaped in the cells


def test_start_posture_variant() -> None:
    a, b = runs()
    a = dict(a, start=[0.25, 1.0])
    v = start_posture_variant([a, b], 0.25, {"torso_pitch_min": -0.256, "torso_pitch_max": -0.108})
    assert v["start_torso_pitch"] == 0.25 and v["start_torso_pitch_measured"] == 0.25 and v["runs"] == 2
    assert v["torso_pitch_min"] == pytest.approx(-0.2) and v["torso_pitch_max"] == pytest.approx(0.3)
    assert (v["exploratory_torso_pitch_min"], v["exploratory_torso_pitch_max"]) == (-0.2, 0.3)
    assert v["first_success_rollouts"] == [7, None] and v["final_success_rate"] == 0.5
    assert v["exploratory_limit_violations"] == 3 and v["default_torso_pitch_max"] == -0.108
    s = summarize(runs(), BOUNDS, None)
    s["start_posture_variant"] = v
    assert "start torso pitch held at +0.25 (hand at x0), 2 runs" in table(s)
