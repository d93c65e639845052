#!/usr/bin/env bash
# THE test command: sets everything up (idempotent), then runs every test suite.
#   Rust: unit, property and integration tests of the workspace (cargo test --release), and the
#   core's once more on the scalar path (CDMP_FORCE_SCALAR=1: the vector path is what a CPU with
#   AVX2 runs by default; tests/simd_paths.rs compares the two bit for bit in one process).
#   Python: ruff and mypy over sim_bridge/, launch_scripts/*.py, cdmp_py/ and tests/; the sim
#   bridge's and the experiments' tests, the Python package's (cdmp_py/tests) and the end-to-end
#   tests in tests/ (pytest).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh"
# shellcheck source=/dev/null
source "$here/env.sh"
cd "$CDMP_ROOT"
# Python lint and types first (seconds): a failure stops here, before the long suites
# (ruff.toml, mypy.ini; sim_bridge/README.md, "Checks")
echo "[tests] ruff check"
"$CDMP_VENV/bin/ruff" check
echo "[tests] mypy"
"$CDMP_VENV/bin/mypy" sim_bridge/sim_bridge sim_bridge/cdmp_experiments launch_scripts/*.py
"$CDMP_VENV/bin/mypy" sim_bridge/tests
"$CDMP_VENV/bin/mypy" tests
"$CDMP_VENV/bin/mypy" cdmp_py/tests cdmp_py/python/cdmp cdmp_py/examples
echo "[tests] cargo test --release --workspace"
cargo test --release --workspace
echo "[tests] CDMP_FORCE_SCALAR=1 cargo test --release -p cdmp"
CDMP_FORCE_SCALAR=1 cargo test --release -p cdmp
py_dirs=()
for d in sim_bridge/tests cdmp_py/tests tests; do
  if compgen -G "$d/test_*.py" >/dev/null; then py_dirs+=("$d"); fi
done
if [ ${#py_dirs[@]} -gt 0 ]; then
  echo "[tests] pytest ${py_dirs[*]}"
  "$CDMP_VENV/bin/python" -m pytest -q "${py_dirs[@]}"
fi
echo "[tests] all suites passed"
