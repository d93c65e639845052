//! The demonstration generator of the golden tests and the benchmarks: a minimum-jerk rise over
//! 2 s per DoF plus a wave. Included by the tests (`mod common;`) and the benches
//! (`#[path = "../tests/common/demo.rs"] mod demo;`); the golden fixtures were written from it.
#![allow(dead_code)]

use cdmp::Demonstration;

/// `samples` samples over 2 s of `n_dofs` DoFs, DoF `i` at `u = t / 2`:
/// `0.1 i + amp (0.3 + 0.05 i) mj(u) + wave(u, i)` with the minimum-jerk profile
/// `mj(u) = 10 u^3 - 15 u^4 + 6 u^5`.
pub fn demo(
    n_dofs: usize,
    samples: usize,
    amp: f64,
    wave: impl Fn(f64, usize) -> f64,
) -> Demonstration {
    let times: Vec<f64> = (0..samples)
        .map(|k| 2.0 * k as f64 / (samples - 1) as f64)
        .collect();
    let positions = times
        .iter()
        .map(|&t| {
            (0..n_dofs)
                .map(|i| {
                    let u = t / 2.0;
                    let mj = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
                    0.1 * i as f64 + amp * (0.3 + 0.05 * i as f64) * mj + wave(u, i)
                })
                .collect()
        })
        .collect();
    Demonstration::new(times, positions)
}

/// 1001 samples with a `0.1 sin^2(pi u)` hump on every DoF (the golden rollouts, the benches).
pub fn hump(n_dofs: usize) -> Demonstration {
    demo(n_dofs, 1001, 1.0, |u, _| {
        0.1 * (std::f64::consts::PI * u).sin().powi(2)
    })
}

/// 501 samples of rise `amp` with a `0.2 sin(pi u (1 + i))` wave on DoF `i` (the bounded
/// golden rollouts).
pub fn waves(n_dofs: usize, amp: f64) -> Demonstration {
    demo(n_dofs, 501, amp, |u, i| {
        0.2 * (std::f64::consts::PI * u * (1.0 + i as f64)).sin()
    })
}
