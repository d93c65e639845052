//! Behaviour of the DMP/CDMP core against independent references and its error messages.

use cdmp::{
    BoundaryPolicy, CdmpError, Demonstration, DmpConfig, ForcingScaling, Limits, NoCoupling,
    Primitive, Regression, RolloutOptions, Space,
};

fn demo_1d() -> Demonstration {
    // 0 -> 1 rad with a hump, non-uniform sample times
    let n = 400;
    let times: Vec<f64> = (0..n)
        .map(|k| {
            let u = k as f64 / (n - 1) as f64;
            1.5 * (u + 0.05 * (6.0 * u).sin() / 6.0)
        })
        .collect();
    let pos = times
        .iter()
        .map(|&t| {
            let u = t / 1.5;
            vec![
                (10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5))
                    + 0.3 * (std::f64::consts::PI * u).sin().powi(2),
            ]
        })
        .collect();
    Demonstration::new(times, pos)
}

#[test]
fn zero_forcing_matches_critically_damped_solution() {
    // with w = 0: tau^2 ddy = a_z (b_z (g - y) - tau dy), b_z = a_z/4 =>
    // y(t) = g + (y0 - g)(1 + w t) exp(-w t), w = a_z / (2 tau)
    let cfg = DmpConfig::default();
    let mut p = Primitive::min_jerk(&cfg, &[0.3], &[1.2], 2.0, None).unwrap();
    let zeros = vec![0.0; p.n_basis()];
    p.set_weights(&zeros).unwrap();
    let opts = RolloutOptions {
        dt: 1e-5,
        duration: Some(2.0),
        tau: None,
    };
    let tr = p.rollout(&[0.3], &[1.2], &opts, &mut NoCoupling).unwrap();
    let w = cfg.alpha_z / (2.0 * 2.0);
    let mut max_err: f64 = 0.0;
    for (k, &t) in tr.times.iter().enumerate() {
        let exact = 1.2 + (0.3 - 1.2) * (1.0 + w * t) * (-w * t).exp();
        max_err = max_err.max((tr.positions[k] - exact).abs());
    }
    assert!(max_err < 1e-4, "max error {max_err}");
}

#[test]
fn imitation_reproduces_demonstration_dmp_and_cdmp() {
    let demo = demo_1d();
    let lim = Limits::new(vec![-0.5], vec![1.6]).unwrap();
    for limits in [None, Some(lim)] {
        for reg in [Regression::default(), Regression::Lwr] {
            let cfg = DmpConfig {
                regression: reg,
                ..DmpConfig::with_basis(40)
            };
            let p = Primitive::imitate(&cfg, &demo, limits.clone()).unwrap();
            let tr = p
                .rollout(
                    &[0.0],
                    p.goal(),
                    &RolloutOptions {
                        dt: 5e-4,
                        ..Default::default()
                    },
                    &mut NoCoupling,
                )
                .unwrap();
            let rmse = (demo
                .times
                .iter()
                .zip(&demo.positions)
                .map(|(&t, y)| (tr.interpolate(0, t) - y[0]).powi(2))
                .sum::<f64>()
                / demo.len() as f64)
                .sqrt();
            let tol = match (reg, limits.is_some()) {
                (Regression::Lwr, _) => 3e-2,
                (_, false) => 2e-3,
                (_, true) => 1.5e-2,
            };
            assert!(rmse < tol, "{:?} {reg:?}: rmse {rmse}", limits.is_some());
        }
    }
}

#[test]
fn step_and_rollout_agree() {
    let p = Primitive::imitate(&DmpConfig::with_basis(20), &demo_1d(), None).unwrap();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(1.0),
        tau: None,
    };
    let tr = p.rollout(&[0.0], &[1.0], &opts, &mut NoCoupling).unwrap();
    let mut it = p.integrator(&[0.0], &[1.0], None).unwrap();
    for k in 0..tr.len() - 1 {
        let out = it.step(1e-3, &mut NoCoupling);
        assert_eq!(out.y[0], tr.positions[k]);
        assert_eq!(out.ddy[0], tr.accelerations[k]);
        assert!((out.t - tr.times[k]).abs() < 1e-12);
    }
}

#[test]
fn temporal_scaling_stretches_time() {
    let p = Primitive::imitate(&DmpConfig::with_basis(30), &demo_1d(), None).unwrap();
    let a = p
        .rollout(
            &[0.0],
            &[1.0],
            &RolloutOptions {
                dt: 1e-3,
                duration: None,
                tau: Some(1.0),
            },
            &mut NoCoupling,
        )
        .unwrap();
    let b = p
        .rollout(
            &[0.0],
            &[1.0],
            &RolloutOptions {
                dt: 2e-3,
                duration: None,
                tau: Some(2.0),
            },
            &mut NoCoupling,
        )
        .unwrap();
    assert_eq!(a.len(), b.len());
    for k in 0..a.len() {
        assert!((a.positions[k] - b.positions[k]).abs() < 1e-12);
        assert!((a.velocities[k] - 2.0 * b.velocities[k]).abs() < 1e-9);
    }
}

