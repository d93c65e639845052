#!/usr/bin/env python3
"""Learning throughput of PI² on the sim bridges against what the bridges can do (bench_learning.sh):
the command line of `cdmp_experiments.bench_learning` (its docstring defines the ratios).

    python launch_scripts/bench_learning.py --cdmp BIN [--bridges 2] [--updates 6] [--rollouts 5] [--chunks 3]
        [--json F]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.bench_learning import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
