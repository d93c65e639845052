"""The preemption experiment's summary.json from the figures of each run, pure: the CDMP runs per
mode and overall (the issue's keys at the top level are the overall ones), the contrast, the bars,
and what the node did with the limit change and the cancel."""

from __future__ import annotations

from typing import Any

from .metrics import BAR_PREEMPTIONS, JointLimits, bars, combine

KEYS = ("preemptions", "splices", "reference_max_velocity_ratio", "reference_max_acceleration_ratio",
        "reference_velocity_jumps", "measured_violations", "reference_max_jerk")


def summarize(figures: dict[str, dict[str, Any]], cdmp: list[str], contrast: str | None,
              skipped: dict[str, str], events: dict[str, dict[str, Any]], limits: JointLimits,
              settings: dict[str, Any]) -> dict[str, Any]:
    """``figures``: run tag -> ``metrics.run_metrics`` (+ goal counts); ``cdmp``: the tags of the
    CDMP runs (their modes' figures combine into the overall); ``contrast``: the tag of the
    start-at-rest run (None: not run); ``skipped``: tag -> why a run did not take place;
    ``events``: tag -> the limit change and cancel records."""
    ran = [t for t in cdmp if t in figures]
    overall = combine([figures[t] for t in ran])
    out: dict[str, Any] = {k: overall.get(k) for k in KEYS}
    out["goal_preemptions"] = overall.get("goal_preemptions")
    out["modes"] = {figures[t]["mode"]: figures[t] for t in ran}
    out["overall"] = overall
    if contrast is not None and contrast in figures:
        out["contrast_start_at_rest"] = figures[contrast]
    elif contrast is not None:
        out["contrast_start_at_rest"] = {"skipped": skipped.get(contrast, "not run")}
    out["skipped"] = skipped
    out["bars"] = {"overall": bars(overall)}
    for t in ran:
        # per mode: the goals sent while the arm moved (in online mode every segment is a preemption)
        out["bars"][figures[t]["mode"]] = bars(figures[t], "goal_preemptions")
    out["bars_met"] = bool(ran) and all(all(b.values()) for b in out["bars"].values())
    out["events"] = events
    out["limits"] = {"joints": limits.joints, "v_max": limits.v_max.tolist(), "a_max": limits.a_max.tolist(),
                     "urdf_lower": limits.urdf_lower.tolist(), "urdf_upper": limits.urdf_upper.tolist()}
    out["bar_preemptions"] = BAR_PREEMPTIONS
    out.update(settings)
    return out
