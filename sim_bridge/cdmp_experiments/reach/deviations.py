"""What in the reaching experiment is the paper's and what is ours (plain data: no ROS, no
pybullet): summary.json's `deviations_from_paper` ({what, paper, ours, why, effect, where}) and
`by_construction` (the reported numbers the set-up fixes, each with the parameter that sets it,
the reason and the contrast). Every statement was checked against the code it names; the figures
come from the summary. Tested in sim_bridge/tests/test_experiments_reach.py."""

from __future__ import annotations

from typing import Any

# the paper's penetration of the board by the upper arm without coupling [m] (Sec. IV-B)
PAPER_PENETRATION_M = 0.0137


def _cm(x: Any) -> str:
    return f"{100.0 * float(x):+.2f} cm" if isinstance(x, (int, float)) else "-"


def _num(x: Any, d: int = 3) -> str:
    return f"{float(x):.{d}f}" if isinstance(x, (int, float)) else "-"


def deviations_from_paper(robot: dict[str, Any], node: dict[str, Any], s: dict[str, Any]) -> list[dict[str, Any]]:
    """`deviations_from_paper` of the reaching summary ``s`` under config/robot.toml ``robot`` and
    config/node.toml ``node``."""
    cp = robot.get("coupling", {})
    kin = robot.get("kinematic_limits", {})
    on = node.get("online", {})
    has_contrast = "link_distance_with_m_online_uncompensated" in s
    return [
        {"what": "the board placement",
         "paper": "a board at the final position of the upper arm; the link 1.37 cm inside it without coupling",
         "ours": "the board placed so that the upper arm penetrates it by exactly 1.37 cm at the final pose of "
                 "the uncoupled plan (pybullet convex hull; normal perpendicular to the arm's axis)",
         "why": "the paper gives no board coordinates",
         "effect": "the distance without coupling is an input, not a result (by_construction)",
         "where": "sim_bridge/sim_bridge/scenegen.py reaching_board, cdmp/src/tasks/reach.rs place_board"},
        {"what": "the constant link field's strength and influence distance",
         "paper": "a simple constant potential field (no values)",
         "ours": f"[coupling] link_strength = {cp.get('link_strength', '-')} m/s^2 along the normal below "
                 f"link_influence_m = {cp.get('link_influence_m', '-')} m",
         "why": "the paper gives none; the influence distance sets where the arm settles",
         "effect": "the final distance with coupling is the influence distance (by_construction)",
         "where": "config/robot.toml [coupling], cdmp/src/coupling/link_distance.rs"},
        {"what": "damping on the link field in the online loop",
         "paper": "the constant field alone",
         "ours": f"[online] link_damping = {on.get('link_damping', '-')} 1/s on the link point's normal velocity "
                 f"while the field acts and {on.get('link_damping_margin_m', '-')} m beyond (plan mode: none)",
         "why": "the constant field is a relay: without damping the link bounces off the influence zone",
         "effect": (f"damping off alone: ripple {_num(s.get('online_ripple_m_no_damping'), 4)} vs "
                    f"{_num(s.get('online_ripple_m'), 4)} m, final distance "
                    f"{_cm(s.get('link_distance_with_m_online_no_damping'))}"
                    if "online_ripple_m_no_damping" in s else
                    "not measured in this run (reach_e2e.py --no-one-off or --no-contrast)"),
         "where": "config/node.toml [online] link_damping, cdmp_node online loop"},
        {"what": "latency compensation, distance-driven segments and stamped segments in the online loop",
         "paper": "coupling from the measured distances (no latency handling described)",
         "ours": f"latency_compensation = {on.get('latency_compensation', '-')} (d(q) = d_m + n . (p(q) - p_m)), "
                 f"react_to_distances = {on.get('react_to_distances', '-')}, "
                 f"stamp_segments = {on.get('stamp_segments', '-')}",
         "why": "a measured distance describes the robot tens of milliseconds ago",
         "effect": (f"the contrast with all three off at once (damping kept): final distance "
                    f"{_cm(s.get('link_distance_with_m_online_uncompensated'))} vs "
                    f"{_cm(s.get('link_distance_with_m_online'))}, ripple "
                    f"{_num(s.get('online_ripple_m_uncompensated'), 4)} vs {_num(s.get('online_ripple_m'), 4)} m; "
                    + (f"off alone: latency compensation ripple "
                       f"{_num(s.get('online_ripple_m_no_latency_compensation'), 4)} m, stamps "
                       f"{_num(s.get('online_ripple_m_no_stamping'), 4)} m"
                       if "online_ripple_m_no_stamping" in s else "not separated in this run (--no-one-off)")
                    if has_contrast else "not measured in this run (--no-contrast)"),
         "where": "config/node.toml [online], sim_bridge/cdmp_experiments/reach/online.py UNCOMPENSATED"},
        {"what": "velocity and acceleration limits on every reference",
         "paper": "positions bounded by the tanh transform",
         "ours": f"cdmp::feasible: |dq| <= {kin.get('default_velocity', '-')} rad/s, |ddq| <= "
                 f"{kin.get('default_acceleration', '-')} rad/s^2, braking {kin.get('position_margin', '-')} rad "
                 "inside the limits",
         "why": "under a very strong field the bounded reference is otherwise too fast for the plant "
                "(strong_field_at_config_factor)",
         "effect": "the strong-field reference runs at the limits (by_construction)",
         "where": "cdmp/src/feasible.rs, config/robot.toml [kinematic_limits]"},
        {"what": "the strong field's factor and the plan mode's link model",
         "paper": "\"very high strength\" (no value); distances from the simulation",
         "ours": f"x{_num(s.get('strong_factor'), 0)} in the simulator, x{_num(s.get('strong_factor_config'), 0)} "
                 "in the model; plan mode couples to a capsule of radius 3 cm, the online loop to pybullet's "
                 "convex-hull distances",
         "why": "the paper gives no factor; the capsule lets the node plan without the simulator",
         "effect": (f"plan mode ends at {_cm(s.get('link_distance_with_m'))} in the simulator, its model at "
                    f"{_cm(s.get('model_link_distance_with_m'))}"),
         "where": "config/robot.toml [coupling] strong_factor, cdmp/src/tasks/reach.rs"},
    ]


