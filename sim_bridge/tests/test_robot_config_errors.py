"""Robot-config mistakes named by their key in one line, as the Rust node names them
(cdmp_node/src/paths.rs, `every_robot_config_mistake_is_named_by_its_key`, on the same test arm:
tests/data/arm3_transmission_mimic.urdf, with a fixed world joint, a fixed tool frame, a mimic
finger, a continuous joint and <transmission> blocks)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sim_bridge.config import ConfigError, load_robot
from sim_bridge.robots import urdf_limits
from sim_bridge.urdf import read_urdf

ROOT = Path(__file__).resolve().parents[2]
URDF = ROOT / "tests" / "data" / "arm3_transmission_mimic.urdf"
CONFIG = f'''[robot]
model = "arm3"
urdf = "{URDF}"
base_link = "base"
base_position = [0.0, 0.0, 0.0]
base_yaw = 0.0
active_joints = ["j1", "j2", "j3"]
end_effector = "tool"
monitored_links = ["l2", "l3"]
[home]
j2 = 0.3
finger_a_joint = 0.02
[limits]
'''


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "arm3.toml"
    p.write_text(text)
    return p


def test_only_the_tree_joints_are_read() -> None:
    u = read_urdf(URDF)
    assert sorted(u.joints) == ["finger_a_joint", "finger_b_joint", "j1", "j2", "j3", "spin", "tool_fixed",
                                "world_fixed"]
    assert u.joints["finger_b_joint"].mimic == "finger_a_joint"
    assert u.movable() == ["j1", "j2", "j3", "finger_a_joint"]
    assert u.joints_above("tool") == ["tool_fixed", "j3", "j2", "j1", "world_fixed"]
    lo, hi, v = urdf_limits(URDF, ["j1", "j2", "spin"])   # j1 and j2 have <transmission>s too
    assert lo.tolist()[:2] == [-2.0, -1.5] and hi.tolist()[:2] == [2.0, 1.5] and v.tolist() == [2.0, 2.0, float("inf")]
    assert lo[2] == -float("inf") and hi[2] == float("inf")


def test_the_test_arm_loads(tmp_path: Path) -> None:
    cfg = load_robot(write(tmp_path, CONFIG))
    assert cfg.limits == {"j1": (-2.0, 2.0), "j2": (-1.5, 1.5), "j3": (-2.0, 2.0)}
    assert cfg.notes == ()


@pytest.mark.parametrize(("old", "new", "message"), [
    ('["j1", "j2", "j3"]', '["j1", "j2", "j7"]', "robot.active_joints[2] = 'j7': no such joint in "),
    ('["j1", "j2", "j3"]', '["j1", "tool_fixed", "j3"]', "robot.active_joints[1] = 'tool_fixed' is a fixed joint in "),
    ('["j1", "j2", "j3"]', '["spin", "j2", "j3"]', "robot.active_joints[0] = 'spin' is a continuous joint in "),
    ('["j1", "j2", "j3"]', '["j1", "j2", "j3", "finger_b_joint"]',
     "robot.active_joints[3] = 'finger_b_joint' mimics joint 'finger_a_joint'"),
    ('base_link = "base"', 'base_link = "nope"', "robot.base_link = 'nope': no such link in "),
    ('base_link = "base"', 'base_link = "l2"', "robot.base_link = 'l2' is moved by active joint 'j2'"),
    ('end_effector = "tool"', 'end_effector = "nope"', "robot.end_effector = 'nope': no such link in "),
    ('end_effector = "tool"', 'end_effector = "wheel"',
     "robot.end_effector = 'wheel' is not moved by any of robot.active_joints (the joints between it and the "
     "root: spin, world_fixed)"),
    ('["l2", "l3"]', '["l2", "l9"]', "robot.monitored_links[1] = 'l9': no such link in "),
    ("j2 = 0.3", "j9 = 0.3", "home.j9: no such joint in "),
    ("[limits]\n", "[limits]\nspin = [-1.0, 1.0]\n", "limits.spin: 'spin' is not one of robot.active_joints"),
    ("[limits]\n", "[limits]\nj8 = [-1.0, 1.0]\n", "limits.j8: no such joint in "),
    (str(URDF), str(URDF.with_name("no_such_file.urdf")), "no_such_file.urdf does not exist"),
])
def test_every_mistake_is_named_by_its_key(tmp_path: Path, old: str, new: str, message: str) -> None:
    assert CONFIG.count(old) == 1
    with pytest.raises(ConfigError) as e:
        load_robot(write(tmp_path, CONFIG.replace(old, new)))
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_a_urdf_that_does_not_load_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(ConfigError, match=f"robot.urdf = {bad}: not a URDF that loads: does not parse as XML"):
        load_robot(write(tmp_path, CONFIG.replace(str(URDF), str(bad))))


def test_limits_wider_than_the_urdf_are_clipped_with_both_values(tmp_path: Path,
                                                                 caplog: pytest.LogCaptureFixture) -> None:
    cfg = load_robot(write(tmp_path, CONFIG.replace("[limits]\n", "[limits]\nj1 = [-3.0, 1.0]\nj2 = [-1.0, 1.0]\n")))
    assert cfg.limits["j1"] == (-2.0, 1.0) and cfg.limits["j2"] == (-1.0, 1.0)
    note = "limits.j1 = [-3.0, 1.0] is wider than the URDF's limits [-2.0, 2.0] of j1: clipped to [-2.0, 1.0]"
    assert cfg.notes == (note,)
    assert any(note in r.getMessage() for r in caplog.records)


def test_the_command_line_says_it_in_one_line(tmp_path: Path) -> None:
    """`launch_scripts/prepare_robot.py` (= `python -m sim_bridge.robots`, without env.sh)."""
    p = write(tmp_path, CONFIG.replace('["j1", "j2", "j3"]', '["j1", "j2", "j7"]'))
    r = subprocess.run([sys.executable, str(ROOT / "launch_scripts" / "prepare_robot.py"), str(p)],
                       capture_output=True, text=True, timeout=60, env={"PATH": "/usr/bin:/bin"})
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().count("\n") == 0 and "robot.active_joints[2] = 'j7': no such joint" in r.stderr, r.stderr
    good = write(tmp_path, CONFIG)
    r = subprocess.run([sys.executable, str(ROOT / "launch_scripts" / "prepare_robot.py"), str(good)],
                       capture_output=True, text=True, timeout=60, env={"PATH": "/usr/bin:/bin"})
    assert r.returncode == 0 and r.stdout.strip() == f"arm3.toml: {URDF}", r.stdout + r.stderr
