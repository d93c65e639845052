#!/usr/bin/env bash
# Loop latency of the online closed loop: from a link-distance sample in the sim bridge to the first
# trajectory point that reacts to it arriving back (stimulus: a board appearing inside the upper arm's
# influence zone while the arm rests under a running online motion). Prints p50 / p99 and writes
# OUT/summary.json. Usage: launch_scripts/bench_loop_latency.sh [--out DIR] [--trials N] [--cpu-load N]
# (--cpu-load 2: next to two CPU-bound processes). About 0.7 s a trial.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out="${TMPDIR:-/tmp}/cdmp_loop_latency"
trials=100
load=0
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="${2:?}"; shift 2 ;;
    --trials) trials="${2:?}"; shift 2 ;;
    --cpu-load) load="${2:?}"; shift 2 ;;
    -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
"$here/setup.sh"
# shellcheck source=/dev/null
source "$here/env.sh"
cd "$CDMP_ROOT"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((100 + $$ % 100))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
timeout --signal=TERM --kill-after=30 $((120 + trials * 3)) \
  "$CDMP_VENV/bin/python" "$here/reach_e2e.py" --only latency --out "$out" --domain-id "$ROS_DOMAIN_ID" \
  --latency-trials "$trials" --cpu-load "$load"
"$CDMP_VENV/bin/python" - "$out/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"loop_latency_p50_ms: {s['loop_latency_p50_ms']:.2f}")
print(f"loop_latency_p99_ms: {s['loop_latency_p99_ms']:.2f}")
print(f"loop_latency_max_ms: {s['loop_latency_max_ms']:.2f} ({s['loop_latency_trials']} trials, "
      f"{s['online_cpu_load_processes']} CPU-bound processes beside)")
PY