#[test]
fn goal_change_while_moving_is_smooth() {
    let p = Primitive::imitate(&DmpConfig::with_basis(30), &demo_1d(), None).unwrap();
    let mut it = p.integrator(&[0.0], &[1.0], None).unwrap();
    let mut prev_acc: Option<f64> = None;
    let mut max_jump: f64 = 0.0;
    for k in 0..3000 {
        if k == 500 {
            it.set_goal(&[0.4]).unwrap();
        }
        let out = it.step(1e-3, &mut NoCoupling);
        if let Some(a) = prev_acc {
            max_jump = max_jump.max((out.ddy[0] - a).abs());
        }
        prev_acc = Some(out.ddy[0]);
    }
    let last = it.current(&mut NoCoupling).y[0];
    assert!((last - 0.4).abs() < 1e-3, "converged to {last}");
    // the goal system (Eq. 14) keeps the acceleration continuous at the switch
    assert!(max_jump < 0.5, "acceleration jumped by {max_jump}");
}

#[test]
fn start_equal_goal_is_handled() {
    // a demonstration that returns to its start: (g - y0) scaling would divide by zero
    let n = 300;
    let times: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let pos: Vec<Vec<f64>> = times
        .iter()
        .map(|&t| {
            vec![
                0.2 + 0.5 * (std::f64::consts::PI * t).sin().powi(2),
                0.1 + t,
            ]
        })
        .collect();
    let demo = Demonstration::new(times, pos);
    let p = Primitive::imitate(&DmpConfig::with_basis(30), &demo, None).unwrap();
    assert_eq!(p.imitation_report().fixed_scaling_dofs, vec![0]);
    let tr = p
        .rollout(
            &[0.2, 0.1],
            &[0.2, 1.1],
            &RolloutOptions::default(),
            &mut NoCoupling,
        )
        .unwrap();
    assert!(tr.is_finite());
    let (_, hi) = tr.dof_range(0);
    assert!((hi - 0.7).abs() < 0.02, "the loop is reproduced, peak {hi}");
    // and a rollout asked to stay where it starts with the classic scaling is finite too
    let q = Primitive::min_jerk(&DmpConfig::default(), &[0.5], &[0.9], 1.0, None).unwrap();
    let tr = q
        .rollout(&[0.5], &[0.5], &RolloutOptions::default(), &mut NoCoupling)
        .unwrap();
    assert!(tr.positions.iter().all(|&y| (y - 0.5).abs() < 1e-12));
    // forced fixed scaling keeps the shape when the goal moves
    let cfg = DmpConfig {
        scaling: ForcingScaling::Fixed,
        ..DmpConfig::with_basis(30)
    };
    let f = Primitive::imitate(&cfg, &demo, None).unwrap();
    assert!(f.imitation_report().fixed_scaling_dofs.is_empty());
}

#[test]
fn json_round_trip() {
    let lim = Limits::new(vec![-0.5], vec![1.6]).unwrap();
    let p = Primitive::imitate(&DmpConfig::with_basis(25), &demo_1d(), Some(lim)).unwrap();
    let text = p.to_json();
    assert!(text.contains("\"format\": \"cdmp.primitive\""));
    let q = Primitive::from_json(&text).unwrap();
    assert_eq!(p, q);
    let opts = RolloutOptions::default();
    let a = p.rollout(&[0.0], &[1.0], &opts, &mut NoCoupling).unwrap();
    let b = q.rollout(&[0.0], &[1.0], &opts, &mut NoCoupling).unwrap();
    assert_eq!(a, b);
    // corrupted files are refused with the field named
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut v1 = v.clone();
    v1["tau"] = serde_json::json!(-1.0);
    let e = Primitive::from_json(&v1.to_string())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("primitive.tau = -1 is invalid: must be finite and > 0"),
        "{e}"
    );
    let mut v2 = v.clone();
    v2["space"]["limits"]["upper"][0] = serde_json::json!(-1.0);
    let e = Primitive::from_json(&v2.to_string())
        .unwrap_err()
        .to_string();
    assert!(e.contains("lower") && e.contains("upper"), "{e}");
    let mut v3 = v;
    v3["weights"].as_array_mut().unwrap().pop();
    let e = Primitive::from_json(&v3.to_string())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("primitive.weights has length 24, expected 25"),
        "{e}"
    );
}

