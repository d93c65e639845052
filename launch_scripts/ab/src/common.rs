#![allow(dead_code)] // each binary uses a part
//! What the A/B binaries share: the benchmark's demonstration (criterion's, `cdmp/benches/dmp.rs`)
//! and small statistics.

/// Times and positions of criterion's 7-DoF demonstration with `n_dofs` DoFs: minimum jerk plus
/// a bump, 1001 samples over 2 s.
pub fn demo(n_dofs: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = 1001;
    let times: Vec<f64> = (0..n).map(|k| 2.0 * k as f64 / (n - 1) as f64).collect();
    let positions = times
        .iter()
        .map(|&t| {
            (0..n_dofs)
                .map(|i| {
                    let u = t / 2.0;
                    let mj = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
                    0.1 * i as f64
                        + (0.3 + 0.05 * i as f64) * mj
                        + 0.1 * (std::f64::consts::PI * u).sin().powi(2)
                })
                .collect()
        })
        .collect();
    (times, positions)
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
