"""What in the ball drop is the paper's and what is ours (plain data: no ROS, no pybullet).

- `effective_settings`: `[ball_drop]` of config/learn.toml with the run's `--set KEY=VALUE`;
- `deviations_from_paper`: summary.json's list of {what, paper, ours, why, effect, where} (and
  `variant`, the row of launch_scripts/ball_drop_variants.sh that measures the effect, if any);
- `by_construction`: summary.json's list of the reported numbers that the set-up fixes, each with
  the parameter that sets it, the reason and the contrast that makes it mean something;
- `start_posture_variant`: the figures of the runs with another start posture (ball_drop.sh
  `--start-torso-pitch`).

Every statement here was checked against the code it names (cdmp/src/...); the figures are
computed from the runs. Tested in sim_bridge/tests/test_experiments_ball_drop.py."""

from __future__ import annotations

import copy
import math
import tomllib
from typing import Any

import numpy as np

from .summary import Skill, exploratory_range, record_torso_pitch, torso_pitch

# what a torso pitch "at" the braking band means [rad]: the braking stops 2 mrad inside the bound,
# rollouts pressed against it end within rounding of the band
AT_BAND_RAD = 1e-4


def effective_settings(learn: dict[str, Any], sets: list[str]) -> dict[str, Any]:
    """config/learn.toml's table ``learn`` with the ``--set KEY=VALUE`` strings ``sets`` applied
    (VALUE as TOML, else as a string), as `cdmp learn --set` applies them."""
    out = copy.deepcopy(learn)
    for s in sets:
        key, sep, text = s.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {s!r}: expected KEY=VALUE")
        try:
            value: Any = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        d = out
        parts = key.split(".")
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = value
    return out


def basis_of(s: Skill) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """(centres, widths, DMP config) of the skill's learned primitive (cdmp::dmp::Basis::new)."""
    cfg = s["primitive"]["config"]
    n = len(s["primitive"]["weights"]) // len(s["joint_names"])
    a_s, wf = float(cfg["alpha_s"]), float(cfg["width_factor"])
    if n == 1:
        c = np.array([math.exp(-0.5 * a_s)])
        return c, np.array([wf / c[0] ** 2]), cfg
    c = np.exp(-a_s * np.arange(n) / (n - 1))
    h = wf / np.diff(c) ** 2
    return c, np.append(h, h[-1]), cfg


def theta_norms(s: Skill) -> tuple[float, float]:
    """|Theta|^2 of the learned shape weights in forcing units and in state units
    (`w_j c_j / (a_z b_z)`, cdmp::pi2::ParameterUnits::State)."""
    c, _, cfg = basis_of(s)
    w = np.asarray(s["primitive"]["weights"], dtype=float).reshape(len(s["joint_names"]), len(c))
    state = w * c / (float(cfg["alpha_z"]) * float(cfg["beta_z"]))
    return float(np.sum(w**2)), float(np.sum(state**2))


def activation_sum_range(s: Skill, duration: float, dt: float) -> tuple[float, float]:
    """min and max over the movement's time steps of `sum_k Psi_k(s_t)` (raw activations): the
    factor by which Eq. 36's weights `(N - i) Psi_j` differ from ours `(N - i) Psi_j / sum_k Psi_k`."""
    c, h, cfg = basis_of(s)
    tau = float(s["primitive"]["tau"])
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    ph = np.exp(-float(cfg["alpha_s"]) * t / tau)
    tot = np.exp(-h[None, :] * (ph[:, None] - c[None, :]) ** 2).sum(axis=1)
    return float(tot.min()), float(tot.max())


def rollouts_at_band(runs: list[Skill], band_lo: float, within: float = AT_BAND_RAD) -> tuple[int, int]:
    """(exploratory rollouts whose torso pitch comes within ``within`` of the braking band's lower
    edge ``band_lo``, exploratory rollouts with positions)."""
    at, n = 0, 0
    for s in runs:
        for r in s["records"]:
            tp = record_torso_pitch(s, r) if r["exploratory"] else np.empty(0)
            if tp.size:
                n += 1
                at += int(tp.min() <= band_lo + within)
    return at, n


