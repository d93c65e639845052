#!/usr/bin/env bash
# THE test command: sets everything up (idempotent), then runs every test suite.
#   Rust: unit, property and integration tests of the core (cargo test --release).
#   Python: the sim bridge's tests and the end-to-end tests in tests/ (pytest).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh"
# shellcheck source=/dev/null
source "$here/env.sh"
cd "$CDMP_ROOT"
echo "[tests] cargo test --release --workspace"
cargo test --release --workspace
py_dirs=()
for d in sim_bridge/tests tests; do
  if compgen -G "$d/test_*.py" >/dev/null; then py_dirs+=("$d"); fi
done
if [ ${#py_dirs[@]} -gt 0 ]; then
  echo "[tests] pytest ${py_dirs[*]}"
  "$CDMP_VENV/bin/python" -m pytest -q "${py_dirs[@]}"
fi
echo "[tests] all suites passed"
