#!/usr/bin/env bash
# cdmp's Python API (`import cdmp`, the wheel setup.sh installs) against movement_primitives and
# pydmps on the work of bench_vs_python.sh, in one Python process. Prints
# `ratio_py_vs_pydmps: X` and, last, `ratio_py_vs_movement_primitives: X` (their imitate + rollout
# time over ours; the project's bar is >= 100).
# Usage: launch_scripts/bench_python_api.sh [--reps N] [--rounds N] [--json FILE]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh" >/dev/null
# shellcheck source=/dev/null
source "$here/env.sh"
exec "$CDMP_VENV/bin/python" "$here/bench_python_api.py" "$@"
