"""Writes the URDF a robot config names when it is a generated copy (a prepared pybullet_data URDF,
the cleaned iCub) and checks the config against it: `python -m sim_bridge.robots` without
`source launch_scripts/env.sh`.

    .venv/bin/python launch_scripts/prepare_robot.py [CONFIG ...] [--force]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from sim_bridge.robots import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main())
