"""Reaching with link avoidance end to end (paper IV-B, Fig. 4a-b): launch_scripts/reach_e2e.py
starts the sim bridge and the cdmp node on a private domain id and measures in pybullet (~30 s)."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from sim_bridge.testing import REPO, ros_env_for

pytest.importorskip("rclpy", reason="rclpy missing: source launch_scripts/env.sh")


@pytest.fixture(scope="module")
def summary(tmp_path_factory, cdmp_bin):
    from sim_bridge.testing import new_domain_id

    out = tmp_path_factory.mktemp("reach_sim")
    domain = new_domain_id()
    p = subprocess.run([sys.executable, str(REPO / "launch_scripts" / "reach_e2e.py"), "--out", str(out),
                        "--domain-id", str(domain)], env=ros_env_for(domain), cwd=str(REPO),
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=150)
    assert p.returncode == 0, p.stdout[-4000:]
    return out, json.loads((out / "summary.json").read_text())


def test_link_collides_without_coupling_and_clears_with_it(summary):
    _, s = summary
    assert s["link_distance_without_m"] < 0.0
    assert s["link_distance_with_m"] > 0.0
    assert s["paper_link_distance_without_m"] == -0.0137 and s["paper_link_distance_with_m"] == 0.0103


def test_end_effector_reaches_the_goal(summary):
    _, s = summary
    err = math.dist(s["ee_final"], s["goal_m"])
    assert err < 0.02, s["ee_final"]
    assert s["paper_ee_final"] == [0.354, 0.083, 0.848]


def test_strong_field_cdmp_stays_inside_plain_dmp_does_not(summary):
    _, s = summary
    assert s["strong_field_cdmp_violations"] == 0
    assert s["strong_field_dmp_violations"] > 0
    assert s["strong_field_dmp_max_violation_rad"] > 0.05


def test_files_written(summary):
    out, s = summary
    for name in ("summary.json", "reach_sim_link_distance.png", "reach_sim_strong_field.png",
                 "snapshot_start.png", "snapshot_without_coupling.png", "snapshot_with_coupling.png"):
        f = out / name
        assert f.is_file() and f.stat().st_size > 1000, name
        if name.endswith(".png"):
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
