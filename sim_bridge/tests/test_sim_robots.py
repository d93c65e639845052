"""Other URDF arms under computed torque, as the iCub: the Franka Panda and the KUKA iiwa of
pybullet_data (config/robots/*.toml). Config rules, the prepared URDF copies, the base placement
against an independent URDF forward kinematics, tracking, scenes of another robot."""

from __future__ import annotations

import dataclasses
import math
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from sim_bridge.config import ConfigError, load_robot, repo_root_of
from sim_bridge.control import JointTrajectoryData, minimum_jerk, minimum_jerk_points
from sim_bridge.robots import ensure_urdf, is_icub_model, prepared_source, pybullet_data_dir

from urdf_xml import attr, child

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = {"panda": ROOT / "config" / "robots" / "panda.toml", "iiwa": ROOT / "config" / "robots" / "iiwa.toml"}
SOURCES = {"panda": "franka_panda/panda.urdf", "iiwa": "kuka_iiwa/model.urdf"}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def arm(request):
    """(name, config, Simulation) of one arm, shared by the tests of the module."""
    from sim_bridge.rollout import Simulation

    cfg = load_robot(ROBOTS[request.param])
    sim = Simulation(cfg)
    yield request.param, cfg, sim
    sim.close()


# -- independent forward kinematics from the URDF text (numpy only) ----------------------------
def _f(text: str | None, default: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    return np.array(default if text is None else [float(x) for x in text.split()])


def _rot(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _hom(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def urdf_fk(urdf: Path, q: dict[str, float], world_T_base: np.ndarray, base_link: str) -> dict[str, np.ndarray]:
    """4x4 world transform of every link, with `base_link` at `world_T_base` and joints at q (else 0)."""
    root = ET.parse(urdf).getroot()
    joints = root.findall("joint")
    parent_of = {attr(child(j, "child"), "link"): j for j in joints}
    local: dict[str, np.ndarray] = {}   # parent link frame -> child link frame
    for link_name, j in parent_of.items():
        o = j.find("origin")
        T = _hom(_rot(_f(None if o is None else o.get("rpy"))), _f(None if o is None else o.get("xyz")))
        v = q.get(attr(j, "name"), 0.0)
        ax = j.find("axis")
        a = _f(ax.get("xyz")) if ax is not None else np.array([1.0, 0.0, 0.0])
        a = a / np.linalg.norm(a) if np.linalg.norm(a) > 0 else a
        if j.get("type") in ("revolute", "continuous"):
            K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
            T = T @ _hom(np.eye(3) + math.sin(v) * K + (1 - math.cos(v)) * K @ K, np.zeros(3))
        elif j.get("type") == "prismatic":
            T = T @ _hom(np.eye(3), a * v)
        local[link_name] = T
    names = [attr(l, "name") for l in root.findall("link")]

    def in_root(link: str) -> np.ndarray:
        T = np.eye(4)
        while link in parent_of:
            T = local[link] @ T
            link = attr(child(parent_of[link], "parent"), "link")
        return T

    world_T_root = world_T_base @ np.linalg.inv(in_root(base_link))
    return {n: world_T_root @ in_root(n) for n in names}


# -- configs and prepared copies ----------------------------------------------------------------
def test_repo_root_is_the_parent_of_the_config_folder(tmp_path: Path) -> None:
    assert repo_root_of(ROOT / "config" / "robot.toml") == ROOT
    assert repo_root_of(ROOT / "config" / "robots" / "panda.toml") == ROOT
    assert repo_root_of(tmp_path / "a" / "b.toml") == tmp_path       # no `config` folder: the old rule
    for p in ROBOTS.values():
        cfg = load_robot(p)
        assert cfg.root == ROOT and cfg.urdf.is_relative_to(ROOT / "build" / "robots")


def test_robot_keys_are_the_rust_nodes(tmp_path: Path) -> None:
    d = tmp_path / "config" / "robots"
    d.mkdir(parents=True)
    text = ROBOTS["panda"].read_text()
    (d / "bad.toml").write_text(text.replace('base_yaw = 0.0', 'base_yaw = 0.0\nbase_roll = 0.1'))
    with pytest.raises(ConfigError, match=r"unknown key\(s\) robot.base_roll"):
        load_robot(d / "bad.toml")
    (d / "bad2.toml").write_text(text.replace('base_link = "panda_link0"', 'base_link = ""'))
    with pytest.raises(ConfigError, match="robot.base_link must be a non-empty link name, got ''"):
        load_robot(d / "bad2.toml")
    for p in ROBOTS.values():   # every [robot] key of the configs is one the Rust side knows
        keys = set(tomllib.loads(p.read_text())["robot"])
        assert keys <= {"model", "urdf", "base_link", "base_position", "base_yaw", "active_joints",
                        "end_effector", "monitored_links"}, keys


def test_only_icub_models_get_the_icub_cleaning() -> None:
    assert is_icub_model("iCubGazeboV2_5")
    assert not is_icub_model("franka_panda") and not is_icub_model("kuka_iiwa")
    icub = load_robot(ROOT / "config" / "robot.toml")
    assert prepared_source(icub.urdf, icub.root) is None


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_prepared_copy_keeps_the_kinematics(name: str) -> None:
    """build/robots/pybullet_data/<rel>: the source's joints and inertials unchanged, absolute meshes,
    an identity `world` link as parent of the root; rewritten only when the source changes."""
    cfg = load_robot(ROBOTS[name])
    src = pybullet_data_dir() / SOURCES[name]
    assert prepared_source(cfg.urdf, cfg.root) == src
    out = ensure_urdf(cfg)
    mtime = out.stat().st_mtime_ns
    assert ensure_urdf(cfg) == out and out.stat().st_mtime_ns == mtime   # idempotent
    a, b = ET.parse(src).getroot(), ET.parse(out).getroot()
    ja = {j.get("name"): j for j in a.findall("joint")}
    jb = {j.get("name"): j for j in b.findall("joint")}
    assert set(jb) == set(ja) | {"world_fixed_joint"}
    for n, j in ja.items():
        assert j.get("type") == jb[n].get("type"), n
        for tag in ("origin", "axis", "limit", "parent", "child"):
            ea, eb = j.find(tag), jb[n].find(tag)
            assert (ea is None) == (eb is None) and (ea is None or eb is None or ea.attrib == eb.attrib), (n, tag)
    la = {l.get("name"): l for l in a.findall("link")}
    for l in b.findall("link"):
        if l.get("name") != "world":
            ia, ib = child(la[attr(l, "name")], "inertial"), child(l, "inertial")
            assert [(e.tag, e.attrib) for e in ia.iter()] == [(e.tag, e.attrib) for e in ib.iter()], l.get("name")
    w = child(b, "joint[@name='world_fixed_joint']")
    assert child(w, "parent").get("link") == "world" and child(w, "child").get("link") == cfg.base_link
    assert child(w, "origin").get("xyz") == "0 0 0" and child(w, "origin").get("rpy") == "0 0 0"
    meshes = [attr(m, "filename") for m in b.iter("mesh")]
    assert meshes and all(Path(m).is_absolute() and Path(m).is_file() for m in meshes)


# -- base placement ---------------------------------------------------------------------------
def _check_placement(sim, cfg, urdf: Path, n_postures: int = 6) -> float:
    """Largest distance between pybullet's link frames (getLinkState, worldLinkFramePosition) and
    the URDF FK of `urdf` with base_link at the configured pose, over home + random postures."""
    import pybullet as pb

    pl = sim.plant
    world_T_base = _hom(_rot(np.array([0.0, 0.0, cfg.base_yaw])), np.array(cfg.base_position))
    rng = np.random.default_rng(4)
    worst = 0.0
    links = [cfg.end_effector, *cfg.monitored_links]
    for k in range(n_postures):
        q = pl.home.copy()
        if k:
            q[pl.active_dofs] = rng.uniform(pl.cdmp_lower, pl.cdmp_upper)
        pl.reset(q)
        ref = urdf_fk(urdf, dict(zip(pl.movable_names, q)), world_T_base, cfg.base_link)
        for l in links:
            s = pb.getLinkState(pl.robot, pl.link_index[l], computeForwardKinematics=True, physicsClientId=pl.cid)
            worst = max(worst, float(np.linalg.norm(np.array(s[4]) - ref[l][:3, 3])))
            R = np.array(pb.getMatrixFromQuaternion(s[5])).reshape(3, 3)
            worst = max(worst, float(np.abs(R - ref[l][:3, :3]).max()))
        # and the plant's own accessor agrees (the end effector)
        worst = max(worst, float(np.linalg.norm(pl.ee_position() - ref[cfg.end_effector][:3, 3])))
    return worst


def test_base_placement_matches_urdf_fk(arm) -> None:
    """The end effector and monitored links as pybullet reports them == FK of the *source* URDF of
    pybullet_data with base_link at base_position / base_yaw, to 1e-6 m (measured ~1e-15)."""
    name, cfg, sim = arm
    assert _check_placement(sim, cfg, pybullet_data_dir() / SOURCES[name]) < 1e-6


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_base_placement_elsewhere_and_turned(name: str) -> None:
    from sim_bridge.rollout import Simulation

    cfg = dataclasses.replace(load_robot(ROBOTS[name]), base_position=(0.3, -0.2, 0.45), base_yaw=2.1)
    sim = Simulation(cfg)
    try:
        assert _check_placement(sim, cfg, pybullet_data_dir() / SOURCES[name], 3) < 1e-6
        # pybullet reports the base at its inertial frame (panda_link0's is 5 cm up): the plant reports frames
        p, o = sim.plant.link_pose(sim.plant.link_index[cfg.base_link])
        np.testing.assert_allclose(p, cfg.base_position, atol=1e-12)
    finally:
        sim.close()


def test_raw_pybullet_base_is_its_inertial_frame() -> None:
    """The finding behind the prepared `world` link: loadURDF's basePosition places the root link's
    frame, getBasePositionAndOrientation reports its inertial frame (panda_link0: z + 0.05)."""
    import pybullet as pb

    c = pb.connect(pb.DIRECT)
    try:
        r = pb.loadURDF(str(pybullet_data_dir() / SOURCES["panda"]), basePosition=[0.1, 0.2, 0.3], useFixedBase=True,
                        flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        np.testing.assert_allclose(pb.getBasePositionAndOrientation(r, physicsClientId=c)[0], [0.1, 0.2, 0.35])
        s = pb.getLinkState(r, 0, computeForwardKinematics=True, physicsClientId=c)   # panda_link1
        np.testing.assert_allclose(s[4], [0.1, 0.2, 0.3 + 0.333], atol=1e-12)
    finally:
        pb.disconnect(physicsClientId=c)


TWO_LINK = """<?xml version="1.0"?>
<robot name="t">
  <link name="mount"><inertial><origin xyz="0.05 0 0.1"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="flange"><inertial><mass value="0.1"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="tip"><inertial><mass value="0.01"/>
    <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>
  <joint name="mount_flange" type="fixed"><origin xyz="0.1 0.02 0.2" rpy="0 0 0.5"/>
    <parent link="mount"/><child link="flange"/></joint>
  <joint name="j1" type="revolute"><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/>
    <parent link="flange"/><child link="arm"/><limit lower="-2" upper="2" effort="50" velocity="3"/></joint>
  <joint name="arm_tip" type="fixed"><origin xyz="0.4 0 0"/><parent link="arm"/><child link="tip"/></joint>
</robot>
"""


def test_base_link_below_the_root_through_fixed_joints(tmp_path: Path) -> None:
    """A base_link that is not the URDF root (a fixed, turned offset; raw URDF with its base's
    inertial off its frame) is the link placed at the configured pose; one moved by an active
    joint is refused."""
    from sim_bridge.rollout import Simulation

    (tmp_path / "config").mkdir()
    urdf = tmp_path / "two.urdf"
    urdf.write_text(TWO_LINK)
    toml = tmp_path / "config" / "two.toml"
    toml.write_text(f'[robot]\nmodel = "two"\nurdf = "{urdf}"\nbase_link = "flange"\nbase_position = [0.2, 0.1, 0.5]\n'
                    'base_yaw = -0.7\nactive_joints = ["j1"]\nend_effector = "tip"\nmonitored_links = ["arm"]\n'
                    '[home]\nj1 = 0.3\n')
    cfg = load_robot(toml)
    sim = Simulation(cfg)
    try:
        pl = sim.plant
        p, o = pl.link_pose(pl.link_index["flange"])
        np.testing.assert_allclose(p, cfg.base_position, atol=1e-12)
        np.testing.assert_allclose(np.array(__import__("pybullet").getEulerFromQuaternion(o)), [0, 0, -0.7], atol=1e-12)
        assert _check_placement(sim, cfg, urdf) < 1e-6
        np.testing.assert_allclose(pl.link_pose(-1)[0], urdf_fk(urdf, {}, _hom(_rot(np.array([0, 0, -0.7])),
                                   np.array(cfg.base_position)), "flange")["mount"][:3, 3], atol=1e-12)
    finally:
        sim.close()
    toml.write_text(toml.read_text().replace('base_link = "flange"', 'base_link = "tip"'))
    with pytest.raises(ConfigError, match="robot.base_link = 'tip' is moved by active joint 'j1'"):
        Simulation(load_robot(toml))


# -- control ----------------------------------------------------------------------------------
def test_computed_torque_tracks_minimum_jerk(arm) -> None:
    """7 joints, 30 deg each, 2 s minimum jerk: max error < 1e-3 rad; locked joints (the Panda's
    fingers) stay at home."""
    _, cfg, sim = arm
    pl = sim.plant
    sim.reset("empty")
    qa0 = pl.home[pl.active_dofs]
    qa1 = np.clip(qa0 + np.radians(30) * np.array([1, -1, 1, -1, 1, 1, 1]), pl.cdmp_lower + 0.05, pl.cdmp_upper - 0.05)
    tr = minimum_jerk_points(qa0, qa1, 2.0, 101)
    tr.joint_names = list(cfg.active_joints)
    sim.ctrl.set_trajectory(tr, 0.0, 0.0)
    locked = np.setdiff1d(np.arange(pl.dof), pl.active_dofs)
    worst, worst_locked = 0.0, 0.0
    for _ in range(2300):
        sim.step()
        worst = max(worst, float(np.abs(sim.q[pl.active_dofs] - minimum_jerk(qa0, qa1, 2.0, sim.t)[0]).max()))
        if locked.size:
            worst_locked = max(worst_locked, float(np.abs(sim.q[locked] - pl.home[locked]).max()))
    assert worst < 1e-3, worst
    assert worst_locked < 1e-3, worst_locked


def _kinematic_limits(path: Path, cfg) -> tuple[np.ndarray, np.ndarray, float]:
    """Velocity and acceleration limits of the active joints by the Rust core's rule
    (`cdmp::KinematicSection`), and the position margin."""
    k = tomllib.loads(path.read_text())["kinematic_limits"]
    urdf_v = {attr(j, "name"): float(attr(lim, "velocity"))
              for j in ET.parse(cfg.urdf).getroot().findall("joint")
              for lim in [j.find("limit")] if lim is not None and "velocity" in lim.attrib}
    ph = k.get("urdf_velocity_placeholder", 1000.0)
    v = [k.get("velocity", {}).get(j, urdf_v[j] if urdf_v.get(j, math.inf) < ph else k["default_velocity"])
         for j in cfg.active_joints]
    a = [k.get("acceleration", {}).get(j, k["default_acceleration"]) for j in cfg.active_joints]
    return np.array(v), np.array(a), float(k["position_margin"])


def _trapezoid(d: float, v: float, a: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest bang-bang move over distance d >= 0 with |dq| <= v, |ddq| <= a: (q, dq, ddq) at t."""
    ta = min(v / a, math.sqrt(d / a))
    vp = a * ta
    tc = (d - a * ta * ta) / vp if vp > 0 else 0.0
    T = 2 * ta + tc
    q, dq, ddq = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    for i, x in enumerate(t):
        if x < ta:
            q[i], dq[i], ddq[i] = 0.5 * a * x * x, a * x, a
        elif x < ta + tc:
            q[i], dq[i] = 0.5 * a * ta * ta + vp * (x - ta), vp
        elif x < T:
            r = T - x
            q[i], dq[i], ddq[i] = d - 0.5 * a * r * r, a * r, -a
        else:
            q[i] = d
    return q, dq, ddq


def test_tracking_at_the_kinematic_limits_stays_inside_the_margin(arm) -> None:
    """Every joint at once, bang-bang at its velocity and acceleration limits of [kinematic_limits]
    (the braking profile of cdmp::feasible), 1 kHz points: the tracking error stays well inside
    position_margin, so the measured joints stay inside the limits when the reference does."""
    name, cfg, sim = arm
    pl = sim.plant
    v, a, margin = _kinematic_limits(ROBOTS[name], cfg)
    sim.reset("empty")
    q0 = pl.home[pl.active_dofs]
    # 1.2 rad towards the farther limit (less where the room is smaller)
    room_up, room_dn = pl.cdmp_upper - q0, q0 - pl.cdmp_lower
    sign = np.where(room_up >= room_dn, 1.0, -1.0)
    dist = np.minimum(1.2, np.maximum(room_up, room_dn) - 0.1)
    t = np.arange(0.0, 2.5, 1e-3)
    P, V, A = (np.empty((t.size, q0.size)) for _ in range(3))
    for k in range(q0.size):
        q, dq, ddq = _trapezoid(float(dist[k]), float(v[k]), float(a[k]), t)
        P[:, k], V[:, k], A[:, k] = q0[k] + sign[k] * q, sign[k] * dq, sign[k] * ddq
    sim.ctrl.set_trajectory(JointTrajectoryData(list(cfg.active_joints), t, P, V, A), 0.0, 0.0)
    worst = 0.0
    for _ in range(t.size + 200):
        sim.step()
        worst = max(worst, float(np.abs(sim.q[pl.active_dofs] - sim.ctrl.reference(sim.t)[0]).max()))
    print(f"{name}: worst tracking error {worst:.2e} rad at the kinematic limits (margin {margin})")
    assert worst < margin / 2, (worst, margin)


def test_scenes_of_another_robot_are_refused(arm, scenes) -> None:
    _, cfg, sim = arm
    sim.scenes = scenes
    sim.reset("empty")
    np.testing.assert_array_equal(sim.q, sim.plant.home)
    with pytest.raises(KeyError, match="scene 'ball_drop' is not a scene of this robot .* names joint"):
        sim.reset("ball_drop")
    from sim_bridge.rollout import execute_rollout

    tr = JointTrajectoryData(list(cfg.active_joints), np.array([0.0, 0.5]),
                             np.tile(sim.plant.home[sim.plant.active_dofs], (2, 1)))
    r = execute_rollout(sim, "ball_drop", tr)
    assert not r.success and "not a scene of this robot" in r.message
    sim.scenes = {"empty": scenes["empty"]}
    sim.reset("empty")


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_kinematics_reference_files_are_current(name: str) -> None:
    """sim_bridge/tests/data/kinematics_reference_<robot>.json (pybullet FK, Jacobians, mass matrices
    for the Rust kinematics tests; `python -m sim_bridge.reference --config ...`) matches the plant."""
    import json

    from sim_bridge.reference import reference

    stored = json.loads((Path(__file__).parent / "data" / f"kinematics_reference_{name}.json").read_text())
    fresh = reference(3, stored["seed"], ROBOTS[name])
    assert stored["base_link"] == fresh["base_link"] and stored["urdf"] == fresh["urdf"]
    for a, b in zip(stored["samples"][:4], fresh["samples"]):
        np.testing.assert_allclose(a["q"], b["q"], atol=1e-12)
        np.testing.assert_allclose(a["ee_position"], b["ee_position"], atol=1e-9)
        np.testing.assert_allclose(a["ee_jacobian"], b["ee_jacobian"], atol=1e-9)
        np.testing.assert_allclose(a["mass_matrix"], b["mass_matrix"], atol=1e-9)
