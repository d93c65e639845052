"""The cdmp node on another URDF arm, end to end in the simulator (`node_demo.sh --robot panda|iiwa`):
the command line of `cdmp_experiments.robot_demo` (its docstring lists the steps and the checks).

    python launch_scripts/robot_demo.py --robot panda|iiwa --out DIR [--mode online|plan]
        [--obstacle-clearance M]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.robot_demo import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main())
