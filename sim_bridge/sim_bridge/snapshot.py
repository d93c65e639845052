"""PNG snapshots of a simulation with pybullet's tiny renderer (headless, works in DIRECT mode).

    python -m sim_bridge.snapshot --scene ball_drop --out build/snapshots/ball_drop.png
        [--posture goal] [--width 800 --height 600] [--yaw 150 --pitch -20 --distance 1.1]
        [--target 0.2 0.1 0.75]

``--posture`` takes "start" (default) or a table of active-joint values of the scene in
config/scenes.toml (e.g. "goal" of the reaching scene).
"""

from __future__ import annotations

import argparse
import math
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from .plant import pb


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an (h, w, 3) or (h, w, 4) uint8 image as PNG (zlib only, no imaging library)."""
    img = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(png)
    return path


def render(cid: int, width: int = 800, height: int = 600, target: tuple[float, float, float] = (0.2, 0.1, 0.75),
           distance: float = 1.1, yaw: float = 150.0, pitch: float = -20.0) -> np.ndarray:
    """RGB image (h, w, 3) of physics client ``cid`` seen from an orbit camera around ``target``."""
    view = pb.computeViewMatrixFromYawPitchRoll(target, distance, yaw, pitch, 0.0, 2, physicsClientId=cid)
    proj = pb.computeProjectionMatrixFOV(45.0, width / height, 0.05, 10.0, physicsClientId=cid)
    _, _, rgba, _, _ = pb.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER,
                                         lightDirection=(1.0, 1.0, 2.0), shadow=0, physicsClientId=cid)
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[..., :3]


def bounding_box(cid: int, bodies: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned bounding box (lower, upper corners) of every link of ``bodies`` as posed
    now (pybullet's link AABBs, from the collision shapes)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for b in bodies:
        for link in range(-1, pb.getNumJoints(b, physicsClientId=cid)):
            a, c = pb.getAABB(b, link, physicsClientId=cid)
            if all(np.isfinite(a)) and all(np.isfinite(c)):
                lo, hi = np.minimum(lo, a), np.maximum(hi, c)
    return lo, hi


def framing(lower: np.ndarray, upper: np.ndarray, width: int = 800, height: int = 600, yaw: float = 50.0,
            pitch: float = -25.0, fov_deg: float = 45.0, margin: float = 1.08) -> dict[str, Any]:
    """Keyword arguments of ``render`` for an orbit camera (``yaw``, ``pitch`` [deg]) that sees the
    whole box [lower, upper]: aimed at its centre, at the smallest distance where all 8 corners are
    inside the field of view (``fov_deg`` vertical, as ``render``'s projection), shrunk by
    ``margin``."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    centre = 0.5 * (lower + upper)
    view = np.asarray(pb.computeViewMatrixFromYawPitchRoll(centre.tolist(), 1.0, yaw, pitch, 0.0, 2)).reshape(4, 4).T
    tan_v = math.tan(math.radians(fov_deg) / 2) / margin
    tan_h = tan_v * width / height
    distance = 0.1
    for corner in np.array(np.meshgrid(*zip(lower, upper))).T.reshape(-1, 3):
        x, y, z = (view @ np.append(corner, 1.0))[:3]   # camera frame at distance 1 (it looks along -z)
        # at distance D the depth of the corner is -z + D - 1; it must see |x| and |y| inside the field
        distance = max(distance, abs(x) / tan_h + z + 1.0, abs(y) / tan_v + z + 1.0)
    return dict(target=tuple(float(v) for v in centre), distance=float(distance), yaw=yaw, pitch=pitch,
                width=width, height=height)


def snapshot(sim: Any, path: str | Path, **camera: Any) -> Path:
    """Render a Simulation (rollout.Simulation) to a PNG file; ``camera``: keyword arguments of render."""
    return write_png(path, render(sim.plant.cid, **camera))


def main(argv: list[str] | None = None) -> int:
    from .config import load_robot, load_scenes, repo_root
    from .rollout import Simulation

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default=str(repo_root() / "config" / "robot.toml"))
    ap.add_argument("--scenes", default=str(repo_root() / "config" / "scenes.toml"))
    ap.add_argument("--scene", default="reaching")
    ap.add_argument("--posture", default="start")
    ap.add_argument("--out", default=None)
    ap.add_argument("--width", type=int, default=800)
    ap.add_argument("--height", type=int, default=600)
    ap.add_argument("--yaw", type=float, default=150.0)
    ap.add_argument("--pitch", type=float, default=-20.0)
    ap.add_argument("--distance", type=float, default=1.1)
    ap.add_argument("--target", type=float, nargs=3, default=(0.2, 0.1, 0.75), metavar=("X", "Y", "Z"))
    a = ap.parse_args(argv)
    cfg = load_robot(a.config)
    scenes = load_scenes(a.scenes)
    sim = Simulation(cfg, scenes)
    q = None
    if a.posture != "start":
        table = scenes[a.scene].extra.get(a.posture)
        if not isinstance(table, dict):
            ap.error(f"--posture {a.posture!r}: scene {a.scene!r} has no such table of joint values")
        q = sim.start_posture(a.scene)[sim.plant.active_dofs]
        for j, v in table.items():
            q[list(cfg.active_joints).index(j)] = float(v)
    sim.reset(a.scene, q)
    out = a.out or str(cfg.root / "build" / "snapshots" / f"{a.scene}_{a.posture}.png")
    p = snapshot(sim, out, width=a.width, height=a.height, yaw=a.yaw, pitch=a.pitch, distance=a.distance,
                 target=tuple(a.target))
    print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
