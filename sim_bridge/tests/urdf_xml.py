"""Typed lookups in a parsed URDF for the tests: a missing element or attribute fails the test with
its name (instead of an AttributeError on None)."""

from __future__ import annotations

import xml.etree.ElementTree as ET


def child(el: ET.Element, path: str) -> ET.Element:
    """``el.find(path)``, which the URDF must have."""
    found = el.find(path)
    assert found is not None, f"no {path} in <{el.tag} name={el.get('name')!r}>"
    return found


def attr(el: ET.Element, name: str) -> str:
    """The attribute ``name`` of ``el``, which the URDF must have."""
    value = el.get(name)
    assert value is not None, f"no {name} in <{el.tag}>"
    return value
