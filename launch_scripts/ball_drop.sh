#!/usr/bin/env bash
# The ball-drop experiment (paper Sec. IV-C, Fig. 4c-d, 5, 6): N sim bridges in their own
# namespaces on a private ROS_DOMAIN_ID, R learning runs of PI² (different seeds) over them, then
# DIR/summary.json, DIR/table.md and the plots. Everything started here is stopped on exit, also on
# failure or Ctrl-C.
#
#   launch_scripts/ball_drop.sh [--runs 10] [--out results/ball_drop] [--bridges 2] [--updates 12]
#       [--rollouts 5] [--seed0 1] [--timeout 30] [--speedup] [--no-snapshots] [--no-control]
#       [--start-torso-pitch 0.25] [--start-runs 3] [--no-start-variant] [--variants FILE]
#       [--set KEY=VALUE]... [--discovery-range LOCALHOST|SUBNET|OFF] [--remote-bridges NS1,NS2]
#
# The plain-DMP control (same task, noise, seeds and updates with an unbounded DMP) runs after
# the CDMP runs into DIR/control/ unless --no-control. The start-posture variant (--start-runs
# runs, seeds seed0.., with the start torso pitch held at --start-torso-pitch and the hand at x0:
# ball_drop.start_torso_pitch) runs into DIR/start_variant/ unless --no-start-variant; its torso
# extremes go to summary.json's start_posture_variant. --set is passed to every `cdmp learn` and
# to the summary (e.g. --set ball_drop.pi2.h=5; see `cdmp learn --help`); --variants names
# ball_drop_variants.sh's variants.json for the summary's deviations_from_paper.
# --speedup: one more learning run (seed0) with 1 bridge and with all bridges, timed
# (DIR/speedup.json). Requires `cargo build --release` and the venv (launch_scripts/setup.sh).
# Several hosts: --discovery-range SUBNET (default: ROS_AUTOMATIC_DISCOVERY_RANGE, else LOCALHOST)
# and --remote-bridges with the namespaces of bridges started on other machines on the same
# ROS_DOMAIN_ID (`--bridges 0` uses those only); docs/learning.md, "Several bridges, several hosts".
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=/dev/null
source "$here/env.sh"

runs=10 out="$CDMP_ROOT/results/ball_drop" bridges=2 updates=12 rollouts=5 seed0=1 timeout=30
speedup=0 snapshots=1 control=1 start_pitch=0.25 start_runs=3 start_variant=1 variants=""
range="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}" remote=""
sets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --bridges) bridges="$2"; shift 2 ;;
    --updates) updates="$2"; shift 2 ;;
    --rollouts) rollouts="$2"; shift 2 ;;
    --seed0) seed0="$2"; shift 2 ;;
    --timeout) timeout="$2"; shift 2 ;;
    --speedup) speedup=1; shift ;;
    --no-snapshots) snapshots=0; shift ;;
    --no-control) control=0; shift ;;
    --start-torso-pitch) start_pitch="$2"; shift 2 ;;
    --start-runs) start_runs="$2"; shift 2 ;;
    --no-start-variant) start_variant=0; shift ;;
    --variants) variants="$2"; shift 2 ;;
    --set) sets+=(--set "$2"); shift 2 ;;
    --discovery-range) range="$2"; shift 2 ;;
    --remote-bridges) remote="$2"; shift 2 ;;
    -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
    *) echo "ball_drop.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for v in runs bridges updates rollouts start_runs; do
  if ! [[ "${!v}" =~ ^[0-9]+$ ]] || { [ "${!v}" -lt 1 ] && [ "$v" != bridges ]; }; then
    echo "ball_drop.sh: --${v/_/-} = '${!v}' must be a positive integer" >&2; exit 2
  fi
done
case "$range" in
  LOCALHOST|SUBNET|OFF|SYSTEM_DEFAULT) ;;
  *) echo "ball_drop.sh: --discovery-range = '$range' must be LOCALHOST, SUBNET, OFF or SYSTEM_DEFAULT" >&2; exit 2 ;;
esac
if [ "$bridges" = 0 ] && [ -z "$remote" ]; then
  echo "ball_drop.sh: --bridges = 0 needs --remote-bridges (no bridge to learn on)" >&2; exit 2
fi
if ! [[ "$start_pitch" =~ ^[-+]?[0-9]*\.?[0-9]+$ ]]; then
  echo "ball_drop.sh: --start-torso-pitch = '$start_pitch' must be a number [rad]" >&2; exit 2
fi
[ -x "$CDMP_BIN" ] || { echo "ball_drop.sh: $CDMP_BIN missing: run cargo build --release" >&2; exit 2; }

out="$(realpath -m "$out")"
mkdir -p "$out/runs" "$out/logs" "$out/control/runs" "$out/start_variant/runs"
rm -f "$out"/runs/skill_*.json "$out"/control/runs/skill_*.json "$out"/start_variant/runs/skill_*.json
# a private domain unless the caller chose one
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((120 + $$ % 100))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="$range"

