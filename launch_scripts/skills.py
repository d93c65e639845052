#!/usr/bin/env python3
"""Skills from demonstrations in the simulator (issue 26): the command line of
`cdmp_experiments.skills` (its `cli` module lists the steps and what summary.json holds).

    python launch_scripts/skills.py --out DIR [--domain-id N] [--strict]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.skills.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
