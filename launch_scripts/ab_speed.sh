#!/usr/bin/env bash
# A/B of the core crate: the work tree's `cdmp` against another commit's, linked side by side in
# one process (the base under the name `cdmp_base`) and timed in interleaved rounds, so that this
# VM's speed swings hit both alike (criterion times one benchmark after the other, minutes apart).
# Usage: launch_scripts/ab_speed.sh [--base REV] [--dir DIR] [step|rollout|fresh|same ...]
#   step    [ROUNDS DOFS STEPS]  Integrator::step, DMP and CDMP (criterion's set-up)
#   rollout [ROUNDS]             whole rollouts, DMP and CDMP
#   fresh   [ROUNDS]             a fresh primitive's first rollout vs one on its phase table
#   same    [CASES]              bit-for-bit comparison of rollouts and step runs; exits 1 on any
# Default: --base HEAD, step rollout same. The harness is built in DIR (default ${TMPDIR:-/tmp}/cdmp_ab;
# outside the repository, whose workspace would claim it) and kept for the next call.
# Also note: two crates' code lands at different addresses, which moves a loop's timing by a few
# per cent; compare a change against the same base, and the CDMP/DMP ratio within one crate.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
base=HEAD
dir="${TMPDIR:-/tmp}/cdmp_ab"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --base) base="$2"; shift 2 ;;
    --dir) dir="$2"; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) break ;;
  esac
done
rev="$(git -C "$repo" rev-parse --verify "$base^{commit}")" || {
  echo "ab_speed.sh: --base $base is not a commit of $repo" >&2; exit 2; }
mkdir -p "$dir/base"
# the base crate, renamed; its workspace-inherited keys made concrete
if [[ "$(cat "$dir/base/REV" 2>/dev/null)" != "$rev" ]]; then
  rm -rf "$dir/base/cdmp"
  git -C "$repo" archive "$rev" cdmp | tar -x -C "$dir/base"
  sed -i -e 's/^name = "cdmp"$/name = "cdmp_base"/' -e 's/^edition.workspace = true$/edition = "2021"/' \
    -e '/^license.workspace = true$/d' -e '/^rust-version.workspace = true$/d' "$dir/base/cdmp/Cargo.toml"
  echo "$rev" > "$dir/base/REV"
fi
# the work tree's launch_scripts/ab (a workspace member, where it compares cdmp with itself) built
# with a manifest of its own: the same sources, the base crate as `cdmp_base`, the `base` feature on
mkdir -p "$dir/harness"
{
  cat <<TOML
[package]
name = "cdmp_ab"
version = "0.1.0"
edition = "2021"
publish = false

[lib]
path = "$here/ab/src/lib.rs"

[features]
base = []

[dependencies]
cdmp = { path = "$repo/cdmp" }
cdmp_base = { path = "$dir/base/cdmp" }

[profile.release]
codegen-units = 4

[workspace]
TOML
  for src in "$here"/ab/src/bin/*.rs; do
    printf '\n[[bin]]\nname = "%s"\npath = "%s"\n' "$(basename "$src" .rs)" "$src"
  done
} > "$dir/harness/Cargo.toml"
cp "$repo/Cargo.lock" "$dir/harness/Cargo.lock" 2>/dev/null || true
echo "ab_speed.sh: work tree of $repo against $base ($rev)" >&2
CARGO_TARGET_DIR="$dir/harness/target" cargo build --release --quiet --manifest-path "$dir/harness/Cargo.toml" --features base --bins
[[ $# -gt 0 ]] || set -- step rollout same
status=0
while [[ $# -gt 0 ]]; do
  what="$1"; shift
  args=()
  while [[ $# -gt 0 && "$1" =~ ^[0-9]+$ ]]; do args+=("$1"); shift; done
  case "$what" in
    step|rollout|fresh|same) "$dir/harness/target/release/$what" "${args[@]}" || status=$? ;;
    *) echo "ab_speed.sh: unknown benchmark '$what' (step, rollout, fresh, same)" >&2; exit 2 ;;
  esac
done
exit "$status"
