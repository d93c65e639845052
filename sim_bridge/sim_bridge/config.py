"""Typed view of config/robot.toml and config/scenes.toml (the Rust node reads the same files).

Relative paths in the files are relative to the repository root: the parent of the nearest
ancestor folder named ``config`` of the file (config/robot.toml and config/robots/panda.toml -> repo
root), else the parent of the folder holding the file (the rule of the Rust node's
``paths::repo_root_of``).
"""

from __future__ import annotations

import logging
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A config value is missing or invalid; the message names the key and the value."""


def repo_root() -> Path:
    """The repository root (two levels above this package's folder)."""
    return Path(__file__).resolve().parents[2]


def repo_root_of(config_path: str | Path) -> Path:
    """The repository root of a config file: the parent of its nearest ancestor folder named
    ``config``; without one, the parent of the folder holding the file."""
    path = Path(config_path).resolve()
    for d in path.parents:
        if d.name == "config":
            return d.parent
    return path.parent.parent


def _vec(d: dict[str, Any], key: str, n: int, where: str) -> tuple[float, ...]:
    v = d.get(key)
    if not isinstance(v, list) or len(v) != n or not all(isinstance(x, (int, float)) for x in v):
        raise ConfigError(f"{where}.{key} must be a list of {n} numbers, got {v!r}")
    if not all(math.isfinite(float(x)) for x in v):
        raise ConfigError(f"{where}.{key} must be finite, got {v!r}")
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class RobotConfig:
    """[robot], [home], [limits], [control], [bridge] of config/robot.toml."""

    model: str
    urdf: Path                         # URDF the plant loads (absolute; cleaned/prepared copy)
    base_position: tuple[float, float, float]
    base_yaw: float                    # [rad]
    active_joints: tuple[str, ...]
    end_effector: str
    monitored_links: tuple[str, ...]
    home: dict[str, float]             # joints not listed are 0
    limits: dict[str, tuple[float, float]]  # CDMP limits of the active joints [rad]
    kp: float = 400.0
    kd: float = 40.0
    physics_hz: float = 1000.0
    joint_stop_margin: float = 0.5     # [rad] plant hard stops = CDMP limits widened by this
    joint_state_hz: float = 100.0
    link_distance_hz: float = 100.0
    distance_max: float = 0.5          # [m] getClosestPoints search radius for published distances
    root: Path = field(default_factory=repo_root)
    base_link: str = "root_link"       # the link placed at base_position / base_yaw
    demo_obstacle_link: str | None = None  # [demo] obstacle_link: where node_demo.sh puts its box
    notes: tuple[str, ...] = ()        # what the checks against the URDF clipped (check_robot)

    def home_of(self, joint: str) -> float:
        return float(self.home.get(joint, 0.0))

    @property
    def dt(self) -> float:
        return 1.0 / self.physics_hz


def urdf_joint_limits(urdf: Path, names: tuple[str, ...] | list[str]) -> dict[str, tuple[float, float]]:
    """`<limit lower upper>` of the revolute and prismatic joints `names` in `urdf` (those it has),
    exactly as written (only the `<joint>` children of `<robot>`: not a `<transmission>`'s)."""
    from .urdf import read_urdf

    return {j.name: (j.lower, j.upper) for j in read_urdf(urdf).joints.values()
            if j.name in names and j.type in ("revolute", "prismatic")}


def active_limits(urdf: Path, active: tuple[str, ...] | list[str],
                  configured: dict[str, tuple[float, float]],
                  notes: list[str] | None = None) -> dict[str, tuple[float, float]]:
    """The CDMP limits of the active joints: the URDF's, which `configured` ([limits] of
    robot.toml) may only narrow (the rule of the Rust node's `paths::load_chain`): a configured
    limit wider than the URDF's is clipped to it, with a note in `notes` naming the key, the joint
    and both values."""
    urdf_lim = urdf_joint_limits(urdf, active) if urdf.exists() else {}
    out = dict(configured)
    for j in active:
        u = urdf_lim.get(j)
        c = configured.get(j)
        if u is None:
            continue
        out[j] = u if c is None else (max(c[0], u[0]), min(c[1], u[1]))
        if not out[j][0] < out[j][1]:
            raise ConfigError(f"limits.{j} = {list(c or ())} lies outside the URDF's limits {list(u)} of {j}")
        if c is not None and (c[0] < u[0] or c[1] > u[1]) and notes is not None:
            notes.append(f"limits.{j} = {list(c)} is wider than the URDF's limits {list(u)} of {j}: "
                         f"clipped to {list(out[j])}")
    return out


def check_robot(cfg: RobotConfig, doc: dict[str, Any]) -> list[str]:
    """Every name of the robot config `cfg` (raw TOML `doc`) checked against its URDF, the rules
    of the Rust node's `paths::load_chain`: raise ConfigError naming the key and the value of the
    first mistake; return the notes (limits wider than the URDF's, clipped).

    The URDF must load; `robot.base_link`, `robot.end_effector`, `robot.monitored_links[i]` are
    links of it; `robot.active_joints[i]` revolute or prismatic joints (not fixed, not mimic, not
    continuous: the CDMP needs finite position limits) with limits that are an interval;
    `robot.end_effector` is moved by at least one active joint and `robot.base_link` by none;
    `home.<joint>` names joints of the URDF; `limits.<joint>`, `kinematic_limits.velocity.<joint>`
    and `kinematic_limits.acceleration.<joint>` active joints."""
    from .urdf import MOVABLE, UrdfError, read_urdf

    try:
        u = read_urdf(cfg.urdf)
    except FileNotFoundError:
        raise ConfigError(f"robot.urdf = {cfg.urdf}: no such file") from None
    except UrdfError as e:
        raise ConfigError(f"robot.urdf = {cfg.urdf}: not a URDF that loads: {e}") from None
    src = cfg.urdf
    links = set(u.links)
    if cfg.base_link not in links:
        raise ConfigError(f"robot.base_link = {cfg.base_link!r}: no such link in {src}")
    for i, j in enumerate(cfg.active_joints):
        key = f"robot.active_joints[{i}] = {j!r}"
        jt = u.joints.get(j)
        if jt is None:
            raise ConfigError(f"{key}: no such joint in {src} (its movable joints: {', '.join(u.movable())})")
        if jt.type not in MOVABLE:
            raise ConfigError(f"{key} is a {jt.type} joint in {src}: only revolute and prismatic joints can be active")
        if jt.type == "continuous":
            raise ConfigError(f"{key} is a continuous joint in {src} (no position limits): the CDMP bounds every "
                              "active joint; leave it out of robot.active_joints (held at its [home] value) or "
                              "give it limits in the URDF (type=\"revolute\" with <limit lower upper>)")
        if jt.mimic is not None:
            raise ConfigError(f"{key} mimics joint {jt.mimic!r} in {src}: make {jt.mimic!r} active instead")
        if not jt.lower < jt.upper:
            raise ConfigError(f"{key}: its URDF limits [{jt.lower}, {jt.upper}] in {src} are not an interval")
    active = set(cfg.active_joints)
    moving = [j for j in u.joints_above(cfg.base_link) if j in active]
    if moving:
        raise ConfigError(f"robot.base_link = {cfg.base_link!r} is moved by active joint {moving[0]!r}")
    if cfg.end_effector not in links:
        raise ConfigError(f"robot.end_effector = {cfg.end_effector!r}: no such link in {src}")
    above = u.joints_above(cfg.end_effector)
    if not active & set(above):
        raise ConfigError(f"robot.end_effector = {cfg.end_effector!r} is not moved by any of robot.active_joints "
                          f"(the joints between it and the root: {', '.join(above) or 'none'})")
    for i, link in enumerate(cfg.monitored_links):
        if link not in links:
            raise ConfigError(f"robot.monitored_links[{i}] = {link!r}: no such link in {src}")
    for j in doc.get("home", {}):
        if j not in u.joints:
            raise ConfigError(f"home.{j}: no such joint in {src}")
    kin = doc.get("kinematic_limits", {})
    tables = [("limits", doc.get("limits", {}))]
    tables += [(f"kinematic_limits.{t}", kin.get(t, {})) for t in ("velocity", "acceleration")]
    for table, d in tables:
        for j in d if isinstance(d, dict) else ():
            if j not in u.joints:
                raise ConfigError(f"{table}.{j}: no such joint in {src}")
            if j not in active:
                raise ConfigError(f"{table}.{j}: {j!r} is not one of robot.active_joints")
    notes: list[str] = []
    active_limits(cfg.urdf, cfg.active_joints, cfg.limits, notes)
    return notes


ROBOT_KEYS = frozenset({"model", "urdf", "base_link", "base_position", "base_yaw", "active_joints",
                        "end_effector", "monitored_links"})


def load_robot(path: str | Path, prepare: bool = True) -> RobotConfig:
    """The robot config at `path`, checked against its URDF (`check_robot`; the notes are in
    `RobotConfig.notes` and logged once as warnings). With `prepare` a generated URDF (the cleaned
    iCub, a prepared pybullet_data copy: `sim_bridge.robots.ensure_urdf`) is written first when it
    is missing or out of date; without, a missing URDF skips the checks against it."""
    path = Path(path).resolve()
    try:
        with open(path, "rb") as f:
            d = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such robot config") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    root = repo_root_of(path)
    r = d.get("robot")
    if not isinstance(r, dict):
        raise ConfigError(f"{path}: missing [robot] table")
    unknown = sorted(set(r) - ROBOT_KEYS)
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) robot.{', robot.'.join(unknown)} (allowed: "
                          f"{', '.join(sorted(ROBOT_KEYS))}; the Rust node refuses others too)")
    for k in ("model", "urdf", "end_effector"):
        if not isinstance(r.get(k), str) or not r[k]:
            raise ConfigError(f"robot.{k} must be a non-empty string, got {r.get(k)!r}")
    base_link = r.get("base_link", "root_link")
    if not isinstance(base_link, str) or not base_link:
        raise ConfigError(f"robot.base_link must be a non-empty link name, got {base_link!r}")
    active = r.get("active_joints")
    if not isinstance(active, list) or not active or not all(isinstance(j, str) for j in active):
        raise ConfigError(f"robot.active_joints must be a non-empty list of names, got {active!r}")
    if len(set(active)) != len(active):
        raise ConfigError(f"robot.active_joints has duplicates: {active!r}")
    monitored = r.get("monitored_links", [])
    if not isinstance(monitored, list) or not all(isinstance(l, str) and l for l in monitored):
        raise ConfigError(f"robot.monitored_links must be a list of link names, got {monitored!r}")
    home: dict[str, float] = {}
    for k, v in d.get("home", {}).items():
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ConfigError(f"home.{k} must be a finite number, got {v!r}")
        home[str(k)] = float(v)
    demo = d.get("demo", {})
    if not isinstance(demo, dict) or set(demo) - {"obstacle_link"}:
        raise ConfigError(f"{path}: [demo] takes obstacle_link only, got {demo!r}")
    obstacle_link = demo.get("obstacle_link")
    if obstacle_link is not None and obstacle_link not in monitored:
        raise ConfigError(f"demo.obstacle_link = {obstacle_link!r} is not one of robot.monitored_links {monitored}")
    limits: dict[str, tuple[float, float]] = {}
    for j in d.get("limits", {}):
        lo, hi = _vec(d["limits"], j, 2, "limits")
        if not lo < hi:
            raise ConfigError(f"limits.{j}: lower {lo} must be < upper {hi}")
        limits[j] = (lo, hi)
    c = d.get("control", {})
    b = d.get("bridge", {})
    urdf = Path(r["urdf"])
    cfg = RobotConfig(
        model=r["model"],
        urdf=urdf if urdf.is_absolute() else root / urdf,
        base_position=_vec(r, "base_position", 3, "robot"),  # type: ignore[arg-type]
        base_yaw=float(r.get("base_yaw", 0.0)),
        active_joints=tuple(active),
        end_effector=r["end_effector"],
        monitored_links=tuple(monitored),
        home=home,
        limits=limits,
        kp=float(c.get("kp", 400.0)),
        kd=float(c.get("kd", 40.0)),
        physics_hz=float(c.get("physics_hz", 1000.0)),
        joint_stop_margin=float(c.get("joint_stop_margin", 0.5)),
        joint_state_hz=float(b.get("joint_state_hz", 100.0)),
        link_distance_hz=float(b.get("link_distance_hz", 100.0)),
        distance_max=float(b.get("distance_max", 0.5)),
        root=root,
        base_link=base_link,
        demo_obstacle_link=obstacle_link,
    )
    for name, val in (("control.kp", cfg.kp), ("control.kd", cfg.kd), ("control.physics_hz", cfg.physics_hz),
                      ("bridge.joint_state_hz", cfg.joint_state_hz),
                      ("bridge.link_distance_hz", cfg.link_distance_hz)):
        if not (math.isfinite(val) and val > 0):
            raise ConfigError(f"{name} must be finite and > 0, got {val}")
    if not (math.isfinite(cfg.joint_stop_margin) and cfg.joint_stop_margin >= 0):
        raise ConfigError(f"control.joint_stop_margin must be >= 0, got {cfg.joint_stop_margin}")
    if prepare:
        from .robots import ensure_urdf  # robots builds on this module: imported here

        ensure_urdf(cfg)
    elif not cfg.urdf.exists():
        return cfg
    notes = check_robot(cfg, d)
    cfg = replace(cfg, limits=active_limits(cfg.urdf, cfg.active_joints, cfg.limits), notes=tuple(notes))
    for n in notes:
        if (path, n) not in _WARNED:
            _WARNED.add((path, n))
            logging.getLogger("sim_bridge.config").warning(f"robot config {path}: warning: {n}")
    return cfg


