//! The random cases of the guarantee tests: limits, starts and goals anywhere inside (also within
//! 1e-9 of a limit), weights up to |w| = 1e4, goal noise in exogenous space, and coupling
//! accelerations up to 1e8 of either sign, constant or switching.
#![allow(dead_code)]

use cdmp::Limits;
use rand::rngs::StdRng;
use rand::Rng;

/// One random case.
pub struct Case {
    pub limits: Limits,
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
    pub weights: Vec<f64>,
    pub goal_noise: Vec<f64>,
    pub coupling: Vec<f64>,
    pub switching: bool,
    pub n_basis: usize,
    pub tau: f64,
}

pub fn inside(rng: &mut StdRng, lo: f64, hi: f64) -> f64 {
    match rng.random_range(0..6) {
        0 => lo + (hi - lo) * 1e-9,
        1 => hi - (hi - lo) * 1e-9,
        _ => lo + (hi - lo) * rng.random_range(0.001..0.999),
    }
}

pub fn random_case(rng: &mut StdRng) -> Case {
    let n = rng.random_range(1..=7);
    let n_basis = rng.random_range(1..=50);
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    for _ in 0..n {
        let lo = rng.random_range(-3.0..2.0);
        let width = 10f64.powf(rng.random_range(-3.0..1.0));
        lower.push(lo);
        upper.push(lo + width);
    }
    let limits = Limits::new(lower.clone(), upper.clone()).unwrap();
    let start = (0..n).map(|i| inside(rng, lower[i], upper[i])).collect();
    let goal = (0..n).map(|i| inside(rng, lower[i], upper[i])).collect();
    let wmax = 10f64.powf(rng.random_range(0.0..4.0));
    let weights = (0..n * n_basis)
        .map(|_| rng.random_range(-1.0..1.0) * wmax)
        .collect();
    let goal_noise = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
    let cmax = if rng.random_bool(0.2) {
        0.0
    } else {
        10f64.powf(rng.random_range(0.0..8.0))
    };
    let coupling = (0..n).map(|_| rng.random_range(-1.0..1.0) * cmax).collect();
    Case {
        limits,
        start,
        goal,
        weights,
        goal_noise,
        coupling,
        switching: rng.random_bool(0.5),
        n_basis,
        tau: rng.random_range(0.2..3.0),
    }
}
