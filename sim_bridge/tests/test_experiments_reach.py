"""The reaching experiment's pure parts (cdmp_experiments.reach.metrics and .summary) on small
synthetic records: no ROS, no pybullet."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cdmp_experiments.reach.common import GOAL, LINK, PAPER, SETTLE_S, WITH, WITHOUT
from cdmp_experiments.reach.deviations import by_construction, deviations_from_paper
from cdmp_experiments.reach.metrics import (
    final_distance,
    latency_stats,
    online_result,
    online_summary,
    points_outside,
    ripple,
    strong_field_at_config,
    widest_excursion_joint,
)
from cdmp_experiments.reach.online import ONE_OFF
from cdmp_experiments.reach.summary import PlanModeResults, plan_summary


def test_ripple_from_the_first_entry_into_the_zone() -> None:
    t = np.linspace(0.0, 1.0, 11)
    d = np.array([0.05, 0.04, 0.008, 0.002, 0.006, 0.004, 0.005, 0.0045, 0.005, 0.0048, 0.005])
    p2p, t_in = ripple(t, d, influence=0.01)
    assert t_in == pytest.approx(0.2)
    assert p2p == pytest.approx(0.008 - 0.002)
    # settled: from 0.25 s after the entry (t >= 0.45): 0.004 .. 0.005
    settled, _ = ripple(t, d, influence=0.01, settle=0.25)
    assert settled == pytest.approx(0.005 - 0.004)


def test_ripple_outside_the_zone_and_past_the_record() -> None:
    t = np.linspace(0.0, 1.0, 5)
    assert ripple(t, np.full(5, 0.02), influence=0.01) == (None, None)
    d = np.array([0.02, 0.02, 0.02, 0.02, 0.005])
    assert ripple(t, d, influence=0.01, settle=0.5) == (None, 1.0)


def test_final_distance_is_the_median_of_the_last_ten() -> None:
    d = np.concatenate([np.full(20, 1.0), np.arange(10, dtype=float)])
    assert final_distance((np.arange(30.0), d)) == pytest.approx(4.5)


def test_points_outside_counts_rows() -> None:
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    pts = np.array([[0.0, 0.0], [1.5, 0.0], [2.0, -2.0], [1.0, -1.0]])
    assert points_outside(pts, lo, hi) == 2
    assert points_outside(np.zeros((0, 2)), lo, hi) == 0


def _online_run(influence: float = 0.01) -> dict[str, Any]:
    t = np.linspace(0.0, 2.0, 201)
    d = np.where(t < 1.0, 0.05 - 0.045 * t, 0.005 + 0.001 * np.sin(20 * t))
    pts = np.array([[0.0, 0.1], [0.2, 0.3], [5.0, 0.0]])
    return online_result((t, d), {"stale_events": "2", "segments_matched_to_joint_states": "7"},
                         [0.0, 0.1, 0.25], pts, np.array([-1.0, -1.0]), np.array([1.0, 1.0]),
                         [GOAL[0] + 0.003, GOAL[1], GOAL[2] - 0.004], {"horizon_s": "0.2"}, influence)


def test_online_result() -> None:
    r = _online_run()
    assert r["stale_events"] == 2 and r["segments_matched_to_joint_states"] == 7
    assert r["segments"] == 3
    assert r["segment_interval_max_ms"] == pytest.approx(150.0)
    assert r["points"] == 3 and r["points_outside_limits"] == 1 and r["points_finite"]
    assert r["ee_error_m"] == pytest.approx(0.005)
    assert r["contact_s"] is not None and 0.8 < r["contact_s"] < 1.0
    assert r["ripple_m"] is not None and r["ripple_m"] <= r["peak_to_peak_after_contact_m"]
    assert r["link_distance_min_m"] == pytest.approx(float(r["trace"][1].min()))
    assert r["node_config"] == {"horizon_s": "0.2"}


def test_online_result_without_the_status_values() -> None:
    t = np.linspace(0.0, 1.0, 20)
    r = online_result((t, np.full(20, 0.03)), {}, [0.5], np.zeros((0, 2)), np.zeros(2), np.ones(2),
                      list(GOAL), {}, 0.01)
    assert r["stale_events"] == -1 and r["segments_matched_to_joint_states"] == -1
    assert r["segment_interval_max_ms"] == 0.0 and r["ripple_m"] is None and r["ee_error_m"] == 0.0


def test_online_summary_with_and_without_contrast() -> None:
    o = _online_run()
    u = _online_run(influence=0.001)
    s = online_summary({"online": o}, contrast=False)
    assert s["link_distance_with_m_online"] == o["link_distance_m"]
    assert s["online_points_outside_limits"] == 1 and str(SETTLE_S) in s["online_ripple_definition"]
    assert not any(k.endswith("_uncompensated") for k in s)
    s = online_summary({"online": o, "online_uncompensated": u}, contrast=True)
    assert s["online_ripple_m_uncompensated"] == u["ripple_m"]
    assert s["online_stale_events_uncompensated"] == 2
    assert not any(k.endswith("_no_damping") for k in s)
    # each loop feature off alone (the three runs of ONE_OFF)
    runs = {"online": o, "online_uncompensated": u}
    runs |= {tag: _online_run(influence=0.002 * (i + 1)) for i, (tag, _, _) in enumerate(ONE_OFF)}
    s = online_summary(runs, contrast=True)
    for tag, _, keys in ONE_OFF:
        suffix = tag[len("online_"):]
        assert s[f"online_ripple_m_{suffix}"] == runs[tag]["ripple_m"] and len(keys) == 1
        assert s[f"link_distance_with_m_online_{suffix}"] == runs[tag]["link_distance_m"]


def test_latency_stats() -> None:
    lat = [float(v) for v in range(1, 101)]
    s = latency_stats(lat, 1, "board moved")
    assert s["loop_latency_p50_ms"] == pytest.approx(50.5)
    assert s["loop_latency_p99_ms"] == pytest.approx(99.01)
    assert s["loop_latency_max_ms"] == 100.0 and s["loop_latency_trials"] == 100
    assert s["loop_latency_unfinished_motions"] == 1 and s["loop_latency_stimulus"] == "board moved"


def test_strong_field_at_config() -> None:
    dumps = {"strong_cdmp": {"positions": [[0.0, 0.0], [0.5, 1.2], [-2.0, 0.0]],
                             "velocities": [[1.0, -3.0]], "accelerations": [[10.0, -20.0]]},
             "lower": [-1.0, -1.0], "upper": [1.0, 1.0]}
    model = {"strong_field_dmp_violations": 17, "strong_field_max_velocity_ratio": 0.9}
    cdmp = {"limit_violations": 0, "max_limit_violation": 0.0, "tracking_rmse": 0.01}
    dmp = {"limit_violations": 40, "max_limit_violation": 0.3}
    r = strong_field_at_config(1000.0, model, dumps, cdmp, dmp)
    assert r["cdmp_reference_samples_outside_limits"] == 2
    assert r["dmp_reference_samples_outside_limits"] == 17
    assert r["cdmp_reference_max_speed_rad_s"] == 3.0 and r["cdmp_reference_max_acceleration_rad_s2"] == 20.0
    assert r["cdmp_reference_max_velocity_ratio"] == 0.9 and r["cdmp_reference_max_acceleration_ratio"] is None
    assert r["dmp_measured_violations"] == 40 and r["cdmp_tracking_rmse_rad"] == 0.01


def test_widest_excursion_joint() -> None:
    lo, hi = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    pos = np.array([[0.0, 1.2, 0.0], [-1.5, 0.0, 0.0], [0.0, 0.0, 0.9]])
    assert widest_excursion_joint(lo, hi, pos) == 0


def _rollout(ee: list[float], violations: int = 0) -> dict[str, Any]:
    return {"ee_path": np.array([[0.0, 0.0, 0.0], ee]), "limit_violations": violations,
            "max_limit_violation": 0.1 * violations, "tracking_rmse": 0.02, "min_link_distance": 0.004}


def test_plan_summary() -> None:
    t = np.linspace(0.0, 1.0, 12)
    live = {WITHOUT: (t, np.full(12, -0.01)), WITH: (t, np.linspace(0.03, 0.01, 12)),
            "field x500 (CDMP)": (t, np.full(12, 0.02))}
    replay = {WITHOUT: (t, np.full(12, -0.012)), WITH: (t, np.full(12, 0.011))}
    near = [GOAL[0], GOAL[1], GOAL[2] + 0.01]
    r = PlanModeResults(
        live=live, replay=replay, r0=_rollout(list(GOAL)), r1=_rollout(near), r2=_rollout(list(GOAL)),
        r_dmp=_rollout(list(GOAL), violations=12), r_cdmp_model=_rollout(list(GOAL)),
        st1={"link_distance_final_m": "0.0105", "ee_final": "[0.35, 0.09, 0.86]"}, st2={},
        model={"distance_without_m": -0.013, "ik_q_rad": [0.1, 0.2], "strong_field_dmp_violations": 9,
               "strong_field_cdmp_violations": 0},
        lower=np.array([-1.0, -1.0]), upper=np.array([1.0, 1.0]), q_goal=np.array([0.1, 0.25]),
        p2=np.array([[0.0, 0.5], [0.9, -0.2]]), strong=500.0, strong_config=1000.0, extreme={},
        online={"online_segments": 4})
    s = plan_summary(r)
    assert list(s)[:6] == ["link", "link_distance_without_m", "link_distance_with_m", "ee_final",
                           "strong_field_cdmp_violations", "strong_field_dmp_violations"]
    assert s["link"] == LINK
    assert s["link_distance_without_m"] == pytest.approx(-0.01)
    assert s["link_distance_with_m"] == pytest.approx(float(np.median(live[WITH][1][-10:])))
    assert s["ee_error_m"] == pytest.approx(0.01) and s["ee_error_without_m"] == 0.0
    assert all(s[f"paper_{k}"] == v for k, v in PAPER.items())
    assert s["strong_field_dmp_violations"] == 12 and s["strong_field_dmp_max_violation_rad"] == pytest.approx(1.2)
    assert s["model_link_distance_with_m"] == 0.0105 and s["model_link_distance_min_with_m"] is None
    assert s["model_ee_final_with"] == [0.35, 0.09, 0.86]
    assert s["strong_field_model_link_distance_m"] is None
    assert s["strong_field_at_config_factor"] is None and s["strong_field_max_velocity_ratio"] is None
    assert s["strong_field_cdmp_reference_min_margin_rad"] == pytest.approx(0.1)
    assert s["strong_field_link_distance_live_m"] == pytest.approx(0.02)
    assert s["ik_q_node_minus_reach_model_rad"] == pytest.approx(0.05)
    assert s["online_segments"] == 4
    assert math.isclose(s["link_distance_with_m_replayed"], 0.011)


ROBOT = {"coupling": {"link_strength": 3.0, "link_influence_m": 0.01},
         "kinematic_limits": {"default_velocity": 5.1, "default_acceleration": 25.0, "position_margin": 0.002}}
NODE = {"online": {"link_damping": 10.0, "link_damping_margin_m": 0.01, "latency_compensation": True,
                   "react_to_distances": True, "stamp_segments": True}}


def test_reach_deviations_name_the_loop_features_and_their_contrast() -> None:
    s = {"link_distance_with_m_online": 0.0097, "link_distance_with_m_online_uncompensated": 0.0073,
         "online_ripple_m": 0.0005, "online_ripple_m_uncompensated": 0.004, "strong_factor": 500.0,
         "strong_factor_config": 1000.0, "link_distance_with_m": 0.0091, "model_link_distance_with_m": 0.01}
    devs = deviations_from_paper(ROBOT, NODE, s)
    assert all(set(d) >= {"what", "paper", "ours", "why", "effect", "where"} for d in devs)
    by_what = {d["what"]: d for d in devs}
    damping = next(d for w, d in by_what.items() if "damping" in w)
    assert "link_damping = 10.0" in damping["ours"] and "--no-one-off" in damping["effect"]
    loop = next(d for w, d in by_what.items() if "latency compensation" in w)
    assert "+0.73 cm vs +0.97 cm" in loop["effect"] and "not separated" in loop["effect"]
    # with the one-at-a-time runs, each feature's own figure
    s |= {"online_ripple_m_no_damping": 0.0009, "link_distance_with_m_online_no_damping": 0.0096,
          "online_ripple_m_no_latency_compensation": 0.0078, "online_ripple_m_no_stamping": 0.0015}
    by_what = {d["what"]: d for d in deviations_from_paper(ROBOT, NODE, s)}
    damping = next(d for w, d in by_what.items() if "damping" in w)
    assert "damping off alone: ripple 0.0009 vs 0.0005 m" in damping["effect"], damping["effect"]
    loop = next(d for w, d in by_what.items() if "latency compensation" in w)
    assert "off alone: latency compensation ripple 0.0078 m, stamps 0.0015 m" in loop["effect"], loop["effect"]
    s.pop("link_distance_with_m_online_uncompensated")
    loop = next(d for d in deviations_from_paper(ROBOT, NODE, s) if "latency compensation" in d["what"])
    assert "--no-contrast" in loop["effect"]


def test_reach_by_construction_marks_the_set_up_numbers() -> None:
    s = {"link_distance_without_m": -0.0137, "model_link_distance_without_m": -0.0052,
         "link_distance_with_m_online": 0.0097, "link_distance_with_m_online_uncompensated": 0.0073,
         "link_distance_with_m": 0.0091, "link_distance_min_with_m_live": 0.0006,
         "strong_field_max_velocity_ratio": 1.0,
         "strong_field_at_config_factor": {"dmp_reference_max_velocity_ratio": 31.9},
         "strong_field_cdmp_violations": 0, "strong_field_dmp_violations": 1773, "online_points_outside_limits": 0}
    bc = {b["key"]: b for b in by_construction(ROBOT, s)}
    assert set(bc) == {"link_distance_without_m", "link_distance_with_m_online", "link_distance_with_m",
                       "strong_field_max_velocity_ratio", "strong_field_cdmp_violations",
                       "online_points_outside_limits"}
    assert "link_influence_m = 0.01" in bc["link_distance_with_m_online"]["set_by"]
    assert bc["link_distance_with_m_online"]["contrast"]["value"] == 0.0073
    assert bc["strong_field_max_velocity_ratio"]["contrast"]["value"] == 31.9
    assert bc["strong_field_cdmp_violations"]["contrast"] == {"key": "strong_field_dmp_violations", "value": 1773}
    # --only online: no plan-mode keys, so none of theirs is marked
    online = by_construction(ROBOT, {"link_distance_with_m_online": 0.0097})
    assert [b["key"] for b in online] == ["link_distance_with_m_online"]
