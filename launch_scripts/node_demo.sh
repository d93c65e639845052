#!/usr/bin/env bash
# Drives the cdmp node the way a ROS user would, with launch_scripts/cdmp_client.py in place of
# `ros2 topic pub`: starts the sim bridge (scene "empty") and the node on a private
# ROS_DOMAIN_ID, then sends a joint goal, a goal outside the limits (rejected), new limits,
# an obstacle and the paper's Cartesian reaching goal, printing the node's answer to each.
# Usage: launch_scripts/node_demo.sh [--online]   (needs launch_scripts/setup.sh done)
#        launch_scripts/node_demo.sh --robot panda|iiwa --out DIR [--mode online|plan]
#        launch_scripts/node_demo.sh --robot-config PATH --node-config PATH --out DIR [--mode ...]
#          any URDF arm: a shipped one (config/robots/<robot>.toml, config/nodes/<robot>.toml) or
#          yours (the two files of docs/robots.md): a joint goal, a Cartesian goal, an obstacle
#          (with the link field off, then on) and new limits, every trajectory checked; writes
#          DIR/summary.json (ee_error_m, ...) and DIR/snapshot.png (launch_scripts/robot_demo.py);
#          a config mistake: one line naming its key, exit code 2
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=/dev/null
source "$here/env.sh"
cd "$CDMP_ROOT"
for a in "$@"; do
  if [ "$a" = "--robot" ] || [ "$a" = "--robot-config" ] || [ "$a" = "--node-config" ]; then
    "$here/setup.sh" >/dev/null
    exec "$CDMP_VENV/bin/python" "$here/robot_demo.py" "$@"
  fi
done
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((100 + $$ % 100))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
logs="$(mktemp -d)"
cfg="$logs/node.toml"
sed "s#^robot = \"robot.toml\"#robot = \"$CDMP_ROOT/config/robot.toml\"#" config/node.toml > "$cfg"
if [ "${1:-}" = "--online" ]; then sed -i 's/^mode = "plan"/mode = "online"/' "$cfg"; fi
pids=()
# SIGTERM: background jobs of a script ignore SIGINT
cleanup() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
"$CDMP_VENV/bin/python" -m sim_bridge.node --config config/robot.toml --scenes config/scenes.toml \
  --scene empty > "$logs/bridge.log" 2>&1 &
pids+=($!)
"$CDMP_BIN" node --config "$cfg" > "$logs/node.log" 2>&1 &
pids+=($!)
"$CDMP_VENV/bin/python" "$here/cdmp_client.py" watch > "$logs/watch.log" 2>&1 &
pids+=($!)
client() { echo "\$ cdmp_client.py $*"; "$CDMP_VENV/bin/python" "$here/cdmp_client.py" --timeout 20 "$@" || true; echo; }
echo "[demo] ROS_DOMAIN_ID=$ROS_DOMAIN_ID, logs in $logs"
# wait until the node is up and has the bridge's /joint_states (pybullet takes a few seconds)
"$CDMP_VENV/bin/python" "$here/cdmp_client.py" --timeout 60 ready || { cat "$logs"/*.log; exit 1; }
client goal --joints l_shoulder_pitch,l_elbow --positions -0.9,1.3
client goal --joints l_elbow --positions 2.5
client limits --joints l_elbow --lower 0.5 --upper 1.6
client goal --joints l_elbow --positions 1.7
client limits --joints l_elbow --lower 0.2618 --upper 1.85
# the board of the reaching experiment, where `cdmp reach-model` puts it (the uncoupled upper arm
# ends 1.37 cm inside it): a thin box whose z axis is the board normal
"$CDMP_BIN" reach-model --out "$logs/reach_model" > /dev/null
read -r pos size quat < <("$CDMP_VENV/bin/python" - "$logs/reach_model/summary.json" <<'PY'
import json, math, sys
d = json.load(open(sys.argv[1]))
n = d["board_normal"]
s = math.hypot(n[0], n[1]); a = math.atan2(s, n[2]); k = math.sin(a / 2) / s if s > 1e-12 else 0.0
q = (-n[1] * k, n[0] * k, 0.0, math.cos(a / 2))
f = lambda v: ",".join(f"{x:.6f}" for x in v)
print(f(d["board_centre_m"]), f([2 * h for h in d["board_half_extents_m"]]), f(q))
PY
)
client obstacle --ns board --id 1 --type cube --position "$pos" --size "$size" --orientation "$quat"
client goal-point 0.350 0.091 0.853
sleep 3
echo "[demo] everything the node said on /cdmp/status and /cdmp/trajectory:"
cat "$logs/watch.log"
