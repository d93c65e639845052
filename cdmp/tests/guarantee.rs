//! The bound is a guarantee: seeded randomised tests that try to break it.
//!
//! Random limits, weights up to |w| = 1e4, goals and starts anywhere inside the limits (also
//! within 1e-9 of a limit), exploration-like noise on weights and goal (in exogenous space, as PI²
//! adds it), and coupling accelerations up to 1e8 of either sign, constant or switching. Every
//! CDMP position must lie in [lower, upper] and every output must be finite. The same cases run
//! through a plain DMP with the same weights must leave the limits often, or the test proves
//! nothing.

use cdmp::coupling::CouplingInput;
use cdmp::{DmpConfig, Limits, Primitive, RolloutOptions, Space};
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

mod cases;

use cases::{random_case, Case};

/// Runs the case as CDMP (`bounded = true`) or as plain DMP with the same weights; returns the
/// trajectory's limit violations and whether all outputs were finite.
fn run(case: &Case, bounded: bool) -> (usize, bool, usize) {
    let n = case.start.len();
    let cfg = DmpConfig::with_basis(case.n_basis);
    let base = Primitive::min_jerk(
        &cfg,
        &case.start,
        &case.goal,
        case.tau,
        Some(case.limits.clone()),
    )
    .unwrap();
    let mut p = if bounded {
        base
    } else {
        base.with_space(Space::Joint).unwrap()
    };
    p.set_weights(&case.weights).unwrap();
    let mut it = p.integrator(&case.start, &case.goal, None).unwrap();
    // exploration noise on the goal in DMP space
    let (_, _, g) = it.dmp_state();
    let g_noisy: Vec<f64> = g.iter().zip(&case.goal_noise).map(|(g, e)| g + e).collect();
    it.set_goal_dmp_space(&g_noisy).unwrap();
    let c = case.coupling.clone();
    let switching = case.switching;
    let mut coupling = move |inp: &CouplingInput<'_>, ddq: &mut [f64]| {
        for i in 0..ddq.len() {
            let sign = if switching && (inp.t * 7.0).sin() < 0.0 {
                -1.0
            } else {
                1.0
            };
            ddq[i] = sign * c[i];
        }
    };
    let opts = RolloutOptions {
        dt: 2e-3,
        duration: Some(1.3 * case.tau),
        tau: None,
    };
    let tr = Primitive::run(it, &opts, case.tau, &mut coupling).unwrap();
    assert_eq!(tr.n_dofs, n);
    (tr.limit_violations(&case.limits), tr.is_finite(), tr.len())
}

#[test]
fn cdmp_never_leaves_limits_while_dmp_does() {
    let mut rng = StdRng::seed_from_u64(0xCD3F_2019);
    let cases = 4000;
    let mut dmp_violating = 0;
    for k in 0..cases {
        let case = random_case(&mut rng);
        let (viol, finite, len) = run(&case, true);
        assert!(finite, "case {k}: non-finite CDMP output");
        assert_eq!(
            viol, 0,
            "case {k}: CDMP left the limits in {viol}/{len} samples"
        );
        let (dviol, _, _) = run(&case, false);
        if dviol > 0 {
            dmp_violating += 1;
        }
    }
    // the generator is hard enough to matter: the plain DMP fails on most cases
    assert!(
        dmp_violating * 2 > cases,
        "only {dmp_violating}/{cases} cases broke the plain DMP"
    );
    println!("plain DMP left the limits in {dmp_violating}/{cases} cases; CDMP in 0");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, failure_persistence: None, ..ProptestConfig::default() })]

    /// Per-sample guarantee with shrinking: any seed of the generator.
    #[test]
    fn cdmp_bounded_for_any_seed(seed in any::<u64>()) {
        let mut rng = StdRng::seed_from_u64(seed);
        let case = random_case(&mut rng);
        let (viol, finite, _) = run(&case, true);
        prop_assert!(finite);
        prop_assert_eq!(viol, 0);
    }

    /// Per-step noise on the weights between steps (the paper's Eq. 32 form) cannot break it.
    #[test]
    fn per_step_weight_noise_bounded(seed in any::<u64>(), sigma in 0.0f64..1e5) {
        let mut rng = StdRng::seed_from_u64(seed);
        let case = random_case(&mut rng);
        let cfg = DmpConfig::with_basis(case.n_basis);
        let p = Primitive::min_jerk(&cfg, &case.start, &case.goal, case.tau, Some(case.limits.clone())).unwrap();
        let mut it = p.integrator(&case.start, &case.goal, None).unwrap();
        let mut c = cdmp::coupling::ConstantCoupling::new(case.coupling.clone());
        for _ in 0..400 {
            for w in it.weights_mut() {
                *w = rng.random_range(-1.0..1.0) * sigma;
            }
            let out = it.step(0.005, &mut c);
            for i in 0..out.y.len() {
                prop_assert!(case.limits.contains(i, out.y[i]), "y={} dof {}", out.y[i], i);
                prop_assert!(out.dy[i].is_finite() && out.ddy[i].is_finite());
            }
        }
    }
}