_WARNED: set[tuple[Path, str]] = set()   # each note of a config is logged once per process


@dataclass(frozen=True)
class MarkerRules:
    """The one rule set for obstacle markers, `[inputs]` of config/node.toml, applied alike by the
    node (/cdmp/obstacles) and the bridge: CUBE, SPHERE or CYLINDER; frame "" or one of `frames`;
    finite coordinates within `max_coordinate_m`; scales in (0, `max_size_m`]; a rotation
    (normalised); at most `max_obstacles` held; a message applies atomically."""

    frames: tuple[str, ...] = ("world",)
    max_coordinate_m: float = 100.0
    max_size_m: float = 10.0
    max_obstacles: int = 64


def load_marker_rules(node_toml: str | Path | None) -> MarkerRules:
    """The marker rules of a node config (defaults when `node_toml` is None or has no [inputs])."""
    if node_toml is None:
        return MarkerRules()
    with open(node_toml, "rb") as f:
        i = tomllib.load(f).get("inputs", {})
    d = MarkerRules()
    rules = MarkerRules(
        frames=tuple(str(x) for x in i.get("frames", d.frames)),
        max_coordinate_m=float(i.get("max_coordinate_m", d.max_coordinate_m)),
        max_size_m=float(i.get("max_obstacle_size_m", d.max_size_m)),
        max_obstacles=int(i.get("max_obstacles", d.max_obstacles)),
    )
    if not rules.frames:
        raise ConfigError(f"{node_toml}: inputs.frames must list at least one frame")
    for k in ("max_coordinate_m", "max_size_m"):
        v = getattr(rules, k)
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"{node_toml}: inputs.{k} = {v} must be finite and > 0")
    return rules


