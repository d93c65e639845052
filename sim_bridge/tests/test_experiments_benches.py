"""The benchmarks' and the report's pure parts (cdmp_experiments.bench_latency, bench_learning,
bench_vs_python, discovery_stress, report) on synthetic figures: no ROS, no binaries."""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from cdmp_experiments import bench_latency, bench_learning, bench_vs_python, discovery_stress, report


def test_percentile_interpolates() -> None:
    xs = [4.0, 1.0, 3.0, 2.0]
    assert bench_latency.percentile(xs, 0.0) == 1.0 and bench_latency.percentile(xs, 1.0) == 4.0
    assert bench_latency.percentile(xs, 0.5) == pytest.approx(2.5)
    assert bench_latency.percentile(xs, 0.99) == pytest.approx(3.97)
    assert bench_latency.percentile([7.0], 0.99) == 7.0


def test_match_latencies_by_final_position() -> None:
    sent = [(1.0, 0.5), (2.0, 0.8), (3.0, 1.1)]
    # replies out of order, one late goal never answered, one reply before its goal ignored
    received = [(1.9, 0.8), (1.004, 0.5), (2.0065, 0.8), (3.5, 1.5)]
    lat, unmatched = bench_latency.match_latencies(sent, received)
    assert lat == [pytest.approx(4.0), pytest.approx(6.5)] and unmatched == 1
    assert bench_latency.match_latencies(sent, [(1.01, 0.5015)])[0] == [pytest.approx(10.0)]
    assert bench_latency.match_latencies(sent, [(1.01, 0.503)]) == ([], 3)


def test_rate_result_and_table() -> None:
    r = bench_latency.rate_result("cdmp", 0.001, 2.0, 2001, 4, [1.0, 2.0, 3.0], 1, 400_000, [50.0, 70.0])
    assert r["matched"] == 3 and r["unmatched"] == 1 and r["points"] == 2001
    assert r["p50_ms"] == 2.0 and r["mean_ms"] == 2.0 and r["max_ms"] == 3.0 and r["min_ms"] == 1.0
    assert r["node_plan_p50_us"] == 60.0
    assert bench_latency.rate_result("cdmp", 0.01, 2.0, 201, 1, [1.0], 0, 10, [])["node_plan_p50_us"] is None
    lines = bench_latency.table([r])
    assert lines[0].split() == ["planner", "points", "rate", "bytes", "p50", "ms", "p99", "ms", "mean", "ms",
                                "max", "ms", "plan", "us", "matched"]
    assert lines[1].split() == ["cdmp", "2001", "1000Hz", "400000", "2.000", "2.980", "2.000", "3.000", "60",
                                "3/4"]


def test_config_text_sets_the_planner_and_the_grid() -> None:
    cfg = tomllib.loads(bench_latency.config_text(0.001, 1.5, "cdmp_cached"))
    assert cfg["plan"]["planner"] == "cdmp_cached"
    assert cfg["plan"]["dt_s"] == 0.001 and cfg["plan"]["duration_s"] == 1.5
    robot = cfg["kinematics"]["robot"]
    assert Path(robot).is_absolute() and Path(robot).name == "robot.toml"


def _skill(n: int, wall: float) -> dict[str, Any]:
    return {"records": [{"wall_time": 0.5}] * n, "initial_eval": {"wall_time": 0.5}, "wall_time_s": wall}


def test_learning_summary() -> None:
    a = argparse.Namespace(bridges=2, live_bridges=False, updates=3, rollouts=3, json=None)
    out = bench_learning.learning_summary(a, _skill(9, 4.0), 9.0, (3.0, 5.0, 4.0), 2.5, (1.0, 0.5, 0.25))
    assert out["rollouts_executed"] == 10 and out["simulated_s"] == 25.0
    assert out["learning_wall_s"] == 4.0 and out["command_wall_s"] == 9.0
    assert out["bridge_rtf_during_learning"] == pytest.approx(5.0)  # 2.5 s simulated in 0.5 s
    assert out["standalone_rtf"] == 4.0 and out["standalone_rtf_samples"] == [3.0, 5.0, 4.0]
    assert out["bridge_rtf_over_standalone"] == pytest.approx(1.25)
    assert out["learning_throughput_sim_s_per_s"] == pytest.approx(6.25)
    # the headline against the standalone pace, the duty cycle against the bridges' own pace
    assert out["learning_throughput_ratio"] == pytest.approx(6.25 / 8.0)
    assert out["bridge_duty_cycle"] == pytest.approx(6.25 / 10.0)
    assert "learning_throughput_ratio_vs_standalone" not in out
    assert out["load_average"] == (1.0, 0.5, 0.25)
    no_initial = dict(_skill(9, 4.0), initial_eval=None)
    assert bench_learning.learning_summary(a, no_initial, 9.0, (3.0, 5.0), 2.5, (0, 0, 0))["rollouts_executed"] == 9


