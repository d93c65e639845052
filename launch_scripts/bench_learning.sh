#!/usr/bin/env bash
# PI² learning throughput on N sim bridges against the bridges' in-process real-time factor
# times N; the last line is `learning_throughput_ratio: X`.
# Usage: launch_scripts/bench_learning.sh [--bridges 2] [--updates 6] [--rollouts 5] [--json FILE]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh" >/dev/null
# shellcheck source=/dev/null
source "$here/env.sh"
exec "$CDMP_VENV/bin/python" "$here/bench_learning.py" --cdmp "$CDMP_BIN" "$@"