#[test]
fn non_finite_coupling_is_ignored() {
    let lim = Limits::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
    let p = Primitive::min_jerk(
        &DmpConfig::default(),
        &[0.0, 0.0],
        &[0.5, -0.5],
        1.0,
        Some(lim.clone()),
    )
    .unwrap();
    let mut bad = |_: &CouplingInput<'_>, ddq: &mut [f64]| {
        ddq[0] = f64::NAN;
        ddq[1] = f64::INFINITY;
    };
    for space in [p.space().clone(), Space::Joint] {
        let q = p.with_space(space).unwrap();
        let tr = q
            .rollout(
                &[0.0, 0.0],
                &[0.5, -0.5],
                &RolloutOptions::default(),
                &mut bad,
            )
            .unwrap();
        assert!(tr.is_finite());
        assert_eq!(tr.limit_violations(&lim), 0);
    }
}

/// Goals and starts exactly on a limit, or one ulp outside, are refused (compared with the
/// limits themselves, not through the rounded `(y - o) / d`); one ulp inside is accepted.
#[test]
fn goals_on_or_just_outside_a_limit_are_refused() {
    let mut rng = StdRng::seed_from_u64(14);
    let cfg = DmpConfig::with_basis(5);
    let mut checked = 0;
    for _ in 0..3000 {
        let lo = rng.random_range(-3.0..3.0) * 10f64.powi(rng.random_range(-3..3));
        let hi = lo + 10f64.powf(rng.random_range(-6.0..1.0));
        let lim = Limits::new(vec![lo], vec![hi]).unwrap();
        let start = 0.5 * (lo + hi);
        for bad in [lo, hi, lo.next_down(), hi.next_up()] {
            let r = Primitive::min_jerk(&cfg, &[start], &[bad], 1.0, Some(lim.clone()));
            assert!(
                r.is_err(),
                "goal {bad:e} on/outside [{lo:e}, {hi:e}] accepted"
            );
            let r = Primitive::min_jerk(&cfg, &[bad], &[start], 1.0, Some(lim.clone()));
            assert!(
                r.is_err(),
                "start {bad:e} on/outside [{lo:e}, {hi:e}] accepted"
            );
            checked += 2;
        }
        let p = Primitive::min_jerk(&cfg, &[start], &[start], 1.0, Some(lim.clone())).unwrap();
        for ok in [lo.next_up(), hi.next_down()] {
            if ok > lo && ok < hi {
                assert!(
                    p.integrator(&[start], &[ok], None).is_ok(),
                    "{ok:e} inside refused"
                );
            }
        }
    }
    // the cases of the independent run
    let l = Limits::new(vec![0.1], vec![0.3]).unwrap();
    assert!(Primitive::min_jerk(&cfg, &[0.2], &[0.3], 1.0, Some(l)).is_err());
    let l = Limits::new(vec![0.30000000000000004], vec![3.3]).unwrap();
    assert!(Primitive::min_jerk(&cfg, &[1.0], &[0.3], 1.0, Some(l)).is_err());
    assert_eq!(checked, 24_000);
}

