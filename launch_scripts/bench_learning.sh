#!/usr/bin/env bash
# PI² learning throughput on N sim bridges. The last two lines: `bridge_duty_cycle: X` (throughput
# over the bridges' own pace during the run times N: the share of the time they simulate) and
# `learning_throughput_ratio: X` (throughput over the simulator's standalone in-process pace,
# measured before, between and after the learning sessions, times N; the headline).
# Usage: launch_scripts/bench_learning.sh [--bridges 2] [--updates 6] [--rollouts 5] [--chunks 3] [--json FILE]
#   [--discovery-range LOCALHOST|SUBNET|OFF] (default: ROS_AUTOMATIC_DISCOVERY_RANGE, else LOCALHOST)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh" >/dev/null
# shellcheck source=/dev/null
source "$here/env.sh"
exec "$CDMP_VENV/bin/python" "$here/bench_learning.py" --cdmp "$CDMP_BIN" "$@"
