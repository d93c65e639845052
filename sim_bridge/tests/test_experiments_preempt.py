"""The preemption experiment's pure parts (cdmp_experiments.preempt.metrics, .schedule, .summary) on
synthetic 1 kHz reference logs: no ROS, no pybullet."""

from __future__ import annotations

import numpy as np
import pytest

from cdmp_experiments.preempt.metrics import (
    JointLimits,
    bars,
    combine,
    measured_violations,
    moving_before,
    reference_metrics,
    run_metrics,
    valid_steps,
)
from cdmp_experiments.preempt.published import (
    handover_metrics,
    interpolated_metrics,
    published_metrics,
    quintic,
    sample_at,
)
from cdmp_experiments.preempt.schedule import EVENT_GAP_S, goal_in, make_schedule, narrowed_limits, pad_of
from cdmp_experiments.preempt.summary import summarize
from sim_bridge.reflog import ReferenceLogData, TrajectoryEvent

HZ = 1000.0
DT = 1.0 / HZ
A_MAX = np.array([25.0, 25.0])
V_MAX = np.array([5.0, 5.0])
LIMITS = JointLimits(["j0", "j1"], V_MAX, A_MAX, np.array([-1.0, -1.0]), np.array([1.0, 1.0]))


def ramp(n: int = 1000, a: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """(t, dq): joint 0 accelerates at ``a`` from rest, joint 1 holds."""
    t = np.arange(n) * DT
    dq = np.zeros((n, 2))
    dq[:, 0] = a * t
    return t, dq


def event(t: float, accepted: bool = True) -> TrajectoryEvent:
    return TrajectoryEvent(t=t, wall_ns=0, stamp_ns=0, t_start=t, points=10, joints=["j0", "j1"],
                           first_positions=[0.0, 0.0], first_velocities=[], reference_velocity=[0.0, 0.0],
                           accepted=accepted)


def log_of(t: np.ndarray, dq: np.ndarray, events: list[TrajectoryEvent] | None = None,
           q: np.ndarray | None = None) -> ReferenceLogData:
    qr = np.cumsum(dq, axis=0) * DT
    return ReferenceLogData(["j0", "j1"], HZ, t, (t * 1e9).astype(np.int64) + 10**18, qr, dq, np.zeros_like(dq),
                            qr if q is None else q, events or [], 0, {"lag_events": 1, "dropped_s": 0.05})


def test_a_smooth_ramp_within_the_limits_has_no_jump() -> None:
    t, dq = ramp(a=25.0)                 # exactly a_max: ratio 1, not a jump
    m = reference_metrics(t, dq, V_MAX, A_MAX, HZ, ["j0", "j1"])
    assert m["reference_max_acceleration_ratio"] == pytest.approx(1.0, rel=1e-9)
    assert m["reference_velocity_jumps"] == 0 and m["worst_velocity_steps"] == []
    assert m["reference_max_velocity_ratio"] == pytest.approx(25.0 * 0.999 / 5.0)
    assert m["reference_max_jerk"] == pytest.approx(0.0, abs=1e-3)
    assert m["velocity_ratio_per_joint"]["j1"] == 0.0


def test_a_velocity_step_is_a_jump() -> None:
    """A plan that starts at rest while the reference moves: one step of 0.5 rad/s in 1 ms
    (500 rad/s^2, 20 x a_max) is counted, named and dominates the ratio and the jerk."""
    t, dq = ramp(a=10.0)
    dq[600:, 0] = 0.0                     # the preempting plan starts at rest
    m = reference_metrics(t, dq, V_MAX, A_MAX, HZ, ["j0", "j1"])
    assert m["reference_velocity_jumps"] == 1
    assert m["velocity_jumps_per_joint"] == {"j0": 1, "j1": 0}
    w = m["worst_velocity_steps"][0]
    assert w["joint"] == "j0" and w["t"] == pytest.approx(0.6) and w["dv"] == pytest.approx(-5.99, abs=1e-9)
    assert m["reference_max_acceleration_ratio"] == pytest.approx(5.99 / DT / 25.0, rel=1e-6)
    assert m["reference_max_jerk"] > 1e6


def test_the_tolerance_is_one_percent_over_a_max_dt() -> None:
    t = np.arange(3) * DT
    for dv, jumps in ((25.0 * DT * 1.009, 0), (25.0 * DT * 1.011, 1)):
        dq = np.array([[0.0, 0.0], [dv, 0.0], [dv, 0.0]])
        assert reference_metrics(t, dq, V_MAX, A_MAX, HZ)["reference_velocity_jumps"] == jumps


def test_two_joints_stepping_at_once_are_one_jumping_step() -> None:
    t, dq = ramp()
    dq[300:, :] += 1.0
    m = reference_metrics(t, dq, V_MAX, A_MAX, HZ)
    assert m["reference_velocity_jumps"] == 1
    assert m["velocity_jumps_per_joint"] == {"joint 0": 1, "joint 1": 1}


def test_gaps_in_simulated_time_are_not_differenced() -> None:
    """A reset (time back to 0) or a missing stretch: the velocity change across it is no jump."""
    t = np.concatenate([np.arange(100) * DT, np.arange(100) * DT, 1.0 + np.arange(100) * DT])
    dq = np.concatenate([np.full((100, 2), 1.0), np.zeros((100, 2)), np.full((100, 2), 2.0)])
    assert valid_steps(t, HZ).sum() == 297
    m = reference_metrics(t, dq, V_MAX, A_MAX, HZ)
    assert m["reference_velocity_jumps"] == 0 and m["reference_max_acceleration_ratio"] == 0.0


def test_velocity_ratio_counts_any_sample_over_v_max() -> None:
    t, dq = ramp(n=10)
    dq[5, 1] = -5.5
    m = reference_metrics(t, dq, V_MAX, A_MAX, HZ, ["j0", "j1"])
    assert m["reference_max_velocity_ratio"] == pytest.approx(1.1)
    assert m["velocity_ratio_per_joint"]["j1"] == pytest.approx(1.1)


def test_moving_before_looks_at_the_last_step_before_the_instant() -> None:
    t = np.arange(10) * DT
    dq = np.zeros((10, 2))
    dq[3:6, 1] = 0.002
    got = moving_before(np.array([0.0, 0.0035, 0.006, 0.0065, 0.5]), t, dq)
    # 0: nothing before; 3.5 ms: step 3 moves; 6 ms: step 5 moves; 6.5 ms: step 6 rests; 0.5 s: rests
    assert got.tolist() == [False, True, True, False, False]
    assert moving_before(np.array([0.0035]), t, dq, threshold=0.003).tolist() == [False]
    assert moving_before(np.zeros(0), t, dq).shape == (0,)


def test_measured_violations_count_samples_outside() -> None:
    q = np.array([[0.0, 0.0], [1.001, 0.0], [1.002, -1.003], [0.5, 1.0]])
    m = measured_violations(q, LIMITS.urdf_lower, LIMITS.urdf_upper, LIMITS.joints)
    assert m["measured_violations"] == 3 and m["measured_violation_steps"] == 2
    assert m["measured_max_excursion_rad"] == pytest.approx(0.003)
    assert m["measured_violations_per_joint"] == {"j0": 2, "j1": 1}
    assert measured_violations(np.zeros((5, 2)), LIMITS.urdf_lower, LIMITS.urdf_upper)["measured_violations"] == 0


def test_run_metrics_preemptions_splices_and_goals() -> None:
    """Three trajectories: the first from rest, two while moving (preemptions); a refused one is
    not counted; the goals sent while moving counted on the system-clock axis of the steps."""
    t, dq = ramp(a=1.0)
    dq[:200] = 0.0                                  # at rest until 0.2 s
    ev = [event(0.1), event(0.4), event(0.7), event(0.8, accepted=False)]
    q = np.zeros((len(t), 2))
    q[900, 0] = 1.5                                 # one measured sample outside
    d = log_of(t, dq, ev, q)
    sent = [10**18 + int(0.05e9), 10**18 + int(0.45e9)]
    plan = run_metrics(d, LIMITS, "plan", sent)
    assert plan["trajectories"] == 3 and plan["trajectories_refused"] == 1
    assert plan["preemptions"] == 2 and plan["splices"] == 0 and plan["goal_preemptions"] == 1
    assert plan["measured_violations"] == 1 and plan["lag_events"] == 1 and plan["dropped_s"] == 0.05
    online = run_metrics(d, LIMITS, "online")
    assert online["splices"] == 3 and "goal_preemptions" not in online
    with pytest.raises(ValueError, match="joints"):
        run_metrics(d, JointLimits(["x", "y"], V_MAX, A_MAX, LIMITS.urdf_lower, LIMITS.urdf_upper), "plan")


def test_combine_sums_counts_and_maxes_ratios() -> None:
    a = {"preemptions": 3, "splices": 0, "reference_velocity_jumps": 2, "reference_max_acceleration_ratio": 20.0,
         "reference_max_velocity_ratio": 0.5, "measured_violations": 0}
    b = {"preemptions": 100, "splices": 100, "reference_velocity_jumps": 0, "reference_max_acceleration_ratio": 1.0,
         "reference_max_velocity_ratio": 0.9, "measured_violations": 4}
    c = combine([a, b])
    assert c["preemptions"] == 103 and c["splices"] == 100 and c["reference_velocity_jumps"] == 2
    assert c["reference_max_acceleration_ratio"] == 20.0 and c["reference_max_velocity_ratio"] == 0.9
    assert c["measured_violations"] == 4 and "reference_max_jerk" not in c


def test_bars() -> None:
    ok = {"reference_max_velocity_ratio": 1.0, "reference_max_acceleration_ratio": 1.01, "reference_velocity_jumps": 0,
          "measured_violations": 0, "preemptions": 50}
    assert all(bars(ok).values())
    for k, v in (("reference_max_velocity_ratio", 1.0001), ("reference_max_acceleration_ratio", 1.02),
                 ("reference_velocity_jumps", 1), ("measured_violations", 1), ("preemptions", 49)):
        b = bars(ok | {k: v})
        assert sum(not x for x in b.values()) == 1
    assert not all(bars({}).values())


def test_schedule_is_seeded_and_gives_room_to_the_events() -> None:
    s = make_schedule(56, 7, seed=3)
    again = make_schedule(56, 7, seed=3)
    assert np.array_equal(s.at, again.at) and np.array_equal(s.fractions, again.fractions)
    assert not np.array_equal(s.at, make_schedule(56, 7, seed=4).at)
    gaps = np.diff(s.at)
    assert len(s) == 56 and s.at[0] == 0.0 and gaps.min() >= 0.3 and gaps.max() <= 1.2
    assert s.limits_after == 18 and s.cancel_after == 37
    assert gaps[s.limits_after] >= EVENT_GAP_S and gaps[s.cancel_after] >= EVENT_GAP_S
    with pytest.raises(ValueError):
        make_schedule(3, 7, 1)


def test_goals_lie_inside_the_padded_limits() -> None:
    lo, hi = np.array([-1.0, 0.0]), np.array([1.0, 0.1])
    pad = pad_of(lo, hi)
    assert pad.tolist() == pytest.approx([0.1, 0.02])
    for f in (np.zeros(2), np.ones(2), np.array([0.5, 0.25])):
        g = goal_in(f, lo, hi)
        assert np.all(g >= lo + pad - 1e-12) and np.all(g <= hi - pad + 1e-12)
    assert goal_in(np.array([0.5, 0.5]), lo, hi).tolist() == pytest.approx([0.0, 0.05])


def test_narrowed_limits_contain_the_motion_and_stay_inside_the_urdf() -> None:
    q = np.array([0.0, 0.5, -0.2])
    goal = np.array([0.05, -0.5, 0.8])              # joints 1 and 2 have the most motion left
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    idx, new_lo, new_hi = narrowed_limits(q, goal, lo, hi, lo, hi)
    assert idx == [1, 2]
    assert new_lo.tolist() == pytest.approx([-1.0, -0.75, -0.45])
    assert new_hi.tolist() == pytest.approx([1.0, 0.75, 1.0 - 1e-3])   # clipped inside the URDF limit
    assert np.all(new_lo < q) and np.all(q < new_hi)
    with pytest.raises(ValueError, match="not inside"):
        narrowed_limits(np.array([0.0, 2.0, 0.0]), goal, lo, hi, lo, hi)


def test_summary_overall_per_mode_contrast_and_bars() -> None:
    t, dq = ramp(a=1.0)
    d = log_of(t, dq, [event(0.1 + 0.01 * k) for k in range(60)])
    plan = run_metrics(d, LIMITS, "plan", [10**18 + int((0.1 + 0.01 * k) * 1e9) for k in range(60)])
    online = run_metrics(d, LIMITS, "online", [10**18 + int(0.5e9)])
    s = summarize({"plan": plan, "online": online}, ["plan", "online"], "plan_rest",
                  {"plan_rest": "the node refused start_velocity"}, {}, LIMITS, {"seed": 1})
    assert s["preemptions"] == 120 and s["splices"] == 60 and s["goal_preemptions"] == 61
    assert s["modes"]["plan"]["preemptions"] == 60
    assert s["contrast_start_at_rest"] == {"skipped": "the node refused start_velocity"}
    assert s["bars"]["plan"]["goal_preemptions >= 50"] and not s["bars"]["online"]["goal_preemptions >= 50"]
    assert s["bars"]["overall"]["preemptions >= 50"] and not s["bars_met"]
    assert s["seed"] == 1 and s["limits"]["a_max"] == [25.0, 25.0]


def test_published_metrics_per_trajectory() -> None:
    """Two trajectories of 3 points (10 ms): the first within a_max, the second with an
    acceleration field of 4 a_max and a velocity step of 2 a_max dt; the step between the last
    point of one and the first of the next is not a step."""
    n = np.array([3, 3])
    t = np.array([0.0, 0.01, 0.02, 0.0, 0.01, 0.02])
    V = np.array([[0.0, 0.0], [0.2, 0.0], [0.4, 0.0], [5.0, 0.0], [5.5, 0.0], [5.5, 0.0]])
    A = np.array([[20.0, 0.0], [20.0, 0.0], [20.0, 0.0], [0.0, 0.0], [100.0, 0.0], [0.0, 0.0]])
    m = published_metrics(n, t, V, A, V_MAX * 2, A_MAX)
    assert m["published_trajectories"] == 2 and m["published_points"] == 6
    assert m["points_max_acceleration_ratio"] == pytest.approx(4.0) and m["points_acceleration_over"] == 1
    assert m["points_max_velocity_step_ratio"] == pytest.approx(2.0) and m["points_velocity_steps_over"] == 1
    # the first trajectory is consistent (dv/dt = 20 = mean of a); the second's step 0 -> 1: 50 - 50 = 0, 1 -> 2: 0 - 50
    assert m["points_max_acceleration_mismatch_ratio"] == pytest.approx(2.0)
    assert published_metrics(np.zeros(0), np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)), V_MAX, A_MAX) == \
        {"published_trajectories": 0, "published_points": 0}