#[test]
fn errors_name_field_dof_and_value() {
    let lim = Limits::new(vec![0.0, -1.0], vec![1.0, 1.0]).unwrap();
    let p = Primitive::min_jerk(
        &DmpConfig::default(),
        &[0.1, 0.0],
        &[0.9, 0.5],
        1.0,
        Some(lim.clone()),
    )
    .unwrap();
    let opts = RolloutOptions::default();
    let e = p
        .rollout(&[0.1, 0.0], &[0.9, 1.0], &opts, &mut NoCoupling)
        .unwrap_err();
    assert!(
        matches!(&e, CdmpError::OutsideLimits { field, dof: 1, value, .. } if field == "goal" && *value == 1.0),
        "{e}"
    );
    let e = p
        .rollout(&[0.1, f64::NAN], &[0.9, 0.5], &opts, &mut NoCoupling)
        .unwrap_err();
    assert_eq!(e.to_string(), "start[1] is not finite: NaN");
    let e = p
        .rollout(&[0.1], &[0.9, 0.5], &opts, &mut NoCoupling)
        .unwrap_err();
    assert_eq!(e.to_string(), "start has length 1, expected 2");
    let bad_dt = RolloutOptions { dt: 0.0, ..opts };
    let e = p
        .rollout(&[0.1, 0.0], &[0.9, 0.5], &bad_dt, &mut NoCoupling)
        .unwrap_err();
    assert!(e.to_string().starts_with("dt = 0 is invalid"), "{e}");
    // demonstration outside the limits: rejected, or pulled inside and reported
    let demo = Demonstration::new(
        vec![0.0, 0.5, 1.0],
        vec![vec![0.1, 0.0], vec![1.2, 0.0], vec![0.9, 0.5]],
    );
    let e = Primitive::imitate(&DmpConfig::default(), &demo, Some(lim.clone())).unwrap_err();
    assert!(
        e.to_string()
            .contains("demonstration.positions[1] of DoF 0 = 1.2"),
        "{e}"
    );
    let cfg = DmpConfig {
        boundary: BoundaryPolicy::PullInside { margin: 0.01 },
        ..DmpConfig::default()
    };
    let p = Primitive::imitate(&cfg, &demo, Some(lim)).unwrap();
    assert_eq!(
        p.imitation_report().adjusted_samples,
        vec![(1, 0, 1.2, 0.995)]
    );
    let cfg = DmpConfig {
        boundary: BoundaryPolicy::PullInside { margin: 1.5 },
        ..DmpConfig::default()
    };
    assert!(cfg
        .validate()
        .unwrap_err()
        .to_string()
        .contains("boundary_policy.margin"));
    let cfg = DmpConfig {
        alpha_z: f64::NAN,
        ..DmpConfig::default()
    };
    assert!(cfg
        .validate()
        .unwrap_err()
        .to_string()
        .starts_with("dmp.alpha_z = NaN"));
}

#[test]
fn dmp_and_cdmp_with_same_weights_agree_far_from_limits() {
    // limits far away: tanh is nearly linear around the centre, so CDMP ~ DMP
    let demo = demo_1d();
    let wide = Limits::new(vec![-200.0], vec![200.0]).unwrap();
    let c = Primitive::imitate(&DmpConfig::with_basis(30), &demo, Some(wide)).unwrap();
    let d = Primitive::imitate(&DmpConfig::with_basis(30), &demo, None).unwrap();
    let o = RolloutOptions::default();
    let a = c.rollout(&[0.0], &[1.0], &o, &mut NoCoupling).unwrap();
    let b = d.rollout(&[0.0], &[1.0], &o, &mut NoCoupling).unwrap();
    for k in 0..a.len() {
        assert!((a.positions[k] - b.positions[k]).abs() < 1e-4);
    }
    let _ = Space::Joint;
}

#[test]
fn substeps_sample_the_fine_integration() {
    let p = Primitive::imitate(&DmpConfig::with_basis(30), &demo_1d(), None).unwrap();
    let fine = p
        .rollout(
            &[0.0],
            &[1.0],
            &RolloutOptions {
                dt: 1e-3,
                duration: Some(1.5),
                tau: None,
            },
            &mut NoCoupling,
        )
        .unwrap();
    let coarse = p
        .rollout_substeps(
            &[0.0],
            &[1.0],
            &RolloutOptions {
                dt: 1e-2,
                duration: Some(1.5),
                tau: None,
            },
            10,
            &mut NoCoupling,
        )
        .unwrap();
    assert_eq!(coarse.len(), 151);
    for k in 0..coarse.len() {
        assert!((coarse.times[k] - fine.times[10 * k]).abs() < 1e-12);
        assert!(
            (coarse.positions[k] - fine.positions[10 * k]).abs() < 1e-9,
            "k={k}"
        );
        assert!(
            (coarse.accelerations[k] - fine.accelerations[10 * k]).abs() < 1e-6,
            "k={k}"
        );
    }
    assert!(p
        .rollout_substeps(
            &[0.0],
            &[1.0],
            &RolloutOptions::default(),
            0,
            &mut NoCoupling
        )
        .unwrap_err()
        .to_string()
        .starts_with("substeps = 0 is invalid"));
}
