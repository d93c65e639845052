#!/usr/bin/env bash
# THE main job: sets everything up (idempotent), then reproduces the paper's experiments.
# Results (PNG plots, summary.json per experiment, results/REPORT.md) go to ${1:-results}.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh"
# shellcheck source=/dev/null
source "$here/env.sh"
out="$(realpath -m "${1:-$CDMP_ROOT/results}")"
mkdir -p "$out"
echo "[experiments] toy: goal adaptation (Fig. 3a)"
"$CDMP_BIN" toy goal-adaptation --out "$out/toy_goal_adaptation"
echo "[experiments] toy: steep demonstration (Fig. 3b)"
"$CDMP_BIN" toy steep --out "$out/toy_steep"
echo "[experiments] reaching with link avoidance, kinematic model (Fig. 4a-b)"
"$CDMP_BIN" reach-model --out "$out/reach_model"
echo "[experiments] reaching with link avoidance, node + simulator end to end (Fig. 4a-b)"
"$here/reach.sh" --out "$out/reach_sim"
echo "[experiments] preemption: goals, a limit change and a cancel while the arm moves, the 1 kHz reference judged (issue 25), ~3 min"
"$here/preempt.sh" --out "$out/preempt"
echo "[experiments] skills: a demonstration taught through ~/teach_skill, executed through ~/execute_skill toward 8 new goals, one canceled (issue 26), ~1-2 min"
"$here/skills.sh" --out "$out/skills"
echo "[experiments] ball drop learned with PI2 (Fig. 4c-d, 5, 6): 10 runs on 2 bridges and the plain-DMP control, ~10-14 min"
"$here/ball_drop.sh" --runs "${CDMP_BALL_DROP_RUNS:-10}" --out "$out/ball_drop"
"$CDMP_VENV/bin/python" "$here/report.py" "$out"
echo "[experiments] all done: $out"
