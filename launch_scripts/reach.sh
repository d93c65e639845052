#!/usr/bin/env bash
# Reaching with link obstacle avoidance (paper IV-B, Fig. 4a-b) end to end: the sim bridge and the
# cdmp node on a private ROS_DOMAIN_ID, the goal (0.350, 0.091, 0.853) m with a board at the final
# upper-arm pose, measured in pybullet (launch_scripts/reach_e2e.py says how).
# Usage: launch_scripts/reach.sh --out DIR [reach_e2e.py options, e.g. --board scene --strong-factor 500]
# Writes DIR/summary.json, DIR/reach_sim_*.png, DIR/snapshot_*.png, DIR/logs/. About 30-40 s.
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
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((100 + $$ % 100))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
mkdir -p "$out"
pid=""
# the driver starts and stops the bridge and the node itself (also on SIGTERM); this trap makes
# sure it gets that signal when the script is interrupted, and that nothing outlives a deadline
cleanup() {
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
    kill -KILL "$pid" 2>/dev/null || true
  fi
}
trap cleanup EXIT INT TERM
# deadline: well under 5 minutes (the run takes ~30-40 s)
timeout --signal=TERM --kill-after=30 240 \
  "$CDMP_VENV/bin/python" "$here/reach_e2e.py" --out "$out" --domain-id "$ROS_DOMAIN_ID" ${args[@]+"${args[@]}"} &
pid=$!
rc=0
wait "$pid" || rc=$?
pid=""
exit "$rc"
