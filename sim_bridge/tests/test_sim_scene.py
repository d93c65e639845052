"""Link-obstacle distances against a brute-force check; the ball and the cup; obstacle validation."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb
import pytest

from sim_bridge.config import BallSpec, ObstacleSpec
from sim_bridge.scene import ObstacleError


def _link_vertices_world(sim, link: str) -> np.ndarray:
    """Vertices of the link's collision STL (read from the URDF file, not from pybullet) in world."""
    root = ET.parse(sim.cfg.urdf).getroot()
    el = root.find(f"link[@name='{link}']/collision")
    org = None if el is None else el.find("origin")
    mesh = None if el is None else el.find("geometry/mesh")
    assert org is not None and mesh is not None, f"{link}: no collision mesh with an origin"
    xyz = np.array([float(v) for v in org.get("xyz", "").split()])
    rpy = [float(v) for v in org.get("rpy", "").split()]
    scale = np.array([float(v) for v in mesh.get("scale", "").split()])
    raw = Path(mesh.get("filename", "")).read_bytes()
    n = int(np.frombuffer(raw, dtype="<u4", count=1, offset=80)[0])
    tri = np.frombuffer(raw, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=n, offset=84)
    v = np.unique(tri["v"].reshape(-1, 3), axis=0).astype(float) * scale
    Rc = np.array(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler(rpy))).reshape(3, 3)
    p, o = sim.plant.link_pose(sim.plant.link_index[link])
    Rl = np.array(pb.getMatrixFromQuaternion(o)).reshape(3, 3)
    return (Rl @ (Rc @ v.T + xyz[:, None])).T + p


def _box_signed_distance(pts: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    d = np.abs(pts - centre) - half
    outside = np.linalg.norm(np.maximum(d, 0.0), axis=1)
    inside = np.minimum(d.max(axis=1), 0.0)
    return outside + inside


@pytest.mark.parametrize("link", ["l_upper_arm", "l_forearm", "l_hand"])
@pytest.mark.parametrize("offset", [0.08, 0.02, -0.005])
def test_link_distance_matches_brute_force(sim, link: str, offset: float) -> None:
    """A box beside the link (axis-aligned, world +y side) at several gaps, including penetration."""
    sim.reset("empty")
    pl = sim.plant
    v = _link_vertices_world(sim, link)
    half = np.array([0.1, 0.02, 0.1])
    ymax = v[:, 1].max()
    top = v[np.argmax(v[:, 1])]
    centre = np.array([top[0], ymax + offset + half[1], top[2]])
    sim.scene.add_obstacle(ObstacleSpec("test/box", "box", tuple(2 * half), tuple(centre)))
    try:
        [d] = [x for x in sim.scene.link_distances([link], 1.0) if x.obstacle_id == "test/box"]
        brute = float(_box_signed_distance(v, centre, half).min())
        # pybullet works on the convex hull (~1 mm pessimistic); vertices bound it from above
        assert d.distance <= brute + 1e-4
        assert d.distance == pytest.approx(brute, abs=3e-3)
        assert d.distance == pytest.approx(offset, abs=3e-3)
        # normal from the obstacle towards the link: here -y
        assert d.normal @ np.array([0.0, -1.0, 0.0]) > 0.95
        # the two points are |d| apart along the normal
        np.testing.assert_allclose(d.point_on_link - d.point_on_obstacle, d.normal * d.distance, atol=1e-6)
        # the local point maps back to the world point through the link frame
        p, o = pl.link_pose(pl.link_index[link])
        w, _ = pb.multiplyTransforms(p.tolist(), o.tolist(), d.point_on_link_local.tolist(), (0, 0, 0, 1))
        np.testing.assert_allclose(w, d.point_on_link, atol=1e-6)
    finally:
        sim.scene.delete_obstacle("test/box")


def test_sphere_distance_brute_force(sim) -> None:
    sim.reset("empty")
    v = _link_vertices_world(sim, "l_forearm")
    c = v.mean(axis=0) + np.array([0.0, 0.0, -0.12])
    sim.scene.add_obstacle(ObstacleSpec("test/sphere", "sphere", (0.06, 0.06, 0.06), tuple(c)))
    try:
        [d] = sim.scene.link_distances(["l_forearm"], 1.0)
        brute = float((np.linalg.norm(v - c, axis=1) - 0.03).min())
        assert d.distance == pytest.approx(brute, abs=3e-3)
    finally:
        sim.scene.delete_all()


@pytest.mark.parametrize("bad, msg", [
    (dict(size=(0.0, 0.1, 0.1)), "scale.x = 0.0 must be > 0"),
    (dict(size=(0.1, -0.1, 0.1)), "scale.y = -0.1 must be > 0"),
    (dict(shape="sphere", size=(-1.0, 0.0, 0.0)), "scale.x = -1.0"),
    (dict(shape="cylinder", size=(0.1, 0.1, 0.0)), "scale.z = 0.0"),
    (dict(position=(0.0, math.nan, 0.0)), "pose.position"),
    (dict(orientation=(0.0, 0.0, 0.0, 0.0)), "not a unit quaternion"),
    (dict(shape="mesh"), "type 'mesh' not supported"),
])
def test_bad_obstacles_rejected(sim, bad, msg) -> None:
    args: dict[str, Any] = dict(id="bad/1", shape="box", size=(0.1, 0.1, 0.1), position=(1.0, 0.0, 0.5))
    args.update(bad)
    with pytest.raises(ObstacleError) as e:
        sim.scene.add_obstacle(ObstacleSpec(**args))
    assert msg in str(e.value) and "bad/1" in str(e.value)
    assert "bad/1" not in sim.scene.obstacles


def _drop(sim, xy_offset: tuple[float, float]) -> tuple[bool, np.ndarray]:
    sim.reset("ball_drop", hold_ball=False)
    cup = sim.scenes["ball_drop"].cup
    pos = np.array(cup.position) + np.array([xy_offset[0], xy_offset[1], cup.height + 0.05])
    sim.scene.spawn_ball(BallSpec(), position=pos, hold=False)
    for _ in range(1500):
        sim.step()
    return sim.scene.ball_in_cup(), sim.scene.ball_state()[0]


def test_ball_above_cup_lands_in_it(sim) -> None:
    ok, p = _drop(sim, (0.01, -0.005))
    cup = sim.scenes["ball_drop"].cup
    assert ok, p
    assert p[2] == pytest.approx(cup.position[2] + 0.012, abs=2e-3)


def test_ball_beside_cup_does_not(sim) -> None:
    ok, p = _drop(sim, (0.0, 0.12))
    assert not ok, p
    assert p[2] < sim.scenes["ball_drop"].cup.position[2]


def test_held_ball_follows_the_hand_and_drops_on_release(sim) -> None:
    sim.reset("ball_drop")
    pl = sim.plant
    b0 = sim.scene.ball_state()[0] - pl.ee_position()
    for _ in range(300):
        sim.step()
    np.testing.assert_allclose(sim.scene.ball_state()[0] - pl.ee_position(), b0, atol=2e-3)
    sim.scene.release_ball()
    z0 = sim.scene.ball_state()[0][2]
    for _ in range(200):
        sim.step()
    assert sim.scene.ball_state()[0][2] < z0 - 0.1
