#!/usr/bin/env python3
"""Preemption in the simulator (issue 25, item 7): the command line of `cdmp_experiments.preempt`
(its `cli` module says what each run sends and what summary.json holds).

    python launch_scripts/preempt.py --out DIR [--goals N] [--seed S] [--cpu-load N] [--no-contrast]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.preempt.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