/// Every output is finite, accelerations included, for a coupling of exactly `f64::MAX` (finite,
/// so not dropped) and for the largest accepted limits; larger limits are refused up front.
#[test]
fn every_output_is_finite_under_extreme_coupling_and_limits() {
    struct Max(f64);
    impl cdmp::Coupling for Max {
        fn joint_acceleration(&mut self, _: &CouplingInput<'_>, out: &mut [f64]) {
            out.fill(self.0);
        }
    }
    let cfg = DmpConfig::with_basis(10);
    let cases = [
        (vec![-1000.0], vec![0.0], -750.0, -250.0),
        (vec![-1e-5], vec![1e6], 0.0, 5e5),
        (vec![-1e6], vec![1e6], -9e5, 9e5),
        (vec![0.0], vec![1e-9], 1e-10, 9e-10),
    ];
    for (lo, hi, s, g) in cases {
        let lim = Limits::new(lo.clone(), hi.clone()).unwrap();
        let p = Primitive::min_jerk(&cfg, &[s], &[g], 1.0, Some(lim.clone())).unwrap();
        for push in [f64::MAX, -f64::MAX, 0.0, 1e300] {
            let opts = RolloutOptions {
                dt: 1e-3,
                duration: Some(1.5),
                tau: None,
            };
            let tr = p.rollout(&[s], &[g], &opts, &mut Max(push)).unwrap();
            assert!(tr.is_finite(), "limits {lo:?}..{hi:?}, push {push:e}");
            assert_eq!(tr.limit_violations(&lim), 0);
        }
    }
    for (lo, hi) in [(-1e308, 1e308), (-1e-5, 1e308), (-2e6, 0.0)] {
        let e = Limits::new(vec![lo], vec![hi]).unwrap_err().to_string();
        assert!(e.contains("limits.") && e.contains("<= 1e6"), "{e}");
    }
}

/// What `imitate` returns loads back from its own JSON, or `imitate` fails with a reason: random
/// basis sizes, phase speeds up to 1000, both regressions.
#[test]
fn imitated_primitives_round_trip_or_fail_with_a_reason() {
    let mut rng = StdRng::seed_from_u64(9);
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..300 {
        let cfg = DmpConfig {
            n_basis: rng.random_range(1..=60),
            alpha_s: 10f64.powf(rng.random_range(-1.0..3.0)),
            regression: if rng.random_bool(0.5) {
                cdmp::Regression::Lwr
            } else {
                cdmp::Regression::default()
            },
            ..DmpConfig::default()
        };
        let bounded = rng.random_bool(0.5);
        let lim = Limits::new(vec![-1.0], vec![2.0]).unwrap();
        match Primitive::min_jerk(&cfg, &[0.0], &[1.0], 1.0, bounded.then_some(lim)) {
            Ok(p) => {
                assert!(p
                    .imitation_report()
                    .forcing_rmse
                    .iter()
                    .all(|v| v.is_finite()));
                let back = Primitive::from_json(&p.to_json())
                    .unwrap_or_else(|e| panic!("{cfg:?}: own JSON refused: {e}"));
                assert_eq!(back.weights(), p.weights());
                ok += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains("alpha_s") || e.to_string().contains("forcing"));
                refused += 1;
            }
        }
    }
    // the case of the independent run: alpha_s = 800, LWR, 5 basis functions
    let cfg = DmpConfig {
        n_basis: 5,
        alpha_s: 800.0,
        regression: cdmp::Regression::Lwr,
        ..DmpConfig::default()
    };
    let e = Primitive::min_jerk(&cfg, &[0.0], &[1.0], 1.0, None).unwrap_err();
    assert!(e.to_string().contains("dmp.alpha_s = 800"), "{e}");
    assert!(ok > 100 && refused > 10, "ok {ok}, refused {refused}");
}