def _f(x: float | None, d: int = 3) -> str:
    return "-" if x is None else f"{x:.{d}f}"


def _span(v: list[float], d: int) -> str:
    """'lo-hi' of ``v`` with ``d`` decimals (d < 0: scientific), '-' when empty."""
    if not v:
        return "-"
    f = (lambda x: f"{x:.1e}") if d < 0 else (lambda x: f"{x:.{d}f}")
    lo, hi = f(min(v)), f(max(v))
    return lo if lo == hi else f"{lo}-{hi}"


def deviations_from_paper(learn: dict[str, Any], robot: dict[str, Any], scene: dict[str, Any],
                          runs: list[Skill], summary: dict[str, Any]) -> list[dict[str, Any]]:
    """summary.json's `deviations_from_paper` for the runs ``runs`` under the effective learn.toml
    ``learn``, robot.toml ``robot`` and the `[ball_drop]` table ``scene`` of scenes.toml."""
    bd = learn.get("ball_drop", {})
    pi2 = bd.get("pi2", {})
    kin = robot.get("kinematic_limits", {})
    bounds = list(bd.get("torso_pitch_bounds", [-0.27, 0.32]))
    margin = float(kin.get("position_margin", 0.0))
    at, n = rollouts_at_band(runs, bounds[0] + margin)
    near, _ = rollouts_at_band(runs, bounds[0] + margin, 0.01)
    g_n = float(bd.get("weights", {}).get("gamma_n", 1e-2))
    e_lo, _ = exploratory_range(runs)
    scaling = bd.get("forcing_scaling", "fixed")
    units = pi2.get("parameter_units", "forcing")
    dur, dt = float(bd.get("duration", 2.0)), float(bd.get("dt", 0.01))
    norms = [theta_norms(s) for s in runs if "primitive" in s]
    sums = [activation_sum_range(s, dur, dt) for s in runs[:1] if "primitive" in s]
    start = scene.get("start", {})
    out: list[dict[str, Any]] = [
        {"what": "PI² exploration also passes the velocity/acceleration braking",
         "paper": "exploratory trajectories bounded by the tanh transform alone (Sec. III-C: noise added to "
                  "the CDMP parameters keeps every trajectory inside the limits); PI²'s credit assignment "
                  "(Eq. 35) models that mapping only",
         "ours": f"every CDMP rollout, exploratory ones included, runs through cdmp::feasible: |dq| <= "
                 f"{kin.get('default_velocity', '-')} rad/s, |ddq| <= {kin.get('default_acceleration', '-')} "
                 f"rad/s^2, braking towards [lower + m, upper - m], m = position_margin = {margin} rad; PI² "
                 "credits the noise as drawn, not the braked motion",
         "why": "the project's guarantee: every emitted sample inside the velocity and acceleration limits too",
         "effect": f"{at} of {n} exploratory rollouts reach the braking band {bounds[0] + margin:.3f} rad "
                   f"(within {AT_BAND_RAD} rad; {near} within 0.01 rad; lowest exploratory torso pitch {_f(e_lo)}): "
                   "there the exploration is shaped by the braking, not by tanh; the variant tanh_only "
                   "(ball_drop.kinematic_limits = false) explores through the tanh bound alone",
         "variant": "tanh_only",
         "where": "cdmp/src/tasks/ball_drop/mod.rs (with_kinematic_limits), cdmp/src/feasible.rs, "
                  "config/robot.toml [kinematic_limits]"},
        {"what": "forcing-term scaling without Eq. 24's (g_xi - xi_0)",
         "paper": "[g_t]_j = Psi_j s_t / sum_k Psi_k (g_xi - xi_0) (Eq. 24): the shape scales with the goal",
         "ours": f"forcing_scaling = \"{scaling}\"" + (": k = 1, f = sum_j Psi_j w_j / sum_k Psi_k s"
                                                      if scaling == "fixed" else ""),
         "why": "the goal is learned (Eq. 38): with (g - xi_0) every goal update also rescales the learned "
                "shape, and flips it where a joint's learned goal crosses its start; the projection M_t is "
                "unchanged (the scalar factor cancels in g g^T / g^T g)",
         "effect": "measured by the variant forcing_goal_minus_start of ball_drop_variants.sh (attached as "
                   "variant_result with --variants)",
         "variant": "forcing_goal_minus_start",
         "where": "cdmp/src/dmp/mod.rs ForcingScaling, config/learn.toml [ball_drop] forcing_scaling"},
        {"what": "PI²'s parameters in state units, which also reweights Eq. 40's g_N Theta^T Theta",
         "paper": "Theta = the forcing-term weights; R a weight factor of Eq. 34; g_N Theta^T Theta in Eq. 40",
         "ours": f"parameter_units = \"{units}\": Theta_j = w_j c_j / (a_z b_z) (a legitimate choice of R, "
                 "w = S Theta), and g_N Theta^T Theta is charged on this Theta",
         "why": "in forcing units the weights of these motions are huge (effect), so g_N |w|^2 would outweigh "
                "every other cost term, and equal noise would act through the phase s and leave the end "
                "of the movement unexplored",
         "effect": ("the learned policies' |Theta|^2 is " + _span([v for _, v in norms], 2)
                    + " in state units, |w|^2 " + _span([v for v, _ in norms], -1)
                    + f" in forcing units: g_N Theta^T Theta over the {dur:g} s costs "
                    + _span([g_n * dur * v for _, v in norms], 3) + " here, it would cost "
                    + _span([g_n * dur * v for v, _ in norms], -1)
                    + " in forcing units (a hit costs about 1.3-2.5 in all)"),
         "where": "cdmp/src/pi2/config.rs ParameterUnits, cdmp/src/pi2/mod.rs (scale), config/learn.toml "
                  "[ball_drop.pi2] parameter_units"},
        {"what": "Eq. 36's time average weighted by the normalised activations",
         "paper": "[dTheta]_j = sum_i (N - i) Psi_j,ti [dTheta_ti]_j / sum_i (N - i) Psi_j,ti",
         "ours": "(N - i) Psi_j,ti / sum_k Psi_k,ti, the normalised activation of basis j",
         "why": "the normalised activation is the weight basis j has in the forcing term at t_i",
         "effect": ("sum_k Psi_k over the movement's steps lies in " + (f"[{sums[0][0]:.3f}, {sums[0][1]:.3f}]"
                                                                         if sums else "-")
                    + ": our weights differ from the paper's by that time-varying factor; its effect on the "
                    "learning is not measured (no option restores Eq. 36's raw Psi_j)"),
         "where": "cdmp/src/pi2/update.rs (activations: Basis::normalized), cdmp/src/pi2/weighting.rs time_average"},
        {"what": "g_N Theta^T Theta charged as Eq. 34's control cost",
         "paper": "in the immediate cost of Eq. 40 and, with R, in the control cost of Eq. 34",
         "ours": f"parameter_cost = \"{bd.get('parameter_cost', 'control_cost')}\": once, as Eq. 34's control cost "
                 "on Theta + M_t eps_t with R = 2 g_N dt I",
         "why": "the paper does not say how the two relate; charging it twice would double it",
         "effect": "variants noise_free (same runs) and noisy_unprojected (ball_drop_variants.sh)",
         "variant": "noise_free",
         "where": "cdmp/src/tasks/ball_drop/learner.rs pi2_config"},
        {"what": "PI²'s probabilities and noise magnitudes",
         "paper": "P = exp(-S / lambda) / sum; noise covariances not given",
         "ours": f"exp(-h (S - min) / (max - min)), h = {pi2.get('h', 10.0)}; shape std "
                 f"{pi2.get('shape_noise_std', '-')} per step, goal std {pi2.get('goal_noise_std', '-')} per rollout, "
                 f"decay {pi2.get('noise_decay', '-')}, noise_mode \"{pi2.get('noise_mode', '-')}\"",
         "why": "the usual practical form of PI² (Theodorou et al. 2010); the noise magnitudes were chosen on "
                "the kinematic stand-in (BallDropTask::model_outcome), not on the simulator",
         "effect": "the first-success figures depend on them: variants shape_std_*, h_*, per_rollout",
         "variant": "h_5",
         "where": "cdmp/src/pi2/weighting.rs costs_to_weights, config/learn.toml [ball_drop.pi2]"},
        {"what": "the wrong cup estimate of the initial policy",
         "paper": "a realistic wrong estimation of the cup position (not quantified)",
         "ours": f"cup + cup_estimate_offset = cup + {bd.get('cup_estimate_offset', '-')} m; goal posture = IK "
                 f"{bd.get('release_height', '-')} m above it; the initial policy is the straight line per joint "
                 "(the paper's), imitated in xi",
         "why": "an offset large enough that the initial drop clearly misses",
         "effect": "the initial policy is one deterministic rollout (no noise, same start and goal for every "
                   "seed): its miss is set by the offset",
         "where": "cdmp/src/tasks/ball_drop/mod.rs, config/learn.toml [ball_drop] cup_estimate_offset"},
        {"what": "the start posture",
         "paper": "only x0 = (0.312, 0.190, 0.790) m is given",
         "ours": f"[ball_drop.start] of scenes.toml, an IK-from-home choice (torso pitch "
                 f"{_f(start.get('torso_pitch'))} rad)"
                 + (f"; this run: torso pitch held at {bd['start_torso_pitch']} rad (start_torso_pitch)"
                    if "start_torso_pitch" in bd else ""),
         "why": "x0 is reachable with the torso pitch anywhere in about [-0.25, +0.29] rad; the IK from "
                "home picks one",
         "effect": "with the straight-line initial policy the learned torso extremes sit near the line's "
                   "endpoints, so the start fixes one of them: see start_posture_variant",
         "where": "config/scenes.toml [ball_drop.start], cdmp/src/tasks/ball_drop/mod.rs held_torso_start"},
        {"what": "the board's placement",
         "paper": "a board between the starting position and the final position of the end effector",
         "ours": "a horizontal board 1.2 cm above the hand at the start, its edge (y = 0.16 m) between the start "
                 "(y = 0.190) and the cup (y = 0.113): the hand starts under it and leaves sideways",
         "why": "the paper gives no coordinates; this placement makes the field of Eq. 30-31 act from the start",
         "effect": "not measured (no variant with the board between start and goal)",
         "where": "config/scenes.toml [[ball_drop.obstacles]]"},
    ]
    return out


