#!/usr/bin/env python3
"""cdmp against movement_primitives and pydmps, same work, one run (bench_vs_python.sh): the
command line of `cdmp_experiments.bench_vs_python` (its docstring lists the printed ratios).

    python launch_scripts/bench_vs_python.py [--cdmp BIN] [--reps 30] [--rounds 6] [--json F]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.bench_vs_python import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