pids=()
cleanup() {
  local rc=$?
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  done
  exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

names=()
for i in $(seq 0 $((bridges - 1))); do
  ns="bd$i"
  names+=("$ns")
  python -m sim_bridge.node --scene ball_drop --namespace "$ns" --rollouts-only >"$out/logs/bridge_$ns.log" 2>&1 &
  pids+=($!)
done
more=()
[ -z "$remote" ] || IFS=, read -r -a more <<<"$remote"
names+=("${more[@]}")
bridge_list="$(IFS=,; echo "${names[*]}")"
echo "[ball_drop] ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery range $range, bridges $bridge_list, $runs runs x $updates updates x $rollouts rollouts -> $out"

learn() {  # seed bridges outdir logname [more cdmp learn arguments]
  local seed="$1" br="$2" dir="$3" log="$4"
  shift 4
  "$CDMP_BIN" learn --task ball_drop --updates "$updates" --rollouts "$rollouts" --seed "$seed" \
    --bridges "$br" --timeout "$timeout" --out "$dir" "${sets[@]}" "$@" 2> >(tee "$out/logs/$log.log" >&2)
}

failed=0
t0=$(date +%s.%N)
for r in $(seq 0 $((runs - 1))); do
  seed=$((seed0 + r))
  echo "[ball_drop] run $((r + 1))/$runs (seed $seed)"
  if ! learn "$seed" "$bridge_list" "$out/runs" "run_seed$seed" >"$out/logs/run_seed$seed.json"; then
    echo "[ball_drop] run with seed $seed FAILED (log: $out/logs/run_seed$seed.log)" >&2
    failed=$((failed + 1))
  fi
done
t1=$(date +%s.%N)
echo "[ball_drop] $runs runs in $(echo "$t1 - $t0" | bc) s ($failed failed)"

ctrl_args=()
if [ "$control" = 1 ]; then
  for r in $(seq 0 $((runs - 1))); do
    seed=$((seed0 + r))
    echo "[ball_drop] plain-DMP control run $((r + 1))/$runs (seed $seed)"
    if ! learn "$seed" "$bridge_list" "$out/control/runs" "control_seed$seed" \
        --set ball_drop.policy=dmp >/dev/null; then
      echo "[ball_drop] control run with seed $seed FAILED (log: $out/logs/control_seed$seed.log)" >&2
      failed=$((failed + 1))
    fi
  done
  ctrl_args=(--control "$out/control/runs")
fi

sv_args=()
if [ "$start_variant" = 1 ]; then
  for r in $(seq 0 $((start_runs - 1))); do
    seed=$((seed0 + r))
    echo "[ball_drop] start-posture variant (torso pitch $start_pitch) run $((r + 1))/$start_runs (seed $seed)"
    if ! learn "$seed" "$bridge_list" "$out/start_variant/runs" "start_variant_seed$seed" \
        --set "ball_drop.start_torso_pitch=$start_pitch" >/dev/null; then
      echo "[ball_drop] start-variant run with seed $seed FAILED (log: $out/logs/start_variant_seed$seed.log)" >&2
      failed=$((failed + 1))
    fi
  done
  sv_args=(--start-variant "$out/start_variant/runs" --start-torso-pitch "$start_pitch")
fi

sp_args=()
if [ "$speedup" = 1 ]; then
  echo "[ball_drop] speedup: one run (seed $seed0) with 1 bridge, then with $bridges"
  s0=$(date +%s.%N); learn "$seed0" "${names[0]}" "$out/speedup_1" speedup_1 >/dev/null; s1=$(date +%s.%N)
  learn "$seed0" "$bridge_list" "$out/speedup_n" speedup_n >/dev/null; s2=$(date +%s.%N)
  python - "$out/speedup.json" "$s0" "$s1" "$s2" "$bridges" <<'EOF'
import json, sys
p, s0, s1, s2, n = sys.argv[1], *map(float, sys.argv[2:5]), int(sys.argv[5])
a, b = s1 - s0, s2 - s1
json.dump({"wall_s_1": a, "wall_s_n": b, "n_bridges": n, "speedup": a / b}, open(p, "w"), indent=2)
print(f"[ball_drop] 1 bridge {a:.1f} s, {n} bridges {b:.1f} s: speedup x{a / b:.2f}")
EOF
  sp_args=(--speedup "$out/speedup.json")
fi

snap_args=()
[ "$snapshots" = 1 ] || snap_args=(--no-snapshots)
var_args=()
[ -z "$variants" ] || var_args=(--variants "$variants")
python "$here/ball_drop.py" --out "$out" "${sp_args[@]}" "${snap_args[@]}" "${ctrl_args[@]}" "${sv_args[@]}" \
  "${var_args[@]}" "${sets[@]}"
echo "[ball_drop] summary: $out/summary.json"
[ "$failed" = 0 ]
