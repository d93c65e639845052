//! PI² parameter units, per-DoF noise scales and the three ways of charging `Theta^T Theta`.

use cdmp::pi2::{NoiseMode, ParameterUnits, Pi2, Pi2Config, Rollout, RolloutCost, ThetaNorm};
use cdmp::{CdmpError, DmpConfig, Limits, Primitive, Result, RolloutOptions};

const T: f64 = 1.0;
const DT: f64 = 0.01;

fn opts() -> RolloutOptions {
    RolloutOptions {
        dt: DT,
        duration: Some(T),
        tau: Some(T),
    }
}

/// A one-DoF plain DMP from 0 to 1 with zero weights.
fn zero_policy(n_basis: usize) -> Primitive {
    let mut p =
        Primitive::min_jerk(&DmpConfig::with_basis(n_basis), &[0.0], &[1.0], T, None).unwrap();
    p.set_weights(&vec![0.0; n_basis]).unwrap();
    p
}

/// Std over `k` per-rollout noisy rollouts of the position deviation from the noise-free one at
/// the sample indices `at`.
fn spread(units: ParameterUnits, std: f64, k: usize, at: &[usize]) -> Vec<f64> {
    let cfg = Pi2Config {
        rollouts_per_update: k,
        shape_noise_std: std,
        goal_noise_std: 0.0,
        noise_mode: NoiseMode::PerRollout,
        parameter_units: units,
        learn_goal: false,
        seed: 3,
        ..Pi2Config::default()
    };
    let mut l = Pi2::new(cfg, zero_policy(10), &[0.0], &[1.0], opts()).unwrap();
    let nominal = l.current_trajectory(&mut cdmp::NoCoupling).unwrap();
    let mut dev = vec![Vec::new(); at.len()];
    let mut eval = |rs: &[Rollout]| -> Result<Vec<RolloutCost>> {
        if rs.len() > 1 {
            for r in rs {
                for (d, &i) in dev.iter_mut().zip(at) {
                    d.push(r.trajectory.positions[i] - nominal.positions[i]);
                }
            }
        }
        Ok(rs
            .iter()
            .map(|r| RolloutCost {
                per_step: vec![0.0; r.trajectory.len()],
                terminal: 0.0,
                success: false,
            })
            .collect())
    };
    l.next_iter(&mut eval).unwrap();
    dev.iter()
        .map(|d| (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt())
        .collect()
}

#[test]
fn state_units_explore_the_whole_movement_forcing_units_only_its_start() {
    let at = [25, 50, 90]; // 0.25 T, 0.5 T, 0.9 T
    let sigma = 0.1;
    let state = spread(ParameterUnits::State, sigma, 400, &at);
    // the same forcing noise as the first basis gets in state units
    let forcing = spread(ParameterUnits::Forcing, sigma * 25.0 * 6.25, 400, &at);
    println!("state units {state:?}, forcing units {forcing:?}");
    // a held weight noise of sigma in state units moves the DMP state by the order of sigma,
    // early and late alike (independent noise on overlapping neighbouring bases averages to
    // about 0.3-0.5 sigma)
    for s in &state {
        assert!(*s > sigma / 4.0 && *s < sigma, "{state:?}");
    }
    let (lo, hi) = state
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(*s), b.max(*s)));
    assert!(hi / lo < 2.0, "{state:?}");
    // the same std in forcing units dies with the phase: nothing left at 0.9 T
    assert!(forcing[2] < 0.05 * sigma, "{forcing:?}");
    assert!(state[2] > 20.0 * forcing[2]);
}

#[test]
fn parameters_are_the_weights_in_the_chosen_units() {
    let mut p = zero_policy(5);
    let cfg = DmpConfig::with_basis(5);
    let k = cfg.alpha_z * cfg.beta_z;
    let w: Vec<f64> = p.basis().centres().iter().map(|c| 0.2 * k / c).collect();
    p.set_weights(&w).unwrap();
    let state = Pi2Config {
        parameter_units: ParameterUnits::State,
        ..Pi2Config::default()
    };
    let l = Pi2::new(state, p.clone(), &[0.0], &[1.0], opts()).unwrap();
    for v in l.parameters() {
        assert!((v - 0.2).abs() < 1e-12, "{v}");
    }
    assert!((l.theta_norm_sq() - 5.0 * 0.04).abs() < 1e-12);
    let l = Pi2::new(Pi2Config::default(), p, &[0.0], &[1.0], opts()).unwrap();
    let norm: f64 = w.iter().map(|x| x * x).sum();
    assert!((l.theta_norm_sq() - norm).abs() < 1e-9 * norm);
}

fn norms_and_costs(theta_norm: ThetaNorm, control_cost: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    norms_and_costs_with(theta_norm, control_cost, 0.2)
}

