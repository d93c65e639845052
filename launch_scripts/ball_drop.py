"""Summary, plots and snapshots of the ball-drop experiment (used by launch_scripts/ball_drop.sh): the
command line of `cdmp_experiments.ball_drop` (its `cli` module lists what is written).

    python launch_scripts/ball_drop.py --out DIR [--skills DIR/runs/*.json] [--no-snapshots]
        [--speedup DIR/speedup.json] [--control DIR/control/runs]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))  # without env.sh too

from cdmp_experiments.ball_drop.cli import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main())