def test_learning_report_prints_the_ratio_last(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = argparse.Namespace(bridges=2, live_bridges=True, updates=3, rollouts=3, json=tmp_path / "out.json")
    assert bench_learning.report(a, _skill(9, 4.0), 9.0, (3.0, 5.0), 2.5) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == "learning_throughput_ratio: 0.781"
    assert lines[-2] == "bridge_duty_cycle: 0.625"
    assert json.loads(a.json.read_text())["live_bridges"] is True


def test_demonstration_and_median_time() -> None:
    t, y = bench_vs_python.demonstration()
    assert t.shape == (bench_vs_python.STEPS + 1,) and y.shape == (len(t), bench_vs_python.N_DOFS)
    np.testing.assert_allclose(y[0], 0.1 * np.arange(7))
    np.testing.assert_allclose(y[-1], 0.1 * np.arange(7) + 0.3 + 0.05 * np.arange(7), atol=1e-12)
    calls: list[int] = []

    def call() -> int:
        calls.append(len(calls) + 1)
        return calls[-1]

    dt, out = bench_vs_python.median_time(call, 3)
    assert out == 3 and len(calls) == 3 and dt >= 0.0


def _lib(rollout: float, imitate: float, **extra: float) -> dict[str, float]:
    return {"imitate_s": imitate, "rollout_s": rollout, "final_error": 1e-3, **extra}


def test_combine_rounds_and_ratios() -> None:
    ours = ["rollout_repeated_s", "rollout_cdmp_s", "rollout_cdmp_first_s", "steps_cdmp_s"]
    runs = {
        "cdmp": [_lib(r, 2e-4, **{k: r / 2 for k in ours}) for r in (1e-5, 3e-5, 2e-5)],
        "movement_primitives": [_lib(r, 1e-2) for r in (4e-3, 6e-3, 5e-3)],
        "pydmps": [_lib(r, 2e-2) for r in (1e-2, 1e-2, 1e-2)],
    }
    for k, r in enumerate(runs["cdmp"]):
        r["points"] = 5 + k  # not a float: the last round's value
    res = bench_vs_python.combine_rounds(runs, 30)
    assert res["cdmp"]["rollout_s"] == 2e-5 and res["movement_primitives"]["rollout_s"] == 5e-3
    assert res["cdmp"]["reps"] == 30 and res["pydmps"]["reps"] == 30 and res["cdmp"]["points"] == 7
    ratios = bench_vs_python.speed_ratios(res)
    assert ratios["rollout_vs_movement_primitives"] == pytest.approx(250.0)
    assert ratios["rollout_cdmp_cached_vs_movement_primitives"] == pytest.approx(500.0)
    assert ratios["rollout_cdmp_fresh_vs_movement_primitives"] == pytest.approx(500.0)
    assert ratios["rollout_vs_pydmps"] == pytest.approx(500.0)
    assert ratios["imitate_vs_movement_primitives"] == pytest.approx(50.0)
    assert ratios["total_vs_movement_primitives"] == pytest.approx((1e-2 + 5e-3) / (2e-4 + 2e-5))
    assert set(ratios) >= {"rollout_repeated_vs_movement_primitives", "rollout_cdmp_fresh_vs_movement_primitives",
                           "steps_cdmp_vs_movement_primitives", "imitate_vs_pydmps"}


def test_discovery_view_against_complete() -> None:
    counts = {"/left/goal": 1, "/right/goal": 1, "/left/status": 1, "/right/status": 1, "/joint_states": 4}
    node = SimpleNamespace(count_subscribers=lambda t: counts.get(t, 0), count_publishers=lambda t: counts.get(t, 0))
    c = SimpleNamespace(node=node, pub_goal=SimpleNamespace(get_subscription_count=lambda: 1))
    assert discovery_stress.view(c) == discovery_stress.COMPLETE
    counts["/joint_states"] = 3
    assert discovery_stress.view(c) != discovery_stress.COMPLETE


def test_report_fmt() -> None:
    assert report.fmt(0.123456) == "0.1235" and report.fmt(3) == "3" and report.fmt("x") == "x"
    assert report.fmt([1, 2.5]) == "(1, 2.5)" and report.fmt([1.0] * 7).startswith("[")


def test_report_sections_and_main(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    exp = tmp_path / "reach"
    exp.mkdir()
    (exp / "summary.json").write_text(json.dumps({
        "paper_link_distance_m": 0.0103, "link_distance_m": 0.0101234, "paper_only": 1,
        "ee_final": [0.35, 0.08, 0.85], "note": "n" * 300, "nested": {"a": 1}}))
    (exp / "fig.png").write_bytes(b"")
    text = report.section(exp / "summary.json")
    assert text.startswith("## reach\n")
    assert "| link_distance_m | 0.0103 | 0.01012 |" in text
    assert "| only | 1 | n/a |" in text
    assert "| ee_final | (0.35, 0.08, 0.85) |" in text
    assert "note" not in text and "nested" not in text
    assert "![fig](reach/fig.png)" in text
    assert report.main([str(tmp_path)]) == 0
    assert (tmp_path / "REPORT.md").read_text().startswith("# cdmp: the paper's experiments, reproduced\n\n## reach")
    assert "(1 experiments)" in capsys.readouterr().out


def test_report_marks_what_the_set_up_fixes(tmp_path: Path) -> None:
    exp = tmp_path / "reach"
    exp.mkdir()
    (exp / "summary.json").write_text(json.dumps({
        "paper_link_distance_without_m": -0.0137, "link_distance_without_m": -0.0137, "link_distance_m": 0.004,
        "by_construction": [{"key": "link_distance_without_m", "value": -0.0137, "set_by": "the board placement",
                             "reason": "placed to give the paper's figure",
                             "contrast": {"key": "model_link_distance_without_m", "value": -0.005}},
                            "a note without a key"],
        "deviations_from_paper": [{"what": "the board", "paper": "at the final position", "ours": "placed | by us",
                                   "why": "no coordinates", "effect": "an input"}]}))
    text = report.section(exp / "summary.json")
    assert "| link_distance_without_m † | -0.0137 | -0.0137 |" in text
    assert "| link_distance_m | 0.004 |" in text  # measured: no mark
    assert "- `link_distance_without_m` = -0.0137: set by the board placement (placed to give the paper's " \
           "figure); contrast model_link_distance_without_m = -0.005" in text
    assert "- a note without a key" in text
    assert "| the board | at the final position | placed / by us | no coordinates | an input |" in text