@dataclass(frozen=True)
class ObstacleSpec:
    """A primitive obstacle. Sizes as visualization_msgs/Marker scale: box = full extents (x, y, z),
    sphere = diameters (the largest is used), cylinder = diameters in x and y (the larger is used),
    height in z (axis along local z): the shape rule of the Rust core's `cdmp::planning::Shape`."""

    id: str                            # "<ns>/<id>" as in /cdmp/obstacles
    shape: str                         # "box" | "sphere" | "cylinder"
    size: tuple[float, float, float]   # [m]
    position: tuple[float, float, float]           # world [m]
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # quaternion x, y, z, w
    color: tuple[float, float, float, float] = (0.6, 0.4, 0.2, 1.0)


@dataclass(frozen=True)
class CupSpec:
    position: tuple[float, float, float]  # centre of the floor disc's top [m]
    radius: float = 0.045                 # inner radius [m]
    height: float = 0.06                  # wall height [m]
    wall_thickness: float = 0.004
    floor_thickness: float = 0.004
    n_walls: int = 20


@dataclass(frozen=True)
class BallSpec:
    radius: float = 0.012
    mass: float = 0.01
    offset: tuple[float, float, float] = (0.0, 0.0, -0.03)  # held at ee position + offset (world) [m]


@dataclass(frozen=True)
class SceneSpec:
    name: str
    start: dict[str, float]               # start posture of the active joints (others: home)
    obstacles: tuple[ObstacleSpec, ...] = ()
    cup: CupSpec | None = None
    ball: BallSpec | None = None
    goal_ee: tuple[float, float, float] | None = None
    start_ee: tuple[float, float, float] | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _obstacle(o: dict[str, Any], where: str) -> ObstacleSpec:
    shape = o.get("shape")
    if shape not in ("box", "sphere", "cylinder"):
        raise ConfigError(f"{where}.shape must be box, sphere or cylinder, got {shape!r}")
    size = _vec(o, "size", 3, where)
    if min(size) <= 0:
        raise ConfigError(f"{where}.size must be > 0, got {size}")
    return ObstacleSpec(
        id=str(o.get("id", where)),
        shape=shape,
        size=size,  # type: ignore[arg-type]
        position=_vec(o, "position", 3, where),  # type: ignore[arg-type]
        orientation=_vec(o, "orientation", 4, where) if "orientation" in o else (0.0, 0.0, 0.0, 1.0),  # type: ignore[arg-type]
        color=_vec(o, "color", 4, where) if "color" in o else (0.6, 0.4, 0.2, 1.0),  # type: ignore[arg-type]
    )


