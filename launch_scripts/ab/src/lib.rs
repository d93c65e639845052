//! What the A/B binaries of `launch_scripts/ab_speed.sh` share: the benchmarks' demonstration
//! and small statistics.
//!
//! In the workspace (where `cargo clippy --workspace` and `cargo fmt` see it) the crate is built
//! without the `base` feature, and each binary compares the work tree's `cdmp` with itself
//! (`use cdmp as cdmp_base`). `ab_speed.sh` builds the same sources outside the repository,
//! with a manifest that adds another commit's crate as `cdmp_base` and turns `base` on.

#[path = "../../../cdmp/tests/common/demo.rs"]
mod shared_demo;

/// Times and positions of the benchmarks' demonstration with `n_dofs` DoFs (the golden tests'
/// and `cdmp/benches/dmp.rs`' [`shared_demo::hump`]: minimum jerk plus a hump, 1001 samples over
/// 2 s), as plain vectors so that either crate can build its `Demonstration` from them.
pub fn demo(n_dofs: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let d = shared_demo::hump(n_dofs);
    (d.times, d.positions)
}

/// Median (sorts `v`).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Smallest value.
pub fn min(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

/// The n-th command-line argument parsed, or `default`.
pub fn arg<T: std::str::FromStr>(n: usize, default: T) -> T {
    std::env::args()
        .nth(n)
        .map(|s| s.parse().ok().expect("a number"))
        .unwrap_or(default)
}
