"""Reference kinematics/dynamics numbers from pybullet, for cross-checking the Rust kinematics.

    python -m sim_bridge.reference [--n 20] [--seed 7] [--config config/robot.toml]
        [--out sim_bridge/tests/data/kinematics_reference.json]

For ``n`` seeded random postures of the active joints inside the CDMP limits (other joints at home)
plus home itself, writes: q (active joints, config order), the end-effector position and the 3 x 7
position Jacobian of its frame origin (world frame), the world positions and quaternions (x, y, z, w)
of the monitored links' frames, and the 7 x 7 active-joint block of the mass matrix. Frames and base
pose as in the robot config (config/robot.toml: the cleaned iCub URDF, kinematics identical to the
raw one; config/robots/panda.toml -> kinematics_reference_panda.json, iiwa likewise).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from .config import load_robot, repo_root
from .plant import Plant


def reference(n: int, seed: int, config: str | Path | None = None) -> dict[str, Any]:
    cfg = load_robot(repo_root() / "config" / "robot.toml" if config is None else config)
    rng = np.random.default_rng(seed)
    samples = []
    with Plant(cfg) as pl:
        qs = [pl.home[pl.active_dofs]] + [rng.uniform(pl.cdmp_lower, pl.cdmp_upper) for _ in range(n)]
        for qa in qs:
            q = pl.full_from_active(qa)
            ee = pl.fk(q)[0]
            J = pl.jacobian_active(q)
            links = {}
            for name in cfg.monitored_links:
                p, o = pl.link_pose(pl.link_index[name])
                links[name] = {"position": p.tolist(), "quaternion_xyzw": o.tolist()}
            M = pl.mass_matrix(q)[np.ix_(pl.active_dofs, pl.active_dofs)]
            samples.append({"q": np.asarray(qa).tolist(), "ee_position": ee.tolist(), "ee_jacobian": J.tolist(),
                            "links": links, "mass_matrix": M.tolist()})
    extra = {} if cfg.base_link == "root_link" else {"base_link": cfg.base_link}
    return {"model": cfg.model, "urdf": str(cfg.urdf.relative_to(cfg.root)), **extra,
            "base_position": list(cfg.base_position),
            "base_yaw": cfg.base_yaw, "active_joints": list(cfg.active_joints), "end_effector": cfg.end_effector,
            "home": cfg.home, "seed": seed, "source": "pybullet 3.2.7, URDF_USE_INERTIA_FROM_FILE",
            "samples": samples}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--config", default=None, help="robot config (default config/robot.toml)")
    ap.add_argument("--out", default=str(repo_root() / "sim_bridge" / "tests" / "data" / "kinematics_reference.json"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(reference(a.n, a.seed, a.config), indent=1) + "\n")
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
