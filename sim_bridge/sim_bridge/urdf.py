"""The kinematic tree of a URDF as the robot config checks need it: links, and the ``<joint>``
elements that are children of ``<robot>`` (a ``<transmission>``'s ``<joint>`` is not a joint of the
tree; ``<mimic>`` is recorded, not followed). No numpy, no pybullet: the Rust core's
``RobotModel::from_urdf_str`` reads the same elements.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

MOVABLE = ("revolute", "continuous", "prismatic")
TYPES = ("fixed", "floating", "planar", *MOVABLE)


class UrdfError(ValueError):
    """The file is not a URDF whose joints form one tree; the message names the element."""


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` of the tree."""

    name: str
    type: str                       # one of TYPES
    parent: str                     # parent link
    child: str                      # child link
    lower: float                    # position limits [rad or m]; -inf/inf without (continuous, fixed)
    upper: float
    velocity: float                 # <limit velocity>; inf when absent or 0
    mimic: str | None = None        # the joint it mimics, if any


@dataclass(frozen=True)
class Urdf:
    """Links and joints of a URDF (``path`` for messages)."""

    path: Path
    links: tuple[str, ...]
    joints: dict[str, UrdfJoint]

    def parent_joint(self, link: str) -> UrdfJoint | None:
        """The joint whose child is ``link`` (None for the root)."""
        return next((j for j in self.joints.values() if j.child == link), None)

    def joints_above(self, link: str) -> list[str]:
        """The joints between ``link`` and the root, nearest first."""
        by_child = {j.child: j for j in self.joints.values()}
        out: list[str] = []
        cur = link
        while cur in by_child and len(out) <= len(self.joints):
            j = by_child[cur]
            out.append(j.name)
            cur = j.parent
        return out

    def movable(self) -> list[str]:
        """Names of the joints that can be active joints of a CDMP (revolute or prismatic, not mimic)."""
        return [j.name for j in self.joints.values() if j.type in ("revolute", "prismatic") and j.mimic is None]


def _float(el: ET.Element, attr: str, default: float, where: str) -> float:
    text = el.get(attr)
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise UrdfError(f"{where}: {attr}={text!r} is not a number") from None


def read_urdf(path: str | Path) -> Urdf:
    """Parse ``path``; raise UrdfError (a ValueError) naming what is wrong, FileNotFoundError when
    the file is missing."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise UrdfError(f"does not parse as XML: {e}") from None
    if root.tag != "robot":
        raise UrdfError(f"its root element is <{root.tag}>, not <robot>")
    links = tuple(str(l.get("name", "")) for l in root.findall("link"))
    if not links:
        raise UrdfError("has no <link>")
    if len(set(links)) != len(links):
        dup = sorted({n for n in links if links.count(n) > 1})
        raise UrdfError(f"has duplicate links {dup}")
    joints: dict[str, UrdfJoint] = {}
    children: set[str] = set()
    for el in root.findall("joint"):          # children of <robot> only
        name = el.get("name")
        where = f"joint {name!r}"
        if not name:
            raise UrdfError("a <joint> has no name")
        if name in joints:
            raise UrdfError(f"has two joints named {name!r}")
        jtype = el.get("type", "")
        if jtype not in TYPES:
            raise UrdfError(f"{where}: type {jtype!r} is not a URDF joint type ({', '.join(TYPES)})")
        p, c = el.find("parent"), el.find("child")
        parent = p.get("link", "") if p is not None else ""
        child = c.get("link", "") if c is not None else ""
        for role, link in (("parent", parent), ("child", child)):
            if link not in links:
                raise UrdfError(f"{where}: its {role} link {link!r} is not a <link> of the URDF")
        if child in children:
            raise UrdfError(f"link {child!r} has more than one parent joint")
        children.add(child)
        lim = el.find("limit")
        lower, upper, vel = -math.inf, math.inf, math.inf
        if jtype in ("revolute", "prismatic"):
            lower = _float(lim, "lower", 0.0, where) if lim is not None else 0.0
            upper = _float(lim, "upper", 0.0, where) if lim is not None else 0.0
        if lim is not None and jtype in MOVABLE:
            v = _float(lim, "velocity", math.inf, where)
            vel = v if math.isfinite(v) and v > 0 else math.inf
        m = el.find("mimic")
        joints[name] = UrdfJoint(name, jtype, parent, child, lower, upper, vel,
                                 None if m is None else str(m.get("joint", "")))
    roots = [l for l in links if l not in children]
    if len(roots) != 1:
        raise UrdfError(f"expected one root link, found {roots}")
    return Urdf(path, links, joints)
