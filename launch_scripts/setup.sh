#!/usr/bin/env bash
# Idempotent set-up of everything cdmp needs on a fresh Debian machine:
#   1. apt packages (cmake, a C/C++ compiler)           -- skipped when present
#   2. a Python venv at .venv with launch_scripts/requirements.txt -- skipped when the file is unchanged
#   3. the cdmp_msgs interface package built for Python  -- skipped when msgs_spec is unchanged
#      3b. the robot URDFs of config/robots/*.toml          -- each skipped when its source is unchanged
#   4. the Rust workspace in release mode (cargo is incremental)
#   5. the Python package cdmp (cdmp_py) into the venv     -- skipped when its sources are unchanged
# Each step prints one line; a failing step stops the script with its name.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
cd "$root"
venv="${CDMP_VENV:-$root/.venv}"
build="${CDMP_BUILD:-$root/build}"
mkdir -p "$build"
step() { printf '[setup] %s\n' "$*"; }

# 1. apt
need_apt=()
command -v cmake >/dev/null 2>&1 || need_apt+=(cmake)
command -v g++ >/dev/null 2>&1 || need_apt+=(g++)
command -v pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
[ -e /usr/include/fontconfig/fontconfig.h ] || need_apt+=(libfontconfig1-dev)
if [ ${#need_apt[@]} -gt 0 ]; then
  step "apt-get install ${need_apt[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq "${need_apt[@]}" >/dev/null
else
  step "apt packages present"
fi

# 2. Python venv
req="$here/requirements.txt"
stamp="$venv/.cdmp-requirements.sha256"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  step "python venv up to date ($venv)"
else
  step "python venv: installing $req"
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q --upgrade pip >/dev/null
  "$venv/bin/python" -m pip install -q -r "$req"
  # movement_primitives builds a Cython extension and needs numpy/cython at build time
  "$venv/bin/python" -m pip install -q --no-build-isolation -r "$here/requirements-peers.txt"
  echo "$want" > "$stamp"
fi

# 3. the interface package (added by the sim-bridge work; skipped while absent)
if [ -x "$here/build_msgs.sh" ] && [ -d "$root/msgs_spec/cdmp_msgs" ]; then
  "$here/build_msgs.sh"
fi

# 3b. the URDFs of config/robots/*.toml (python -m sim_bridge.robots): prepared copies of pybullet_data
#     URDFs under build/robots/ (absolute mesh paths, identity world link), the cleaned iCub for the
#     iCub configs; each rewritten only when its source changed (sha256 stamps)
if [ -d "$root/config/robots" ] && [ -f "$root/sim_bridge/sim_bridge/robots.py" ]; then
  robots="$(PYTHONPATH="$root/sim_bridge${PYTHONPATH:+:$PYTHONPATH}" "$venv/bin/python" -m sim_bridge.robots)" \
    || { echo "[setup] preparing the robot URDFs (python -m sim_bridge.robots) failed" >&2; exit 1; }
  step "robot URDFs: $(echo "$robots" | tr '\n' ' ')"
fi

# 4. Rust
if [ "${CDMP_SKIP_CARGO:-0}" != 1 ]; then
  step "cargo build --release"
  cargo build --release --quiet --bins
fi

# 5. the Python package `cdmp` (cdmp_py: PyO3 + maturin) as a wheel installed into the venv --
#    skipped when its sources and the core's are unchanged (sha256 stamp) and it imports; its own
#    target dir (target/maturin) keeps maturin's PyO3 settings from rebuilding the workspace's
if [ "${CDMP_SKIP_CARGO:-0}" != 1 ] && [ -f "$root/cdmp_py/pyproject.toml" ]; then
  py_stamp="$venv/.cdmp-py.sha256"
  py_want="$(find Cargo.toml Cargo.lock cdmp/Cargo.toml cdmp/src cdmp_py -type f ! -path 'cdmp_py/tests/*' \
    ! -path '*/__pycache__/*' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)"
  if [ -f "$py_stamp" ] && [ "$(cat "$py_stamp")" = "$py_want" ] \
    && (cd /tmp && "$venv/bin/python" -c "import cdmp") 2>/dev/null; then
    step "python package cdmp up to date"
  else
    step "python package cdmp: maturin build, pip install"
    "$venv/bin/python" -m pip install -q "maturin==1.16.0"
    rm -rf "$build/wheels"
    "$venv/bin/maturin" build --release --quiet -m cdmp_py/Cargo.toml --target-dir "$root/target/maturin" \
      -i "$venv/bin/python" --out "$build/wheels" >"$build/maturin.log" 2>&1 \
      || { cat "$build/maturin.log" >&2; echo "[setup] maturin build of cdmp_py failed" >&2; exit 1; }
    "$venv/bin/python" -m pip install -q --force-reinstall --no-deps "$build/wheels"/cdmp-*.whl
    echo "$py_want" > "$py_stamp"
  fi
fi
step "done"