def by_construction(learn: dict[str, Any], robot: dict[str, Any], summary: dict[str, Any]) -> list[dict[str, Any]]:
    """summary.json's `by_construction`: each reported number the set-up fixes, with the
    parameter that sets it, why, and the contrast that makes it mean something."""
    bd = learn.get("ball_drop", {})
    bounds = list(bd.get("torso_pitch_bounds", [-0.27, 0.32]))
    margin = float(robot.get("kinematic_limits", {}).get("position_margin", 0.0))
    s = summary
    ctrl = "dmp_control_rollouts" in s
    init = s.get("initial_policy_success", [])
    out: list[dict[str, Any]] = [
        {"key": "exploratory_limit_violations", "value": s.get("exploratory_limit_violations"),
         "set_by": "the tanh transform and the output clamp (cdmp::bounded::Limits::position clamps every "
                   "position into [lower, upper]), the braking of cdmp::feasible",
         "reason": "a CDMP reference cannot leave the limits; the count checks the implementation, it does "
                   "not measure the learning",
         "contrast": {"key": "dmp_control_rollouts_outside",
                      "value": f"{s['dmp_control_rollouts_outside']} of {s['dmp_control_rollouts']}" if ctrl
                      else "not run (--no-control)"}},
        {"key": "exploratory_torso_pitch_min", "value": s.get("exploratory_torso_pitch_min"),
         "set_by": f"torso_pitch_bounds[0] + kinematic_limits.position_margin = {bounds[0]} + {margin} = "
                   f"{bounds[0] + margin:.3f} rad",
         "reason": "rollouts pressed against the lower bound stop at the braking band, not at tanh's asymptote",
         "contrast": {"key": "dmp_control_exploratory_torso_pitch_min",
                      "value": s.get("dmp_control_exploratory_torso_pitch_min") if ctrl else "not run (--no-control)"}},
        {"key": "initial_policy_success", "value": f"{sum(init)} of {len(init)}",
         "set_by": f"ball_drop.cup_estimate_offset = {bd.get('cup_estimate_offset')} m",
         "reason": "the initial policy is the same deterministic rollout in every run (no noise, same start "
                   "and goal): one outcome counted once per run",
         "contrast": {"key": "initial_policy_ball_miss_m", "value": s.get("initial_policy_ball_miss_m")}},
        {"key": "first_success_rollouts_mean", "value": s.get("first_success_rollouts_mean"),
         "set_by": "the noise settings ([ball_drop.pi2] shape_noise_std, goal_noise_std, h), chosen on the "
                   "kinematic stand-in, and the seeds",
         "reason": "not a property of CDMPs: it moves with the noise, and the mean is pulled by the slowest runs",
         "contrast": {"key": "first_success_rollouts_median", "value": s.get("first_success_rollouts_median")}},
    ]
    return out


