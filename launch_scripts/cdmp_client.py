#!/usr/bin/env python3
"""`launch_scripts/cdmp_client.py ...`: the command line of `sim_bridge.client` (the Python client
of the cdmp node); see that module for the commands. Importable code lives there:
`from sim_bridge.client import CdmpClient`."""
from __future__ import annotations

import sys
from pathlib import Path

try:
    from sim_bridge.client import main
except ImportError:  # run without `source launch_scripts/env.sh`: the package beside this folder
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim_bridge"))
    from sim_bridge.client import main

if __name__ == "__main__":
    sys.exit(main())
