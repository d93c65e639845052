#!/usr/bin/env bash
# Build the cdmp_msgs ROS 2 interface package (msgs_spec/cdmp_msgs) for Python, from the venv's ROS
# wheels, into build/msgs_install/cdmp_msgs. Idempotent: skipped when msgs_spec, this script and the
# venv's requirements are unchanged (hash stamp in the install folder). Called by setup.sh.
# Also generates the cleaned iCub URDF (python -m sim_bridge.model), which needs no ROS.
# Fixes needed with wheels (shared/recipes/ros2.md):
#   - cmake from apt (setup.sh installs it) and a C/C++ compiler;
#   - the wheels' exported *.cmake files hard-code the wheel builder's Python include dirs
#     (/opt/python/cp311-cp311/...): rewritten once to the venv's own;
#   - AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH point at the venv.
# A user with a full ROS 2 install builds the same package unchanged with `colcon build`.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
venv="${CDMP_VENV:-$root/.venv}"
build="${CDMP_BUILD:-$root/build}"
pkg="cdmp_msgs"
src="$root/msgs_spec/$pkg"
work="$build/msgs_build/$pkg"
prefix="$build/msgs_install/$pkg"
py="$venv/bin/python"
step() { printf '[build_msgs] %s\n' "$*"; }

[ -x "$py" ] || { echo "[build_msgs] no venv at $venv: run launch_scripts/setup.sh" >&2; exit 1; }

# 0. the cleaned iCub URDF (build/icub/model_clean.urdf) that the sim bridge and the Rust node load:
#    generated here so that it exists before any test runs (idempotent, ~0.1 s, cached with a stamp)
if [ -f "$root/config/robot.toml" ] && [ -d "$root/sim_bridge/sim_bridge" ]; then
  urdf="$(PYTHONPATH="$root/sim_bridge${PYTHONPATH:+:$PYTHONPATH}" "$py" -m sim_bridge.model --config "$root/config/robot.toml")" \
    || { echo "[build_msgs] generating the cleaned URDF failed" >&2; exit 1; }
  step "cleaned URDF: ${urdf#$root/}"
fi

want="$( (cd "$root" && find msgs_spec -type f -print0 | sort -z | xargs -0 sha256sum;
          sha256sum "$here/build_msgs.sh" "$here/requirements.txt" | sed "s|$root/||") | sha256sum | cut -d' ' -f1)"
stamp="$prefix/.cdmp-msgs.sha256"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  step "$pkg up to date ($prefix)"
  exit 0
fi
step "building $pkg into $prefix"

# 1. rewrite the wheel builder's Python paths in the exported cmake files (idempotent)
py_inc="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
np_inc="$("$py" -c 'import numpy; print(numpy.get_include())')"
mapfile -t bad < <(grep -rl '/opt/python/' "$venv/share" --include='*.cmake' 2>/dev/null || true)
if [ ${#bad[@]} -gt 0 ]; then
  sed -i \
    -e "s|/opt/python/cp3[0-9]*-cp3[0-9]*/lib/python3\.[0-9]*/site-packages/numpy/_core/include|$np_inc|g" \
    -e "s|/opt/python/cp3[0-9]*-cp3[0-9]*/lib/python3\.[0-9]*/site-packages/numpy/core/include|$np_inc|g" \
    -e "s|/opt/python/cp3[0-9]*-cp3[0-9]*/include/python3\.[0-9]*|$py_inc|g" \
    "${bad[@]}"
  step "rewrote Python include paths in ${#bad[@]} cmake files"
fi

# 2. configure, build, install with plain cmake (colcon would work as well)
export PATH="$venv/bin:$PATH"
export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export LD_LIBRARY_PATH="$venv/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export PYTHONPATH="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')${PYTHONPATH:+:$PYTHONPATH}"
rm -rf "$work" "$prefix"
mkdir -p "$work"
log="$work/build.log"
if ! {
  cmake -S "$src" -B "$work" -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX="$prefix" \
    -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$py" -DPYTHON_EXECUTABLE="$py" &&
  cmake --build "$work" -j "$(nproc)" &&
  cmake --install "$work"
} >"$log" 2>&1; then
  tail -40 "$log" >&2
  echo "[build_msgs] FAILED (full log: $log)" >&2
  exit 1
fi

# 3. check that the Python side imports with the layout env.sh expects
site="$(ls -d "$prefix"/lib/python3*/site-packages 2>/dev/null | head -1)"
[ -n "$site" ] || { echo "[build_msgs] no site-packages under $prefix/lib" >&2; exit 1; }
LD_LIBRARY_PATH="$prefix/lib:$LD_LIBRARY_PATH" PYTHONPATH="$site:$PYTHONPATH" \
  AMENT_PREFIX_PATH="$prefix:$AMENT_PREFIX_PATH" "$py" -c \
  'from cdmp_msgs.msg import JointLimits, LinkDistance, LinkDistanceArray, LearningProgress
from cdmp_msgs.msg import SkillGoal
from cdmp_msgs.srv import LearnPI2, ExecuteRollout, TeachSkill, ListSkills, DeleteSkill
from cdmp_msgs.action import ExecuteSkill' \
  || { echo "[build_msgs] built, but cdmp_msgs does not import" >&2; exit 1; }
echo "$want" > "$stamp"
step "$pkg built and importable"