def by_construction(robot: dict[str, Any], s: dict[str, Any]) -> list[dict[str, Any]]:
    """`by_construction` of the reaching summary ``s``: the numbers the set-up fixes (those ``s``
    reports)."""
    cp = robot.get("coupling", {})
    infl = float(cp.get("link_influence_m", 0.01))
    out: list[dict[str, Any]] = [
        {"key": "link_distance_without_m", "value": s.get("link_distance_without_m"),
         "set_by": f"the board placement (penetration {PAPER_PENETRATION_M} m, the paper's figure)",
         "reason": "the board is placed to reproduce the paper's -1.37 cm",
         "contrast": {"key": "model_link_distance_without_m", "value": s.get("model_link_distance_without_m")}},
        {"key": "link_distance_with_m_online", "value": s.get("link_distance_with_m_online"),
         "set_by": f"[coupling] link_influence_m = {infl} m",
         "reason": "the constant field acts only below the influence distance, so the arm settles at its edge",
         "contrast": {"key": "link_distance_with_m_online_uncompensated",
                      "value": s.get("link_distance_with_m_online_uncompensated")}},
    ]
    if "link_distance_with_m" in s:
        out += [
            {"key": "link_distance_with_m", "value": s.get("link_distance_with_m"),
             "set_by": f"[coupling] link_influence_m = {infl} m (in the node's capsule model)",
             "reason": "the plan settles at the model's influence distance; the simulator's hull differs by mm",
             "contrast": {"key": "link_distance_min_with_m_live", "value": s.get("link_distance_min_with_m_live")}},
            {"key": "strong_field_max_velocity_ratio", "value": s.get("strong_field_max_velocity_ratio"),
             "set_by": "[kinematic_limits] default_velocity (cdmp::feasible caps |dq| at v_max)",
             "reason": "1.000 is the limit itself: the strong field saturates the reference",
             "contrast": {"key": "strong_field_at_config_factor.dmp_reference_max_velocity_ratio",
                          "value": (s.get("strong_field_at_config_factor") or {}).get(
                              "dmp_reference_max_velocity_ratio")}},
            {"key": "strong_field_cdmp_violations", "value": s.get("strong_field_cdmp_violations"),
             "set_by": "the tanh transform and the output clamp (cdmp::bounded::Limits::position)",
             "reason": "a CDMP reference cannot leave the limits; what is measured is that the plant follows it",
             "contrast": {"key": "strong_field_dmp_violations", "value": s.get("strong_field_dmp_violations")}},
        ]
    if "online_points_outside_limits" in s:
        out.append({"key": "online_points_outside_limits", "value": s.get("online_points_outside_limits"),
                    "set_by": "the tanh transform and the output clamp",
                    "reason": "every streamed point is a CDMP output",
                    "contrast": {"key": "strong_field_dmp_violations", "value": s.get("strong_field_dmp_violations")}})
    return [b for b in out if b["key"] in s]
