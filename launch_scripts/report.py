#!/usr/bin/env python3
"""Every `summary.json` under a results directory into `REPORT.md` (run_experiments.sh): the command
line of `cdmp_experiments.report`.

    python launch_scripts/report.py [RESULTS_DIR]     (default results)
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.report import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
