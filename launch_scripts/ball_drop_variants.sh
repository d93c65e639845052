#!/usr/bin/env bash
# Variants of the ball-drop experiment, each a full `ball_drop.sh` (own bridges, own domain) with
# fewer runs, for docs/experiments.md's variants table: the deviations from the paper that an option
# restores (Eq. 24's (g - x0) forcing scaling, exploration through the tanh bound alone), how `g_N Theta^T Theta` is charged, and how sensitive
# the result is to the noise magnitude, h, the noise mode and the start posture (an offset of the
# torso pitch, and the torso pitch held with the hand at x0).
#
#   launch_scripts/ball_drop_variants.sh [--runs 5] [--updates 12] [--out results/ball_drop_variants]
#       [--only NAME[,NAME...]]
#
# Writes OUT/<variant>/summary.json for each, and OUT/variants.json and OUT/variants.md (one row
# per variant: first success median, final success, final cost, learned and exploratory torso
# pitch range, CDMP samples outside the limits).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=/dev/null
source "$here/env.sh"

runs=5 updates=12 out="$CDMP_ROOT/results/ball_drop_variants" only=""
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs="$2"; shift 2 ;;
    --updates) updates="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "ball_drop_variants.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
out="$(realpath -m "$out")"
mkdir -p "$out"

# name | table | what changes (--set arguments)
variants=(
  "default|both|"
  "noise_free|cost|ball_drop.parameter_cost=noise_free"
  "noisy_unprojected|cost|ball_drop.parameter_cost=noisy"
  "shape_std_0.02|sens|ball_drop.pi2.shape_noise_std=0.02"
  "shape_std_0.1|sens|ball_drop.pi2.shape_noise_std=0.1"
  "h_5|sens|ball_drop.pi2.h=5"
  "h_20|sens|ball_drop.pi2.h=20"
  "per_rollout|sens|ball_drop.pi2.noise_mode=per_rollout"
  "start_torso_pitch_+0.05|sens|ball_drop.start_offset.torso_pitch=0.05"
  "forcing_goal_minus_start|dev|ball_drop.forcing_scaling=goal_minus_start"
  "tanh_only|dev|ball_drop.kinematic_limits=false"
  "start_held_torso_+0.25|sens|ball_drop.start_torso_pitch=0.25"
)
for v in "${variants[@]}"; do
  IFS='|' read -r name _ sets <<<"$v"
  if [ -n "$only" ] && [[ ",$only," != *",$name,"* ]]; then continue; fi
  args=()
  for s in $sets; do args+=(--set "$s"); done
  echo "[variants] $name (${sets:-as configured}): $runs runs x $updates updates"
  ROS_DOMAIN_ID="" "$here/ball_drop.sh" --runs "$runs" --updates "$updates" --out "$out/$name" \
    --no-snapshots --no-control --no-start-variant "${args[@]}" >"$out/$name.log" 2>&1 \
    || echo "[variants] $name FAILED (log: $out/$name.log)" >&2
done

python - "$out" "${variants[@]}" <<'PY'
import json, sys
from pathlib import Path
out = Path(sys.argv[1])
rows = []
for v in sys.argv[2:]:
    name, table, sets = v.split("|")
    p = out / name / "summary.json"
    if not p.exists():
        continue
    s = json.loads(p.read_text())
    rows.append({"variant": name, "table": table, "set": sets, **{k: s.get(k) for k in (
        "runs", "first_success_rollouts", "first_success_rollouts_median", "final_success_rate",
        "final_cost_mean", "torso_pitch_min", "torso_pitch_max", "exploratory_torso_pitch_min",
        "exploratory_torso_pitch_max", "exploratory_limit_violations")}})
(out / "variants.json").write_text(json.dumps(rows, indent=2))
f = lambda x, d=3: "-" if x is None else f"{x:.{d}f}"
lines = ["| variant | changed | first success, median | learned policy in cup | final cost | "
         "learned torso pitch [rad] | exploratory torso pitch [rad] | CDMP samples outside |",
         "|---|---|---|---|---|---|---|---|"]
for r in rows:
    lines.append(f"| {r['variant']} | {r['set'] or '-'} | {f(r['first_success_rollouts_median'], 1)} | "
                 f"{round(r['final_success_rate'] * r['runs'])} of {r['runs']} | {f(r['final_cost_mean'], 2)} | "
                 f"{f(r['torso_pitch_min'])} .. {f(r['torso_pitch_max'])} | "
                 f"{f(r['exploratory_torso_pitch_min'])} .. {f(r['exploratory_torso_pitch_max'])} | "
                 f"{r['exploratory_limit_violations']} |")
(out / "variants.md").write_text("\n".join(lines) + "\n")
print("\n".join(lines))
PY
