"""Plain conversions shared by the client, the bridge, the tests and the experiments (no rclpy):
numbers written as text, ROS times and durations as seconds."""

from __future__ import annotations

from typing import Protocol


class SecNanosec(Protocol):
    """A ``builtin_interfaces`` Duration or Time (or anything with ``sec`` and ``nanosec``)."""

    @property
    def sec(self) -> int: ...

    @property
    def nanosec(self) -> int: ...


def floats(text: str) -> list[float]:
    """``"0.1,0.2"``, ``"[0.35, 0.091, 0.853]"`` or ``"(1, 2)"`` -> a list of floats (empty entries
    skipped): the shell's lists of numbers and the node's status values (``ee_final``)."""
    return [float(v) for v in text.strip("[]() ").split(",") if v.strip()]


def seconds(d: SecNanosec) -> float:
    """A Duration or Time in seconds (``sec + nanosec * 1e-9``)."""
    return d.sec + d.nanosec * 1e-9


def nanoseconds(t: SecNanosec) -> int:
    """A Duration or Time in integer nanoseconds."""
    return t.sec * 1_000_000_000 + t.nanosec
