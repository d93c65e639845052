#!/usr/bin/env bash
# Latency of the cdmp node over real DDS (goal published -> trajectory received), 200 goals,
# 2 s 7-DoF plans with points at 100 Hz and 1 kHz. Usage: launch_scripts/bench_latency.sh [--out FILE]
# Needs the set-up of launch_scripts/setup.sh (venv, cdmp_msgs, release binary).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=/dev/null
source "$here/env.sh"
[ -x "$CDMP_BIN" ] || { echo "missing $CDMP_BIN: run launch_scripts/setup.sh" >&2; exit 1; }
exec "$CDMP_VENV/bin/python" "$here/bench_latency.py" --bin "$CDMP_BIN" "$@"
