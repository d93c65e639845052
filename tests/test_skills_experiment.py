"""The skills experiment (launch_scripts/skills.sh, cdmp_experiments.skills) once, end to end: the
live iCub bridge and the node on this test's ROS_DOMAIN_ID, a demonstration taught through
~/teach_skill, executed through ~/execute_skill toward 8 goals, one canceled; the issue's bars
asserted from its summary.json. About 1-2 min."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from sim_bridge.testing import REPO

pytest.importorskip("cdmp_msgs.action", reason="cdmp_msgs without actions: rebuild it (build_msgs.sh)")
pytest.importorskip("cdmp", reason="cdmp_py missing from the venv (launch_scripts/setup.sh)")


def test_skills_experiment_meets_the_bars(cdmp_bin, ros_env, domain_id, tmp_path):
    out = tmp_path / "skills"
    path = [str(REPO / "sim_bridge"), *filter(None, [ros_env.get("PYTHONPATH")])]
    env = {**ros_env, "CDMP_BIN": str(cdmp_bin), "PYTHONPATH": ":".join(path)}
    try:
        p = subprocess.run([sys.executable, "-m", "cdmp_experiments.skills", "--out", str(out),
                            "--domain-id", str(domain_id)], env=env, cwd=REPO, capture_output=True, text=True,
                           timeout=300)
    except subprocess.TimeoutExpired as e:   # the driver stops its processes on SIGTERM; run() sent SIGKILL
        pytest.fail(f"the experiment did not finish within 300 s:\n{e.stdout!r}")
    assert p.returncode == 0, f"exit code {p.returncode}\n{p.stdout[-4000:]}\n{p.stderr[-4000:]}"
    s = json.loads((out / "summary.json").read_text())
    assert s["error"] is None, s["error"]
    assert s["executions"] >= 7
    assert s["executions_succeeded"] == s["executions"], [
        (r["label"], r["message"]) for r in s["per_execution"] if not r["success"]]
    assert s["teach_rmse_rad"] <= 0.01
    assert s["final_error_rad_max"] <= 0.01
    assert s["ee_error_m_max"] <= 0.01
    assert sum(1 for r in s["per_execution"] if r["kind"] == "cartesian") >= 2
    assert sum(1 for r in s["per_execution"] if r["kind"] == "joint") >= 5
    assert s["samples_outside_limits"] == 0 and s["trajectory_points_checked"] > 0
    assert s["trajectory_violations"] == []
    assert s["measured_violations"] == 0 and s["measured_samples"] > 1000
    assert s["dmp_contrast_samples_outside"] > 0
    assert s["canceled_ok"] is True
    assert s["teach"]["recorded"]["success"], s["teach"]["recorded"]["message"]   # kinesthetic teaching
    assert any(r["board"] and r["success"] for r in s["per_execution"])            # with the board (coupling)
    assert s["bars_met"] is True and all(s["bars"].values()), s["bars"]
    assert (out / "skills_joints.png").stat().st_size > 0 and (out / "skills_bars.png").stat().st_size > 0
    assert all(s["processes_alive_at_end"].values()), s["processes_alive_at_end"]
