"""The board of the reaching experiment and what pybullet says about it: calibrated at a posture,
taken from the scene, as a marker, and the link distance and the end effector along measured
postures (replays in a fresh pybullet world of this process)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim_bridge.config import ObstacleSpec, load_robot, load_scenes

from .common import BOARD_ID, BOARD_NS, BOARD_OID, LINK, ROOT

# a board: {"source", "position", "orientation", "size", maybe "link_distances_at_goal_m"}
Board = dict[str, Any]


def board_in_sim(q_goal: list[float], penetration: float) -> Board:
    """The board at the final upper-arm pose of ``q_goal`` (active joints), penetrated by
    ``penetration`` by the arm's convex hull in pybullet, and the link distances there."""
    from sim_bridge.plant import Plant
    from sim_bridge.scene import Scene
    from sim_bridge.scenegen import reaching_board

    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    plant = Plant(cfg)
    try:
        scene = Scene(plant)
        q = plant.home.copy()
        q[plant.active_dofs] = q_goal
        spec = reaching_board(plant, scene, q, link=LINK, penetration=penetration)
        scene.add_obstacle(spec)
        plant.reset(q)
        d = {x.link_name: x.distance for x in scene.link_distances(list(cfg.monitored_links), 0.5)}
        return {"source": f"sim: calibrated in pybullet at the node's uncoupled final pose "
                          f"(-{penetration * 100:.2f} cm, {LINK} convex hull)",
                "position": list(spec.position), "orientation": list(spec.orientation), "size": list(spec.size),
                "link_distances_at_goal_m": d}
    finally:
        plant.close()


def board_of_scene() -> Board:
    """The reaching scene's own board (config/scenes.toml)."""
    o = load_scenes(str(ROOT / "config" / "scenes.toml"))["reaching"].obstacles[0]
    return {"source": "scene: config/scenes.toml [[reaching.obstacles]] (calibrated for the bridge's IK posture)",
            "position": list(o.position), "orientation": list(o.orientation), "size": list(o.size)}


def board_near_home(clearance: float) -> Board:
    """A board ``clearance`` m from the upper arm's convex hull at home (the latency stimulus)."""
    from sim_bridge.client import ARM_JOINTS, HOME

    b = board_in_sim([HOME[ARM_JOINTS.index(j)] for j in ARM_JOINTS], -clearance)
    b["source"] = f"sim: {clearance * 100:.1f} cm from the {LINK} convex hull at home"
    return b


def board_marker(board: Board) -> Any:
    """The board as a visualization_msgs/Marker (a cube in the world frame)."""
    from visualization_msgs.msg import Marker

    m = Marker()
    m.header.frame_id = "world"
    m.ns, m.id, m.action, m.type = BOARD_NS, BOARD_ID, Marker.ADD, Marker.CUBE
    p, o, s = board["position"], board["orientation"], board["size"]
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (float(v) for v in o)
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in s)
    m.color.r, m.color.g, m.color.b, m.color.a = 0.2, 0.6, 0.9, 0.6
    return m


def _triple(v: list[float]) -> tuple[float, float, float]:
    return (v[0], v[1], v[2])


def hull_distances(board: Board, names: list[str], positions: np.ndarray) -> np.ndarray:
    """l_upper_arm convex-hull distance to the board at each measured posture (rollout samples)."""
    from sim_bridge.plant import Plant
    from sim_bridge.scene import Scene

    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    plant = Plant(cfg)
    try:
        scene = Scene(plant)
        o = board["orientation"]
        scene.add_obstacle(ObstacleSpec(BOARD_OID, "box", _triple(board["size"]), _triple(board["position"]),
                                        (o[0], o[1], o[2], o[3]), (0.2, 0.6, 0.9, 0.6)))
        idx = [list(cfg.active_joints).index(j) for j in names]
        out = np.empty(len(positions))
        for k, qa in enumerate(positions):
            q = plant.home.copy()
            q[plant.active_dofs[idx]] = qa
            plant.reset(q)
            out[k] = scene.link_distances([LINK], 0.5)[0].distance
        return out
    finally:
        plant.close()


def ee_of(names: list[str], q_active: np.ndarray) -> list[float]:
    """End-effector position (pybullet FK) at the active-joint posture ``q_active``."""
    from sim_bridge.plant import Plant

    cfg = load_robot(str(ROOT / "config" / "robot.toml"))
    plant = Plant(cfg)
    try:
        q = plant.home.copy()
        q[plant.active_dofs[[list(cfg.active_joints).index(j) for j in names]]] = q_active
        plant.reset(q)
        return [float(v) for v in plant.ee_position()]
    finally:
        plant.close()
