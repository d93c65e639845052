"""The ball-drop summary (cdmp_experiments.ball_drop.summary) on synthetic skill files: no ROS, no
pybullet."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cdmp_experiments.ball_drop.summary import (
    PAPER,
    control_stats,
    exploratory_range,
    fmt,
    load_runs,
    min_jerk_via,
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


def test_fmt_and_min_jerk_via() -> None:
    assert fmt(None) == "-" and fmt(0.12345) == "0.123"
    t = np.linspace(0.0, 2.0, 201)
    y = min_jerk_via(t, [0.0, 1.0, 2.0], [0.0, 1.0, -0.5])
    assert y[0] == 0.0 and y[100] == pytest.approx(1.0) and y[-1] == pytest.approx(-0.5)
    assert y[50] == pytest.approx(0.5)  # halfway through a minimum-jerk segment
    assert np.all(np.diff(y[:101]) >= 0) and np.all(np.diff(y[100:]) <= 0)