def start_posture_variant(runs: list[Skill], pitch: float, default: dict[str, Any]) -> dict[str, Any]:
    """The figures of the runs ``runs`` with the start torso pitch held at ``pitch`` (the hand at
    x0), next to the default set-up's (the summary ``default``)."""
    tp = [torso_pitch(s) for s in runs]
    e_lo, e_hi = exploratory_range(runs)
    firsts = [s.get("first_success_rollout") for s in runs]
    found = [f for f in firsts if f is not None]
    final_ok = [bool(s["eval_success"][-1]) if s["eval_success"] else False for s in runs]
    starts = [float(s["start"][s["joint_names"].index("torso_pitch")]) for s in runs if "start" in s]
    return {
        "start_torso_pitch": pitch,
        "start_torso_pitch_measured": starts[0] if starts else None,
        "runs": len(runs),
        "seeds": [s["seed"] for s in runs],
        "torso_pitch_min": float(min(t.min() for t in tp)) if tp else None,
        "torso_pitch_max": float(max(t.max() for t in tp)) if tp else None,
        "exploratory_torso_pitch_min": e_lo,
        "exploratory_torso_pitch_max": e_hi,
        "first_success_rollouts": firsts,
        "first_success_rollouts_median": float(np.median(found)) if found else None,
        "final_success_rate": float(np.mean(final_ok)) if runs else 0.0,
        "exploratory_limit_violations": sum(int(r["sent_limit_violations"]) + int(r["bridge_limit_violations"])
                                            + int(r.get("measured_limit_violations", 0))
                                            for s in runs for r in s["records"] if r["exploratory"]),
        "default_start_torso_pitch": default.get("start_torso_pitch"),
        "default_torso_pitch_min": default.get("torso_pitch_min"),
        "default_torso_pitch_max": default.get("torso_pitch_max"),
        "default_exploratory_torso_pitch_min": default.get("exploratory_torso_pitch_min"),
        "default_exploratory_torso_pitch_max": default.get("exploratory_torso_pitch_max"),
        "paper_torso_pitch_min": -0.25,
        "paper_torso_pitch_max": 0.29,
    }
