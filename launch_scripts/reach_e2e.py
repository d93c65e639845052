#!/usr/bin/env python3
"""Reaching with link obstacle avoidance (paper IV-B, Fig. 4a-b) end to end, measured in the simulator:
the command line of `cdmp_experiments.reach` (its `cli` module says what each step measures).

    python launch_scripts/reach_e2e.py --out DIR [--domain-id N] [--board sim|scene] ...
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.reach.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
