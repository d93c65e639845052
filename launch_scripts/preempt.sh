#!/usr/bin/env bash
# Preemption in the simulator (issue 25, item 7): the sim bridge (logging the reference it follows
# at 1 kHz) and the cdmp node on a private ROS_DOMAIN_ID, in plan and online mode and the contrast
# (plans started at rest): >= 50 joint goals at random instants while the arm moves, a limit change
# and a cancel mid-motion (launch_scripts/preempt.py says how).
# Usage: launch_scripts/preempt.sh --out DIR [preempt.py options, e.g. --goals 60 --cpu-load 2]
# Writes DIR/summary.json, DIR/preempt_velocity.png, DIR/<run>/reference.npz, DIR/logs/. About 3 min.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out=""
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="${2:?--out needs a directory}"; shift 2 ;;
    --out=*) out="${1#--out=}"; shift ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) args+=("$1"); shift ;;
  esac
done
[ -n "$out" ] || { echo "usage: $0 --out DIR [options]" >&2; exit 2; }
"$here/setup.sh"
# shellcheck source=/dev/null
source "$here/env.sh"
cd "$CDMP_ROOT"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# ROS_DOMAIN_ID if set; else the driver picks a private one on which no other process has nodes
if [ -n "${ROS_DOMAIN_ID:-}" ]; then args+=(--domain-id "$ROS_DOMAIN_ID"); fi
mkdir -p "$out"
pid=""
# the driver starts and stops the bridges and the nodes itself (also on SIGTERM); this trap makes
# sure it gets that signal when the script is interrupted, and that nothing outlives a deadline
cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 1 150); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
    kill -KILL "$pid" 2>/dev/null || true
  fi
}
trap cleanup EXIT INT TERM
# deadline: 15 minutes (3 runs of ~1 min each; more goals take longer: CDMP_PREEMPT_TIMEOUT_S)
timeout --signal=TERM --kill-after=30 "${CDMP_PREEMPT_TIMEOUT_S:-900}" \
  "$CDMP_VENV/bin/python" "$here/preempt.py" --out "$out" ${args[@]+"${args[@]}"} &
pid=$!
rc=0
wait "$pid" || rc=$?
pid=""
exit "$rc"