fn norms_and_costs_with(
    theta_norm: ThetaNorm,
    control_cost: f64,
    shape_noise_std: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut p = zero_policy(8);
    p.set_weights(&[50.0; 8]).unwrap();
    let cfg = Pi2Config {
        rollouts_per_update: 4,
        shape_noise_std,
        goal_noise_std: 0.0,
        noise_mode: NoiseMode::PerStep,
        parameter_units: ParameterUnits::State,
        theta_norm,
        control_cost,
        learn_goal: false,
        ..Pi2Config::default()
    };
    let mut l = Pi2::new(cfg, p, &[0.0], &[1.0], opts()).unwrap();
    let mut seen = Vec::new();
    let mut eval = |rs: &[Rollout]| -> Result<Vec<RolloutCost>> {
        if rs.len() > 1 {
            seen.extend(rs.iter().map(|r| r.theta_norm_sq));
        }
        Ok(rs
            .iter()
            .map(|r| RolloutCost {
                per_step: vec![1.0; r.trajectory.len()],
                terminal: 0.0,
                success: false,
            })
            .collect())
    };
    let before = l.theta_norm_sq();
    let rep = l.next_iter(&mut eval).unwrap();
    (seen, rep.rollout_costs, vec![before])
}

#[test]
fn theta_norm_modes_and_the_control_cost() {
    let n = (T / DT).round() + 1.0;
    // noisy: differs between rollouts
    let (seen, costs, _) = norms_and_costs(ThetaNorm::Noisy, 0.0);
    assert!(seen.iter().any(|v| (v - seen[0]).abs() > 1e-9), "{seen:?}");
    assert!(costs.iter().all(|c| (c - n).abs() < 1e-9));
    // noise-free: the policy's own, equal for all rollouts
    let (seen, _, before) = norms_and_costs(ThetaNorm::NoiseFree, 0.0);
    assert!(
        seen.iter().all(|v| (v - before[0]).abs() < 1e-12),
        "{seen:?} vs {before:?}"
    );
    // omitted, charged as the control cost: the evaluator sees 0, the reported cost S_0 carries
    // 1/2 R |Theta + M eps|^2 over the steps after the first. Without noise that is exactly
    // R/2 |Theta|^2 (N - 1)
    let r = 2e-4;
    let (seen, costs, before) = norms_and_costs_with(ThetaNorm::Omitted, r, 0.0);
    assert!(seen.iter().all(|v| *v == 0.0));
    let nominal = 0.5 * r * before[0] * (n - 1.0);
    for c in &costs {
        let control = c - n;
        assert!(
            (control / nominal - 1.0).abs() < 1e-9,
            "{control} vs {nominal}"
        );
    }
    // with noise: linear in R (same seed, same noise) and different between rollouts
    let (_, costs, _) = norms_and_costs(ThetaNorm::Omitted, r);
    let (_, costs2, _) = norms_and_costs(ThetaNorm::Omitted, 2.0 * r);
    for (c, c2) in costs.iter().zip(&costs2) {
        let (control, control2) = (c - n, c2 - n);
        assert!(
            (control2 / control - 2.0).abs() < 1e-9,
            "{control2} vs 2 x {control}"
        );
    }
    assert!(
        costs.iter().any(|c| (c - costs[0]).abs() > 1e-12),
        "{costs:?}"
    );
}

#[test]
fn dof_noise_scale_is_checked_and_scales_the_noise() {
    let lim = Limits::new(vec![-1.0, -1.0], vec![2.0, 2.0]).unwrap();
    let p = Primitive::min_jerk(
        &DmpConfig::with_basis(5),
        &[0.0, 0.0],
        &[1.0, 1.0],
        T,
        Some(lim),
    )
    .unwrap();
    let bad = Pi2Config {
        dof_noise_scale: vec![1.0],
        ..Pi2Config::default()
    };
    let e = Pi2::new(bad, p.clone(), &[0.0, 0.0], &[1.0, 1.0], opts())
        .err()
        .unwrap();
    assert!(
        matches!(e, CdmpError::SizeMismatch { ref field, .. } if field == "pi2.dof_noise_scale"),
        "{e}"
    );
    let bad = Pi2Config {
        dof_noise_scale: vec![1.0, f64::NAN],
        ..Pi2Config::default()
    };
    let e = Pi2::new(bad, p.clone(), &[0.0, 0.0], &[1.0, 1.0], opts())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("pi2.dof_noise_scale[1]") && e.contains("NaN"),
        "{e}"
    );
    // DoF 1 explores 0 x as much: its trajectory never changes
    let cfg = Pi2Config {
        rollouts_per_update: 6,
        shape_noise_std: 30.0,
        goal_noise_std: 0.1,
        dof_noise_scale: vec![1.0, 1e-6],
        ..Pi2Config::default()
    };
    let mut l = Pi2::new(cfg, p, &[0.0, 0.0], &[1.0, 1.0], opts()).unwrap();
    let nominal = l.current_trajectory(&mut cdmp::NoCoupling).unwrap();
    let mut dev = [0.0f64; 2];
    let mut eval = |rs: &[Rollout]| -> Result<Vec<RolloutCost>> {
        for r in rs {
            for k in 0..r.trajectory.len() {
                for (d, v) in dev.iter_mut().enumerate() {
                    *v = v.max((r.trajectory.position(k)[d] - nominal.position(k)[d]).abs());
                }
            }
        }
        Ok(rs
            .iter()
            .map(|r| RolloutCost {
                per_step: vec![0.0; r.trajectory.len()],
                terminal: 0.0,
                success: false,
            })
            .collect())
    };
    l.next_iter(&mut eval).unwrap();
    assert!(dev[0] > 1e-2 && dev[1] < 1e-5, "{dev:?}");
}
