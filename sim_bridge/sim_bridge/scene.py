"""Obstacles, the cup and the ball, and link-obstacle distances in one Plant's world.

Obstacles come as plain data (``ObstacleSpec``: the fields of a visualization_msgs/Marker that
matter). They are static and do not collide with the robot: the robot passes through them and the
penetration is measured (as in the paper's reaching task, -1.37 cm without coupling). The ball
collides with the cup, the obstacles and the floor plane, never with the robot that holds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import BallSpec, CupSpec, ObstacleSpec, SceneSpec
from .plant import Plant, pb


class ObstacleError(ValueError):
    """A marker/obstacle is invalid; the message names the field and the value."""


def validate_obstacle(o: ObstacleSpec) -> None:
    if o.shape not in ("box", "sphere", "cylinder"):
        raise ObstacleError(f"obstacle {o.id}: type {o.shape!r} not supported (box, sphere, cylinder)")
    for name, vec in (("scale", o.size), ("pose.position", o.position), ("pose.orientation", o.orientation)):
        if not all(math.isfinite(v) for v in vec):
            raise ObstacleError(f"obstacle {o.id}: {name} = {tuple(vec)} is not finite")
    used = {"box": (0, 1, 2), "sphere": (0,), "cylinder": (0, 2)}[o.shape]
    for i in used:
        if o.size[i] <= 0:
            raise ObstacleError(f"obstacle {o.id}: scale.{'xyz'[i]} = {o.size[i]} must be > 0 for a {o.shape}")
    n = math.sqrt(sum(v * v for v in o.orientation))
    if not 0.5 < n < 1.5:
        raise ObstacleError(f"obstacle {o.id}: pose.orientation {tuple(o.orientation)} is not a unit quaternion")


@dataclass
class LinkDistance:
    link_name: str
    obstacle_id: str
    distance: float                 # signed [m], negative = penetration
    point_on_link: np.ndarray       # world [m]
    point_on_link_local: np.ndarray # link frame [m]
    point_on_obstacle: np.ndarray   # world [m]
    normal: np.ndarray              # unit, world, from the obstacle towards the link


class Scene:
    """The obstacles, cup and ball present in one Plant's world."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.cid = plant.cid
        self.obstacles: dict[str, int] = {}      # id -> body
        self.specs: dict[str, ObstacleSpec] = {}
        self.cup_bodies: list[int] = []
        self.cup: CupSpec | None = None
        self.ball: int | None = None
        self.ball_spec: BallSpec | None = None
        self.ball_constraint: int | None = None
        self.floor = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=self.cid),
                                        physicsClientId=self.cid)
        self._ghost(self.floor)

    # -- obstacles --------------------------------------------------------------------------
    def _ghost(self, body: int) -> None:
        """No contact between ``body`` and any robot link: the plant gives the robot's links
        collision mask 0 (Plant.__init__), so nothing to do per body."""

    def _shape(self, shape: str, size: tuple[float, float, float], color: tuple[float, ...]) -> tuple[int, int]:
        c = self.cid
        if shape == "box":
            he = [s / 2 for s in size]
            return (pb.createCollisionShape(pb.GEOM_BOX, halfExtents=he, physicsClientId=c),
                    pb.createVisualShape(pb.GEOM_BOX, halfExtents=he, rgbaColor=color, physicsClientId=c))
        # the shape rule of cdmp::planning::Shape: a sphere's radius is half its largest scale, a
        # cylinder's half the larger of its x/y scales, its height the z scale
        if shape == "sphere":
            r = max(size) / 2
            return (pb.createCollisionShape(pb.GEOM_SPHERE, radius=r, physicsClientId=c),
                    pb.createVisualShape(pb.GEOM_SPHERE, radius=r, rgbaColor=color, physicsClientId=c))
        r, h = max(size[0], size[1]) / 2, size[2]
        return (pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=h, physicsClientId=c),
                pb.createVisualShape(pb.GEOM_CYLINDER, radius=r, length=h, rgbaColor=color, physicsClientId=c))

    def add_obstacle(self, o: ObstacleSpec) -> None:
        """Add (or replace, same id) a static obstacle. Raises ObstacleError on bad data."""
        validate_obstacle(o)
        self.delete_obstacle(o.id)
        col, vis = self._shape(o.shape, o.size, o.color)
        n = math.sqrt(sum(v * v for v in o.orientation))
        body = pb.createMultiBody(0, col, vis, basePosition=o.position,
                                  baseOrientation=[v / n for v in o.orientation], physicsClientId=self.cid)
        self._ghost(body)
        self.obstacles[o.id] = body
        self.specs[o.id] = o

    def delete_obstacle(self, oid: str) -> bool:
        body = self.obstacles.pop(oid, None)
        self.specs.pop(oid, None)
        if body is None:
            return False
        pb.removeBody(body, physicsClientId=self.cid)
        return True

    def delete_all(self) -> None:
        for oid in list(self.obstacles):
            self.delete_obstacle(oid)

    # -- cup and ball ------------------------------------------------------------------------
    def set_cup(self, cup: CupSpec | None) -> None:
        for b in self.cup_bodies:
            pb.removeBody(b, physicsClientId=self.cid)
        self.cup_bodies = []
        self.cup = cup
        if cup is None:
            return
        c = self.cid
        x, y, z = cup.position
        color = (0.9, 0.9, 0.95, 1.0)
        r_out = cup.radius + cup.wall_thickness
        # one static body with a compound shape: the floor disc + n thin wall boxes tangent to the
        # inner circle, slightly overlapping (frames relative to the floor's top centre)
        n = cup.n_walls
        width = 2 * r_out * math.tan(math.pi / n) * 1.05
        he = [cup.wall_thickness / 2, width / 2, cup.height / 2]
        rc = cup.radius + cup.wall_thickness / 2
        types = [pb.GEOM_CYLINDER] + [pb.GEOM_BOX] * n
        radii = [r_out] + [0.0] * n
        lengths = [cup.floor_thickness] + [0.0] * n
        half = [[0.0, 0.0, 0.0]] + [he] * n
        poss = [[0.0, 0.0, -cup.floor_thickness / 2]]
        orns = [[0.0, 0.0, 0.0, 1.0]]
        for k in range(n):
            a = 2 * math.pi * k / n
            poss.append([rc * math.cos(a), rc * math.sin(a), cup.height / 2])
            orns.append(list(pb.getQuaternionFromEuler((0, 0, a))))
        col = pb.createCollisionShapeArray(types, radii=radii, halfExtents=half, lengths=lengths,
                                           collisionFramePositions=poss, collisionFrameOrientations=orns,
                                           physicsClientId=c)
        vis = pb.createVisualShapeArray(types, radii=radii, halfExtents=half, lengths=lengths,
                                        visualFramePositions=poss, visualFrameOrientations=orns,
                                        physicsClientId=c)  # (rgbaColors= here segfaults pybullet 3.2.7)
        body = pb.createMultiBody(0, col, vis, basePosition=(x, y, z), physicsClientId=c)
        pb.changeVisualShape(body, -1, rgbaColor=color, physicsClientId=c)
        self.cup_bodies.append(body)
        for b in self.cup_bodies:
            self._ghost(b)

    def spawn_ball(self, spec: BallSpec, position: np.ndarray | None = None, hold: bool = True) -> None:
        """Create the ball at ``position`` (default: under the hand, ee + offset) and, if ``hold``, fix it
        to the end-effector link by a fixed constraint."""
        self.remove_ball()
        c = self.cid
        self.ball_spec = spec
        pl = self.plant
        ee_p, ee_o = pl.link_pose(pl.ee_link)
        pos = ee_p + np.asarray(spec.offset) if position is None else np.asarray(position, dtype=float)
        col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=spec.radius, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=spec.radius, rgbaColor=(0.9, 0.1, 0.1, 1), physicsClientId=c)
        self.ball = pb.createMultiBody(spec.mass, col, vis, basePosition=pos.tolist(), physicsClientId=c)
        pb.changeDynamics(self.ball, -1, restitution=0.2, lateralFriction=0.8, rollingFriction=1e-4,
                          spinningFriction=1e-4, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        self._ghost(self.ball)
        if hold:
            # the ball's pose in the ee frame: constraint keeps it there
            inv_p, inv_o = pb.invertTransform(ee_p.tolist(), ee_o.tolist())
            lp, lo = pb.multiplyTransforms(inv_p, inv_o, pos.tolist(), (0, 0, 0, 1))
            self.ball_constraint = pb.createConstraint(pl.robot, pl.ee_link, self.ball, -1, pb.JOINT_FIXED,
                                                       (0, 0, 0), lp, (0, 0, 0), parentFrameOrientation=lo,
                                                       physicsClientId=c)
            pb.changeConstraint(self.ball_constraint, maxForce=50.0, physicsClientId=c)

    def release_ball(self) -> None:
        if self.ball_constraint is not None:
            pb.removeConstraint(self.ball_constraint, physicsClientId=self.cid)
            self.ball_constraint = None

    def remove_ball(self) -> None:
        self.release_ball()
        if self.ball is not None:
            pb.removeBody(self.ball, physicsClientId=self.cid)
            self.ball = None

    def ball_state(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self.ball is None:
            return None
        p, _ = pb.getBasePositionAndOrientation(self.ball, physicsClientId=self.cid)
        v, _ = pb.getBaseVelocity(self.ball, physicsClientId=self.cid)
        return np.array(p), np.array(v)

    def ball_in_cup(self, speed_tol: float = 0.05) -> bool:
        """The ball rests inside the cup: centre within the inner radius, below the rim, slow."""
        s = self.ball_state()
        if s is None or self.cup is None or self.ball_spec is None:
            return False
        p, v = s
        cx, cy, cz = self.cup.position
        r = math.hypot(p[0] - cx, p[1] - cy)
        return (r < self.cup.radius and cz - 1e-3 < p[2] < cz + self.cup.height
                and float(np.linalg.norm(v)) < speed_tol)

    # -- scenes ------------------------------------------------------------------------------
    def load(self, spec: SceneSpec, extra_obstacles: list[ObstacleSpec] | None = None) -> None:
        """Replace everything by the scene's obstacles (+ ``extra_obstacles``) and cup; no ball yet."""
        self.remove_ball()
        self.delete_all()
        for o in spec.obstacles:
            self.add_obstacle(o)
        for o in extra_obstacles or []:
            self.add_obstacle(o)
        self.set_cup(spec.cup)

    # -- distances ---------------------------------------------------------------------------
    def min_link_distance(self, links: list[int], max_distance: float) -> float:
        """Smallest signed distance between the given link indices and any obstacle (inf if none
        within ``max_distance``): the cheap query of the rollout loop."""
        best = math.inf
        c = self.cid
        robot = self.plant.robot
        for body in self.obstacles.values():
            for li in links:
                for pt in pb.getClosestPoints(robot, body, max_distance, linkIndexA=li, physicsClientId=c):
                    if pt[8] < best:
                        best = pt[8]
        return best

    def link_distances(self, links: list[str] | tuple[str, ...], max_distance: float) -> list[LinkDistance]:
        """Closest points between each link and each obstacle within ``max_distance`` [m]
        (pybullet getClosestPoints on the links' convex hulls)."""
        pl = self.plant
        c = self.cid
        out: list[LinkDistance] = []
        for name in links:
            li = pl.link_index[name]
            lp, lo = pl.link_pose(li)
            inv_p, inv_o = pb.invertTransform(lp.tolist(), lo.tolist())
            for oid, body in self.obstacles.items():
                pts = pb.getClosestPoints(pl.robot, body, max_distance, linkIndexA=li, physicsClientId=c)
                if not pts:
                    continue
                best = min(pts, key=lambda x: x[8])
                pa, pb_, n, d = np.array(best[5]), np.array(best[6]), np.array(best[7]), float(best[8])
                nn = float(np.linalg.norm(n))
                n = n / nn if nn > 0 else np.array([0.0, 0.0, 1.0])
                local, _ = pb.multiplyTransforms(inv_p, inv_o, pa.tolist(), (0, 0, 0, 1))
                out.append(LinkDistance(name, oid, d, pa, np.array(local), pb_, n))
        return out
