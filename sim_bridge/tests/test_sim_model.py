"""The cleaned URDF: loadable, every link with an inertial, kinematics identical to the raw URDF."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from sim_bridge.model import ensure_clean_urdf, raw_urdf_path

from urdf_xml import attr, child


def _joints(path: Path) -> dict[str, ET.Element]:
    return {attr(j, "name"): j for j in ET.parse(path).getroot().findall("joint")}


def test_clean_urdf_structure(cfg) -> None:
    p = ensure_clean_urdf(cfg.model, cfg.urdf)
    root = ET.parse(p).getroot()
    links = root.findall("link")
    assert 40 <= len(links) <= 60
    assert all(l.find("inertial") is not None for l in links)
    names = {l.get("name") for l in links}
    assert {"world", "root_link", "l_hand_dh_frame", "l_forearm_dh_frame", "r_hand_dh_frame", "l_sole"} <= names
    for m in root.iter("mesh"):
        assert Path(attr(m, "filename")).is_file(), m.get("filename")
    w = child(root, "joint[@name='world_fixed_joint']")
    assert child(w, "parent").get("link") == "world" and child(w, "child").get("link") == "root_link"
    assert child(w, "origin").get("xyz") == "0 0 0" and child(w, "origin").get("rpy") == "0 0 0"


def test_kinematics_identical_to_raw(cfg) -> None:
    raw = _joints(raw_urdf_path(cfg.model))
    clean = _joints(ensure_clean_urdf(cfg.model, cfg.urdf))
    kept = set(clean) - {"world_fixed_joint"}
    assert len(kept) >= 45
    for name in kept:
        a, b = raw[name], clean[name]
        assert a.get("type") == b.get("type"), name
        for tag in ("origin", "axis", "limit", "parent", "child"):
            ea, eb = a.find(tag), b.find(tag)
            assert (ea is None) == (eb is None), (name, tag)
            if ea is not None and eb is not None:
                assert ea.attrib == eb.attrib, (name, tag)


def test_fk_matches_idyntree_on_raw_urdf(cfg) -> None:
    """pybullet on the cleaned URDF vs iDynTree on the raw one: end-effector FK, 5 random postures."""
    import idyntree.bindings as idt

    from sim_bridge.plant import Plant

    with Plant(cfg) as plant:
        ml = idt.ModelLoader()
        assert ml.loadReducedModelFromFile(str(raw_urdf_path(cfg.model)), plant.movable_names)
        kd = idt.KinDynComputations()
        assert kd.loadRobotModel(ml.model())
        kd.setFloatingBase("root_link")
        R = np.array(__import__("pybullet").getMatrixFromQuaternion(plant.base_orientation)).reshape(3, 3)
        H = idt.Transform(idt.Rotation(*R.flatten().tolist()), idt.Position(*cfg.base_position))
        rng = np.random.default_rng(1)
        for _ in range(5):
            q = plant.home.copy()
            q[plant.active_dofs] = rng.uniform(plant.cdmp_lower, plant.cdmp_upper)
            x = plant.fk(q)[0]
            kd.setRobotState(H, q, np.zeros(6), np.zeros(plant.dof), np.array([0, 0, -9.81]))
            T = kd.getWorldTransform(cfg.end_effector)
            pos = T.getPosition()
            ref = np.array([pos.getVal(i) for i in range(3)])
            np.testing.assert_allclose(x, ref, atol=1e-9)


def test_kinematics_reference_file_is_current(cfg) -> None:
    """sim_bridge/tests/data/kinematics_reference.json (read by the Rust tests) matches the plant."""
    import json

    from sim_bridge.reference import reference

    path = Path(__file__).parent / "data" / "kinematics_reference.json"
    stored = json.loads(path.read_text())
    fresh = reference(3, stored["seed"])
    for a, b in zip(stored["samples"][:4], fresh["samples"]):
        np.testing.assert_allclose(a["q"], b["q"], atol=1e-12)
        np.testing.assert_allclose(a["ee_position"], b["ee_position"], atol=1e-9)
        np.testing.assert_allclose(a["ee_jacobian"], b["ee_jacobian"], atol=1e-9)
        np.testing.assert_allclose(a["mass_matrix"], b["mass_matrix"], atol=1e-9)
