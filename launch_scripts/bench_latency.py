#!/usr/bin/env python3
"""Latency of the cdmp node over real DDS, goal published -> trajectory received (bench_latency.sh):
the command line of `cdmp_experiments.bench_latency` (its docstring says how it is measured).

    python launch_scripts/bench_latency.py [--bin BIN] [--goals N] [--rates 100,1000]
        [--planners cdmp,cdmp_cached] [--gap S] [--duration S] [--out F.json]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.bench_latency import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
