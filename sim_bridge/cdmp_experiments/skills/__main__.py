"""`python -m cdmp_experiments.skills --out DIR`: see cdmp_experiments.skills.cli."""
from __future__ import annotations

import sys

from cdmp_experiments.skills.cli import main

if __name__ == "__main__":
    sys.exit(main())
