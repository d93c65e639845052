#!/usr/bin/env bash
# Benchmarks cdmp against movement_primitives and pydmps on the same work, in one run. Its last lines
# (movement_primitives' rollout time over ours): `ratio_cdmp_cached_vs_movement_primitives` (a CDMP
# rolled out again on its cached phase table), `ratio_cdmp_fresh_vs_movement_primitives` (a fresh
# CDMP that computes its basis every step, as the peer does) and `ratio_vs_movement_primitives`
# (a fresh plain DMP).
# Usage: launch_scripts/bench_vs_python.sh [--reps N] [--json FILE]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh" >/dev/null
# shellcheck source=/dev/null
source "$here/env.sh"
# numpy of the peers: measure with the machine's default BLAS settings for this command only
exec "$CDMP_VENV/bin/python" "$here/bench_vs_python.py" --cdmp "$CDMP_BIN" "$@"
