#!/usr/bin/env bash
# Skills from demonstrations in the simulator (issue 26): the sim bridge (iCub, scene "empty") and
# the cdmp node on a private ROS_DOMAIN_ID; a demonstration passing close to l_elbow's upper limit
# taught through ~/teach_skill, executed through the ~/execute_skill action toward 6 joint and
# 2 Cartesian goals, one execution canceled, every trajectory and measured state checked against
# the limits, the plain DMP of the same demonstration as the contrast (launch_scripts/skills.py).
# Usage: launch_scripts/skills.sh --out DIR [--domain-id N] [--strict: exit code 2 when a bar is missed]
# Writes DIR/summary.json, DIR/skills_joints.png, DIR/skills_bars.png, DIR/logs/. About 1-2 min.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out=""
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="${2:?--out needs a directory}"; shift 2 ;;
    --out=*) out="${1#--out=}"; shift ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) args+=("$1"); shift ;;
  esac
done
[ -n "$out" ] || { echo "usage: $0 --out DIR [--domain-id N]" >&2; exit 2; }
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
# deadline: 5 minutes (the run takes ~1-2 min)
timeout --signal=TERM --kill-after=30 300 \
  "$CDMP_VENV/bin/python" "$here/skills.py" --out "$out" --domain-id "$ROS_DOMAIN_ID" ${args[@]+"${args[@]}"} &
pid=$!
rc=0
wait "$pid" || rc=$?
pid=""
exit "$rc"