def load_scenes(path: str | Path) -> dict[str, SceneSpec]:
    path = Path(path).resolve()
    with open(path, "rb") as f:
        d = tomllib.load(f)
    scenes: dict[str, SceneSpec] = {"empty": SceneSpec(name="empty", start={})}
    for name, s in d.items():
        if not isinstance(s, dict):
            continue
        obs = tuple(_obstacle(o, f"{name}.obstacles[{i}]") for i, o in enumerate(s.get("obstacles", [])))
        cup = None
        if "cup" in s:
            c = s["cup"]
            cup = CupSpec(position=_vec(c, "position", 3, f"{name}.cup"),  # type: ignore[arg-type]
                          radius=float(c.get("radius", 0.045)), height=float(c.get("height", 0.06)),
                          wall_thickness=float(c.get("wall_thickness", 0.004)),
                          floor_thickness=float(c.get("floor_thickness", 0.004)),
                          n_walls=int(c.get("n_walls", 20)))
        ball = None
        if "ball" in s:
            b = s["ball"]
            ball = BallSpec(radius=float(b.get("radius", 0.012)), mass=float(b.get("mass", 0.01)),
                            offset=_vec(b, "offset", 3, f"{name}.ball") if "offset" in b else (0.0, 0.0, -0.03))  # type: ignore[arg-type]
        known = {"start", "obstacles", "cup", "ball", "goal_ee", "start_ee"}
        scenes[name] = SceneSpec(
            name=name,
            start={str(k): float(v) for k, v in s.get("start", {}).items()},
            obstacles=obs,
            cup=cup,
            ball=ball,
            goal_ee=_vec(s, "goal_ee", 3, name) if "goal_ee" in s else None,  # type: ignore[arg-type]
            start_ee=_vec(s, "start_ee", 3, name) if "start_ee" in s else None,  # type: ignore[arg-type]
            extra={k: v for k, v in s.items() if k not in known},
        )
    return scenes
