"""The URDF a robot config names, made loadable by pybullet and by the Rust node (urdf-rs).

Three kinds of robot config (``robot.urdf`` relative to the repository root):

* an iCub (``robot.model`` is an icub-models model name, e.g. ``iCubGazeboV2_5``): the cleaned
  copy of sim_bridge.model (``build/icub/model_clean.urdf``);
* ``robot.urdf = "build/robots/pybullet_data/<rel>"``: a *prepared copy* of the URDF ``<rel>`` of
  the pybullet_data package (e.g. ``franka_panda/panda.urdf``, ``kuka_iiwa/model.urdf``), written
  here. It differs from the source in two ways only:
    - mesh filenames are absolute (``package://X`` and relative ``X`` resolved against the source
      URDF's folder, as pybullet does), so the copy loads from anywhere and the Rust node reads a
      path independent of the venv's Python version;
    - an identity ``world`` link (negligible inertial at its origin, fixed joint with zero origin)
      becomes the parent of the URDF's root link, as for the iCub: pybullet reports a base at its
      inertial frame (``getBasePositionAndOrientation`` of the raw panda.urdf placed at z = 0 gives
      z = 0.05, panda_link0's inertial origin), the ``world`` link's inertial frame is its frame.
  Joint origins, axes, limits and every inertial are copied unchanged (same kinematics and dynamics).
* any other URDF: loaded as it is (it must exist).

Idempotent: a copy is rewritten only when its source, the source's location or this module's
VERSION changed (sha256 stamp next to it); several processes may race safely (atomic renames).

    python -m sim_bridge.robots [CONFIG ...] [--force]    (default: every config/robots/*.toml)
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Mapping

import numpy as np

from .config import ConfigError, RobotConfig, load_robot, repo_root

VERSION = "1"  # bump when the preparation changes (invalidates the copies)
PREPARED_PREFIX = ("build", "robots", "pybullet_data")
NEGLIGIBLE_MASS = 1e-6
NEGLIGIBLE_INERTIA = 1e-10


def is_icub_model(model: str) -> bool:
    """``model`` is a model name of the icub-models wheel (the robot needs sim_bridge.model's cleaning)."""
    try:
        import icub_models  # type: ignore[import-untyped]
    except ImportError:
        return False
    try:
        return Path(icub_models.get_model_file(model)).is_file()
    except (FileNotFoundError, ValueError, OSError):
        return False


def pybullet_data_dir() -> Path:
    import pybullet_data  # type: ignore[import-untyped]

    return Path(pybullet_data.getDataPath())


def prepared_source(urdf: Path, root: Path) -> Path | None:
    """The pybullet_data URDF that ``urdf`` (absolute) is the prepared copy of, or None when
    ``urdf`` is not under ``root/build/robots/pybullet_data/``."""
    try:
        rel = urdf.relative_to(root.joinpath(*PREPARED_PREFIX))
    except ValueError:
        return None
    return pybullet_data_dir() / rel


def _resolve_mesh(filename: str, src_dir: Path) -> str:
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        p = src_dir / rest
        if not p.is_file():
            # package://<package>/<path>: pybullet also tries without the package name
            parts = Path(rest).parts
            if len(parts) > 1 and (src_dir / Path(*parts[1:])).is_file():
                p = src_dir / Path(*parts[1:])
        return str(p.resolve())
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    p = Path(filename)
    return str((p if p.is_absolute() else src_dir / p).resolve())


def prepare_urdf_text(src_text: str, src_dir: Path) -> str:
    """The prepared URDF text (see the module docstring); ``src_dir`` is the source URDF's folder."""
    root = ET.fromstring(src_text)
    links = [str(l.get("name")) for l in root.findall("link")]
    joints = root.findall("joint")
    children = {j.find("child").get("link") for j in joints if j.find("child") is not None}  # type: ignore[union-attr]
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ValueError(f"expected one root link, found {roots}")
    for m in root.iter("mesh"):
        fn = m.get("filename", "")
        if fn:
            resolved = _resolve_mesh(fn, src_dir)
            if not Path(resolved).is_file():
                raise FileNotFoundError(f"mesh {fn!r} of the URDF in {src_dir} not found (looked at {resolved})")
            m.set("filename", resolved)
    if roots[0] != "world":
        if "world" in links:
            raise ValueError("the URDF has a link named 'world' that is not its root")
        if any(j.get("name") == "world_fixed_joint" for j in joints):
            raise ValueError("the URDF already has a joint named 'world_fixed_joint'")
        world = ET.Element("link", name="world")
        inertial = ET.SubElement(world, "inertial")
        ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(NEGLIGIBLE_MASS))
        e = repr(NEGLIGIBLE_INERTIA)
        ET.SubElement(inertial, "inertia", ixx=e, ixy="0", ixz="0", iyy=e, iyz="0", izz=e)
        fixed = ET.Element("joint", name="world_fixed_joint", type="fixed")
        ET.SubElement(fixed, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(fixed, "parent", link="world")
        ET.SubElement(fixed, "child", link=roots[0])
        root.insert(0, fixed)
        root.insert(0, world)
    ET.indent(root)
    return ('<?xml version="1.0"?>\n<!-- generated by sim_bridge.robots (version ' + VERSION + ') from '
            + str(src_dir) + ': do not edit -->\n' + ET.tostring(root, encoding="unicode") + "\n")


def ensure_prepared_urdf(src: Path, out: Path, force: bool = False) -> Path:
    """Write the prepared copy of ``src`` to ``out`` unless an up-to-date copy is there."""
    if not src.is_file():
        raise FileNotFoundError(f"source URDF {src} does not exist (pybullet_data has no such file)")
    src_text = src.read_text()
    key = hashlib.sha256((VERSION + str(src.resolve()) + src_text).encode()).hexdigest()
    stamp = out.with_suffix(out.suffix + ".sha256")
    if not force and out.is_file() and stamp.is_file() and stamp.read_text().strip() == key:
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")   # several processes may race here
    tmp.write_text(prepare_urdf_text(src_text, src.resolve().parent))
    tmp.replace(out)
    tmp_stamp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
    tmp_stamp.write_text(key + "\n")
    tmp_stamp.replace(stamp)
    return out


def ensure_urdf(cfg: RobotConfig, force: bool = False) -> Path:
    """The URDF the plant loads for ``cfg``, generated first when it is a cleaned (iCub) or
    prepared (pybullet_data) copy; raise ConfigError when it cannot exist."""
    if is_icub_model(cfg.model):
        from .model import ensure_clean_urdf

        return ensure_clean_urdf(cfg.model, cfg.urdf, force)
    src = prepared_source(cfg.urdf, cfg.root)
    if src is not None:
        if not src.is_file():
            raise ConfigError(f"robot.urdf = {cfg.urdf}: a prepared copy of pybullet_data's "
                              f"{src.relative_to(pybullet_data_dir())}, which does not exist ({src})")
        return ensure_prepared_urdf(src, cfg.urdf, force)
    if not cfg.urdf.is_file():
        raise ConfigError(f"robot.urdf = {cfg.urdf} does not exist (robot.model = {cfg.model!r} is not an "
                          "icub-models model and the path is not under build/robots/pybullet_data/)")
    return cfg.urdf


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    v = np.array([float(x) for x in text.split()])
    if v.shape != (n,):
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return v


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(x) for x in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float) / float(np.linalg.norm(axis))
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def link_offset(urdf: Path, link: str, home: Mapping[str, float],
                active: tuple[str, ...] | list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of ``link``'s frame in the URDF root frame, the joints between them at ``home``
    (missing: 0); raise ConfigError when ``link`` is not in the URDF or an active joint moves it
    (the rule of the Rust core's ``Chain::new`` for ``robot.base_link``)."""
    root = ET.parse(urdf).getroot()
    links = {str(l.get("name")) for l in root.findall("link")}
    if link not in links:
        raise ConfigError(f"robot.base_link = {link!r} is not a link of {urdf}")
    parent_joint = {j.find("child").get("link"): j for j in root.findall("joint")}  # type: ignore[union-attr]
    R, p = np.eye(3), np.zeros(3)
    cur = link
    while cur in parent_joint:
        j = parent_joint[cur]
        name, jtype = str(j.get("name")), str(j.get("type"))
        if name in active:
            raise ConfigError(f"robot.base_link = {link!r} is moved by active joint {name!r}")
        o = j.find("origin")
        Rj = rpy_matrix(_floats(None if o is None else o.get("rpy"), 3))
        pj = _floats(None if o is None else o.get("xyz"), 3)
        ax = j.find("axis")
        axis = _floats(None if ax is None else ax.get("xyz"), 3) if ax is not None else np.array([1.0, 0.0, 0.0])
        v = float(home.get(name, 0.0))
        if jtype in ("revolute", "continuous") and v != 0.0:
            Rj = Rj @ axis_angle_matrix(axis, v)
        elif jtype == "prismatic" and v != 0.0:
            pj = pj + Rj @ (axis / np.linalg.norm(axis) * v)
        # T_parent_cur = T_joint; accumulate T_root_link = T_parent_cur @ T_cur_link
        R, p = Rj @ R, Rj @ p + pj
        cur = str(j.find("parent").get("link"))  # type: ignore[union-attr]
    return R, p


def robot_configs(root: Path | None = None) -> list[Path]:
    """Every config/robots/*.toml, sorted."""
    return sorted(((root or repo_root()) / "config" / "robots").glob("*.toml"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("configs", nargs="*", help="robot configs (default: every config/robots/*.toml)")
    ap.add_argument("--force", action="store_true", help="rewrite the copies even when up to date")
    a = ap.parse_args(argv)
    paths = [Path(p) for p in a.configs] or robot_configs()
    for p in paths:
        cfg = load_robot(p)
        out = ensure_urdf(cfg, a.force)
        try:
            shown = out.relative_to(cfg.root)
        except ValueError:
            shown = out
        print(f"{p.name}: {shown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
