//! PI² on a kinematic via-point task (no simulator): the cost falls, the via point is passed
//! within 1 cm, exploration never leaves the limits, and equal seeds give equal runs.

use cdmp::pi2::{NoiseMode, Pi2, Pi2Config, Rollout, RolloutCost, ViaPointTask};
use cdmp::{DmpConfig, Limits, Primitive, Result, RolloutOptions};

fn task() -> ViaPointTask {
    ViaPointTask {
        via: vec![0.9, 0.1],
        t_via: 0.5,
        weight: 1e4,
        acc_weight: 1e-4,
        tolerance: 0.01,
    }
}

fn learner(seed: u64, mode: NoiseMode, k: usize) -> (Pi2, Limits) {
    let lim = Limits::new(vec![-0.2, -0.3], vec![1.2, 1.0]).unwrap();
    let p = Primitive::min_jerk(
        &DmpConfig::with_basis(10),
        &[0.0, 0.0],
        &[1.0, 0.5],
        1.0,
        Some(lim.clone()),
    )
    .unwrap();
    let cfg = Pi2Config {
        rollouts_per_update: k,
        // per-step noise averages out over a rollout: it needs a larger std
        shape_noise_std: if mode == NoiseMode::PerStep {
            200.0
        } else {
            100.0
        },
        goal_noise_std: 0.02,
        noise_decay: 0.98,
        noise_mode: mode,
        update_stride: 5,
        seed,
        ..Pi2Config::default()
    };
    let opts = RolloutOptions {
        dt: 2e-3,
        duration: Some(1.0),
        tau: None,
    };
    (
        Pi2::new(cfg, p, &[0.0, 0.0], &[1.0, 0.5], opts).unwrap(),
        lim,
    )
}

fn learn(seed: u64, mode: NoiseMode, k: usize, updates: usize) -> (Vec<f64>, f64, usize) {
    let (mut pi2, lim) = learner(seed, mode, k);
    let t = task();
    let mut violations = 0;
    let mut evaluator = |rs: &[Rollout]| -> Result<Vec<RolloutCost>> {
        for r in rs {
            violations += r.trajectory.limit_violations(&lim);
            assert!(r.trajectory.is_finite());
        }
        Ok(rs.iter().map(|r| t.cost(r)).collect())
    };
    let mut history = Vec::new();
    for _ in 0..updates {
        let rep = pi2.next_iter(&mut evaluator).unwrap();
        history.push(rep.eval_cost);
    }
    let tr = pi2.current_trajectory(&mut cdmp::NoCoupling).unwrap();
    let miss = t.miss(&Rollout {
        trajectory: tr,
        theta_norm_sq: 0.0,
        exploratory: false,
    });
    (history, miss, violations)
}

#[test]
fn via_point_learned_within_1cm_per_rollout_noise() {
    let (h, miss, viol) = learn(7, NoiseMode::PerRollout, 5, 100);
    assert!(
        h[h.len() - 1] < 0.05 * h[0],
        "cost {} -> {}",
        h[0],
        h[h.len() - 1]
    );
    assert!(miss < 0.01, "via point missed by {miss}");
    assert_eq!(viol, 0);
}

#[test]
fn via_point_learned_per_step_noise() {
    let (h, miss, viol) = learn(3, NoiseMode::PerStep, 10, 100);
    assert!(
        h[h.len() - 1] < 0.05 * h[0],
        "cost {} -> {}",
        h[0],
        h[h.len() - 1]
    );
    assert!(miss < 0.01, "via point missed by {miss}");
    assert_eq!(viol, 0);
}

#[test]
fn equal_seeds_equal_runs() {
    let a = learn(11, NoiseMode::PerRollout, 5, 5);
    let b = learn(11, NoiseMode::PerRollout, 5, 5);
    let c = learn(12, NoiseMode::PerRollout, 5, 5);
    assert_eq!(a.0, b.0);
    assert_ne!(a.0, c.0);
}

#[test]
fn evaluator_errors_are_reported() {
    let (mut pi2, _) = learner(1, NoiseMode::PerRollout, 5);
    let mut short = |rs: &[Rollout]| -> Result<Vec<RolloutCost>> {
        Ok(rs
            .iter()
            .map(|_| RolloutCost {
                per_step: vec![0.0; 3],
                terminal: 0.0,
                success: false,
            })
            .collect())
    };
    let e = pi2.next_iter(&mut short).unwrap_err().to_string();
    assert_eq!(e, "evaluator costs[0].per_step has length 3, expected 501");
    let mut nan = |rs: &[Rollout]| -> Result<Vec<RolloutCost>> {
        Ok(rs
            .iter()
            .map(|r| RolloutCost {
                per_step: vec![0.0; r.trajectory.len()],
                terminal: f64::NAN,
                success: false,
            })
            .collect())
    };
    let e = pi2.next_iter(&mut nan).unwrap_err().to_string();
    assert!(
        e.starts_with("evaluator costs[0].terminal[0] is not finite"),
        "{e}"
    );
    // a failed update leaves the policy untouched
    assert_eq!(pi2.updates(), 0);
}