def mj(t: np.ndarray, d: float = 0.3, T: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A minimum-jerk move of ``d`` over ``T`` (one joint): p, v, a at ``t``."""
    s = np.clip(t / T, 0, 1)
    return (d * (10 * s**3 - 15 * s**4 + 6 * s**5), d * (30 * s**2 - 60 * s**3 + 30 * s**4) / T,
            d * (60 * s - 180 * s**2 + 120 * s**3) / T**2)


def test_quintic_reproduces_minimum_jerk_and_interpolates_consistent_points_within_a_max() -> None:
    t = np.linspace(0.0, 0.5, 51)
    p, v, a = (x[:, None] for x in mj(t))
    c = quintic(0.01, p[10], v[10], a[10], p[11], v[11], a[11])
    _, _, a_mid = (x[0] for x in mj(np.array([0.105])))
    assert 2 * c[2, 0] + 6 * c[3, 0] * 0.005 + 12 * c[4, 0] * 0.005**2 + 20 * c[5, 0] * 0.005**3 == \
        pytest.approx(a_mid, rel=1e-9)
    q, dq = sample_at(t, p, v, a, 0.105)
    assert q[0] == pytest.approx(mj(np.array([0.105]))[0][0], rel=1e-9)
    peak = float(np.abs(a).max())                 # 5.77 d / T^2 = 6.93 rad/s^2
    m = interpolated_metrics(np.array([51]), t, p, v, a, np.array([peak * 1.001]))
    assert m["interpolated_max_acceleration_ratio"] == pytest.approx(1.0, abs=2e-3)
    assert m["interpolated_trajectories_over"] == 0 and m["points_max_position_mismatch_rad"] < 1e-6


def test_positions_inconsistent_with_velocities_show_in_the_interpolation() -> None:
    """A stop whose points hold the position while the velocity ramps down (within a_max dt):
    the points pass, the quintic between them does not (3.7 x a_max here: the steps seen in the runs)."""
    t = np.array([0.0, 0.01, 0.02])
    P = np.array([[0.5], [0.5], [0.5]])
    V = np.array([[-0.25], [0.0], [0.0]])
    A = np.array([[25.0], [0.0], [0.0]])
    assert published_metrics(np.array([3]), t, V, A, V_MAX[:1], A_MAX[:1])["points_velocity_steps_over"] == 0
    m = interpolated_metrics(np.array([3]), t, P, V, A, A_MAX[:1])
    assert m["interpolated_max_acceleration_ratio"] == pytest.approx(3.68, abs=0.01)
    assert m["interpolated_trajectories_over"] == 1
    assert m["points_max_position_mismatch_rad"] == pytest.approx(0.25 * 0.01 / 2 - 25 * 1e-4 / 12)
    assert m["interpolated_worst"] == {"trajectory": 0, "interval": 0, "t": 0.0}


def test_handover_compares_the_first_point_with_the_previous_trajectory_at_that_instant() -> None:
    """Two stamped plans: the second starts 0.2 s after the first on the first's state there (no
    difference), a third starts at rest where the reference moves (the velocity difference)."""
    t = np.linspace(0.0, 0.5, 51)
    p, v, a = (x[:, None] for x in mj(t))
    tb = t[:31]
    p2, v2, a2 = p[20:], v[20:], a[20:]           # the first plan from 0.2 s on, re-timed from 0
    p3 = p[30:31].repeat(31, axis=0)
    z = np.zeros_like(p3)
    n = np.array([51, 31, 31])
    T = np.concatenate([t, tb, tb])
    P, V, A = np.vstack([p, p2, p3]), np.vstack([v, v2, z]), np.vstack([a, a2, z])
    stamps = np.array([10**18, 10**18 + 200_000_000, 10**18 + 300_000_000])
    m = handover_metrics(n, stamps, T, P, V, A)
    assert m["handovers"] == 2
    assert m["handover_max_position_difference_rad"] < 1e-9
    assert m["handover_max_velocity_difference"] == pytest.approx(float(v[30, 0]), rel=1e-9)
    assert m["handover_worst"]["trajectory"] == 2
    assert handover_metrics(n, np.array([0, 0, 0]), T, P, V, A)["handovers"] == 0
