"""Cleaned iCub URDF for pybullet (and the Rust kinematics), derived from the icub-models wheel.

The raw URDF has 213 links, 174 without <inertial> (pybullet then gives each 1 kg and unit inertia).
The cleaned copy:
  * drops massless leaf links (skin, IMU, F/T frames) and their fixed joints,
  * keeps the frames the project needs (``*_dh_frame``, ``*_sole``) with a negligible inertial,
  * adds an identity ``world`` base link (fixed joint world -> root_link, zero origin), so that
    pybullet's base frame is root_link's frame (pybullet places a base at its inertial frame),
  * rewrites ``package://iCub/...`` mesh URIs to absolute paths,
  * drops <gazebo> and <sensor> elements (they name dropped links).
Joint origins, axes and limits and every kept link's inertial are copied unchanged, so the
kinematics are identical to the raw URDF.

The layering: config <- model <- robots (robots prepares every robot's URDF, the iCub's with this
module; this module knows nothing of the other robots).

    python -m sim_bridge.model [--config config/robot.toml] [--force]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from .config import load_robot, repo_root

KEEP_PATTERNS = (r".*_dh_frame$", r".*_sole$")
NEGLIGIBLE_MASS = 1e-6
NEGLIGIBLE_INERTIA = 1e-10
VERSION = "3"  # bump when the cleaning changes (invalidates caches)


def is_icub_model(model: str) -> bool:
    """``model`` is a model name of the icub-models wheel (the robot needs this module's cleaning)."""
    try:
        import icub_models
    except ImportError:
        return False
    try:
        return Path(icub_models.get_model_file(model)).is_file()
    except (FileNotFoundError, ValueError, OSError):
        return False


def raw_urdf_path(model: str) -> Path:
    import icub_models

    p = Path(icub_models.get_model_file(model))
    if not p.is_file():
        raise FileNotFoundError(f"icub-models has no model {model!r} (looked at {p})")
    return p


def _keep(name: str) -> bool:
    return any(re.match(p, name) for p in KEEP_PATTERNS)


def add_world_link(root: ET.Element, child: str) -> None:
    """Inserts an identity ``world`` link (negligible inertial) as the fixed parent of the root
    link ``child``: pybullet then places the URDF's frame, not the root's inertial frame."""
    world = ET.Element("link", name="world")
    inertial = ET.SubElement(world, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(NEGLIGIBLE_MASS))
    e = repr(NEGLIGIBLE_INERTIA)
    ET.SubElement(inertial, "inertia", ixx=e, ixy="0", ixz="0", iyy=e, iyz="0", izz=e)
    fixed = ET.Element("joint", name="world_fixed_joint", type="fixed")
    ET.SubElement(fixed, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(fixed, "parent", link="world")
    ET.SubElement(fixed, "child", link=child)
    root.insert(0, fixed)
    root.insert(0, world)


def clean_urdf_text(raw_text: str, share_dir: Path) -> str:
    """Return the cleaned URDF text. ``share_dir`` is the folder holding ``iCub/`` (package root)."""
    root = ET.fromstring(raw_text)
    links: dict[str, ET.Element] = {str(l.get("name")): l for l in root.findall("link")}
    joints = root.findall("joint")
    child_of = {j.find("child").get("link"): j for j in joints}  # type: ignore[union-attr]
    parents = {j.find("parent").get("link") for j in joints}  # type: ignore[union-attr]

    # iteratively drop massless leaves (a leaf may become one once its children are gone)
    while True:
        drop = [n for n, l in links.items()
                if l.find("inertial") is None and n not in parents and not _keep(n) and n in child_of]
        if not drop:
            break
        for n in drop:
            root.remove(links.pop(n))
            j = child_of.pop(n)
            root.remove(j)
        parents = {j.find("parent").get("link") for j in root.findall("joint")}  # type: ignore[union-attr]

    for l in links.values():
        if l.find("inertial") is None:
            inertial = ET.SubElement(l, "inertial")
            ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(inertial, "mass", value=repr(NEGLIGIBLE_MASS))
            e = repr(NEGLIGIBLE_INERTIA)
            ET.SubElement(inertial, "inertia", ixx=e, ixy="0", ixz="0", iyy=e, iyz="0", izz=e)

    for tag in ("gazebo", "sensor"):
        for el in root.findall(tag):
            root.remove(el)

    # absolute mesh paths
    for m in root.iter("mesh"):
        fn = m.get("filename", "")
        if fn.startswith("package://"):
            m.set("filename", str(share_dir / fn[len("package://"):]))

    # identity world base link
    roots = [n for n in links if n not in child_of]
    if len(roots) != 1:
        raise ValueError(f"expected one root link, found {roots}")
    add_world_link(root, roots[0])
    ET.indent(root)
    return ('<?xml version="1.0"?>\n<!-- generated by sim_bridge.model (version ' + VERSION +
            ') from the icub-models wheel: do not edit -->\n' + ET.tostring(root, encoding="unicode") + "\n")


def ensure_clean_urdf(model: str, out: Path, force: bool = False) -> Path:
    """Write the cleaned URDF of ``model`` to ``out`` unless an up-to-date copy is there."""
    raw = raw_urdf_path(model)
    raw_text = raw.read_text()
    share_dir = raw.parents[3]  # <share>/iCub/robots/<model>/model.urdf -> <share>
    key = hashlib.sha256((VERSION + model + str(share_dir) + raw_text).encode()).hexdigest()
    stamp = out.with_suffix(out.suffix + ".sha256")
    if not force and out.is_file() and stamp.is_file() and stamp.read_text().strip() == key:
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")   # several processes may race here
    tmp.write_text(clean_urdf_text(raw_text, share_dir))
    tmp.replace(out)
    tmp_stamp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
    tmp_stamp.write_text(key + "\n")
    tmp_stamp.replace(stamp)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default=str(repo_root() / "config" / "robot.toml"))
    ap.add_argument("--force", action="store_true")
    a = ap.parse_args(argv)
    cfg = load_robot(a.config)
    if not is_icub_model(cfg.model):
        ap.error(f"robot.model = {cfg.model!r} of {a.config} is not an icub-models model: its URDF is "
                 "prepared by `python -m sim_bridge.robots`")
    p = ensure_clean_urdf(cfg.model, cfg.urdf, a.force)  # what robots.ensure_urdf does for an iCub
    print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
