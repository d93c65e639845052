#!/usr/bin/env python3
"""Discovery under start-up races (vendor/README.md): the command line of
`cdmp_experiments.discovery_stress` (its docstring says what a round does).

    source launch_scripts/env.sh
    $CDMP_VENV/bin/python launch_scripts/discovery_stress.py --rounds 12 --load 3 --range SUBNET [--bin BIN]
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.discovery_stress import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
