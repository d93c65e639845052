//! Velocity and acceleration bounds are a guarantee of the same rank as the position bound:
//! seeded randomised tests that try to break them (the cases of `guarantee.rs`: weights up to
//! 1e4, goals within 1e-9 of a limit, coupling up to 1e8, goal noise, plus per-step weight noise
//! and random velocity and acceleration limits), with the plain CDMP (positions only) in the same
//! cases as the control that must violate them, so that the test can fail.

mod cases;

use cases::{random_case, Case};
use cdmp::coupling::CouplingInput;
use cdmp::{DmpConfig, KinematicLimits, NoCoupling, Primitive, RolloutOptions, Trajectory};
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Relative slack of the checks (the construction keeps a margin of 1e-9).
const SLACK: f64 = 1e-8;

fn random_kin(rng: &mut StdRng, n: usize) -> KinematicLimits {
    let v = (0..n)
        .map(|_| 10f64.powf(rng.random_range(-1.5..1.0)))
        .collect();
    let a = (0..n)
        .map(|_| 10f64.powf(rng.random_range(-0.5..2.0)))
        .collect();
    KinematicLimits::new(v, a).unwrap()
}

/// Violations of the kinematic bounds along `tr` sampled every `dt`: reported velocities and
/// accelerations, and the finite differences of positions and velocities.
fn kin_violations(tr: &Trajectory, k: &KinematicLimits, dt: f64) -> usize {
    let n = tr.n_dofs;
    let mut bad = 0;
    for s in 0..tr.len() {
        for i in 0..n {
            let (vm, am) = (k.v_max()[i] * (1.0 + SLACK), k.a_max()[i] * (1.0 + SLACK));
            let (v, a) = (tr.velocities[s * n + i], tr.accelerations[s * n + i]);
            if v.abs() > vm || a.abs() > am {
                bad += 1;
            }
            if s + 1 < tr.len() {
                let dy = tr.positions[(s + 1) * n + i] - tr.positions[s * n + i];
                let dv = tr.velocities[(s + 1) * n + i] - v;
                if dy.abs() > vm * dt + 1e-12 || dv.abs() > am * dt + 1e-12 {
                    bad += 1;
                }
            }
        }
    }
    bad
}

/// Rolls the case out as a CDMP with kinematic limits `kin` (or positions only with `None`).
fn run(case: &Case, kin: Option<KinematicLimits>, dt: f64) -> Trajectory {
    let cfg = DmpConfig::with_basis(case.n_basis);
    let mut p = Primitive::min_jerk(
        &cfg,
        &case.start,
        &case.goal,
        case.tau,
        Some(case.limits.clone()),
    )
    .unwrap()
    .with_kinematic_limits(kin)
    .unwrap();
    p.set_weights(&case.weights).unwrap();
    let mut it = p.integrator(&case.start, &case.goal, None).unwrap();
    let (_, _, g) = it.dmp_state();
    let g_noisy: Vec<f64> = g.iter().zip(&case.goal_noise).map(|(g, e)| g + e).collect();
    it.set_goal_dmp_space(&g_noisy).unwrap();
    let (c, switching) = (case.coupling.clone(), case.switching);
    let mut coupling = move |inp: &CouplingInput<'_>, ddq: &mut [f64]| {
        let sign = if switching && (inp.t * 7.0).sin() < 0.0 {
            -1.0
        } else {
            1.0
        };
        for (d, c) in ddq.iter_mut().zip(&c) {
            *d = sign * c;
        }
    };
    let opts = RolloutOptions {
        dt,
        duration: Some(1.3 * case.tau),
        tau: None,
    };
    Primitive::run(it, &opts, case.tau, &mut coupling).unwrap()
}

#[test]
fn bounded_velocity_and_acceleration_while_the_plain_cdmp_exceeds_them() {
    let mut rng = StdRng::seed_from_u64(0xF3A5_1B1E);
    let cases = 3000;
    let (mut control_violating, mut limited) = (0, 0);
    for k in 0..cases {
        let case = random_case(&mut rng);
        let kin = random_kin(&mut rng, case.start.len());
        let dt = [1e-3, 2e-3, 1e-2][rng.random_range(0..3)];
        let tr = run(&case, Some(kin.clone()), dt);
        assert!(tr.is_finite(), "case {k}: non-finite output");
        assert_eq!(tr.limit_violations(&case.limits), 0, "case {k}: position");
        let v = kin_violations(&tr, &kin, dt);
        assert_eq!(v, 0, "case {k}: {v} velocity/acceleration violations");
        if tr.bound_activity.active() {
            limited += 1;
        }
        if kin_violations(&run(&case, None, dt), &kin, dt) > 0 {
            control_violating += 1;
        }
    }
    // the generator matters: the position-only CDMP breaks the kinematic bounds in most cases
    assert!(
        control_violating * 2 > cases,
        "only {control_violating}/{cases} cases broke the plain CDMP"
    );
    assert!(limited >= control_violating);
    println!(
        "plain CDMP exceeded the velocity/acceleration limits in {control_violating}/{cases} cases; bounded CDMP in 0 (limited in {limited})"
    );
}

/// With bounds that never act, the trajectory is the plain CDMP's integrated in joint space: its
/// positions advance by exactly `dt` times the next velocity (`y_{k+1} - y_k = dt v_{k+1}`, the
/// samples a controller interpolates without overshoot) where the plain CDMP's, integrated in
/// exogenous space, do not; and the two discretisations of the same dynamics converge as `dt`
/// shrinks.
#[test]
fn with_bounds_that_never_act_the_trajectory_is_the_plain_cdmp_in_joint_space() {
    let mut rng = StdRng::seed_from_u64(12);
    let dt = 2e-3;
    let mut plain_worst: f64 = 0.0;
    let (mut gaps, mut gaps_half) = (0.0, 0.0);
    for _ in 0..300 {
        let mut case = random_case(&mut rng);
        case.coupling.iter_mut().for_each(|c| *c = 0.0);
        case.weights.iter_mut().for_each(|w| *w *= 1e-3);
        case.goal_noise.iter_mut().for_each(|g| *g = 0.0);
        let n = case.start.len();
        let wide = KinematicLimits::new(vec![1e9; n], vec![1e12; n]).unwrap();
        let a = run(&case, None, dt);
        let b = run(&case, Some(wide.clone()), dt);
        assert_eq!(b.bound_activity.limited_steps, 0);
        assert_eq!(a.positions.len(), b.positions.len());
        let lim = &case.limits;
        // outside the tanh's saturation (|tanh| <= 0.999, where the integrator steps in joint
        // space; deeper in, the speed is small and the exogenous step is kept)
        let mismatch = |t: &Trajectory| -> f64 {
            let rows = t.times.len();
            let mut worst: f64 = 0.0;
            for k in 0..rows - 1 {
                for i in 0..n {
                    let u = (t.positions[(k + 1) * n + i] - lim.centre(i)) / lim.half_range(i);
                    if 1.0 - u * u <= 2.5e-3 {
                        continue;
                    }
                    let dy = t.positions[(k + 1) * n + i] - t.positions[k * n + i];
                    let e = dy - dt * t.velocities[(k + 1) * n + i];
                    worst = worst.max(e.abs() / lim.half_range(i).max(1.0));
                }
            }
            worst
        };
        assert!(mismatch(&b) <= 1e-12, "{:e}", mismatch(&b));
        plain_worst = plain_worst.max(mismatch(&a));
        // the gap between the two at dt and at dt / 2 (compared at the same instants)
        let gap = |p: &Trajectory, q: &Trajectory, every: usize| -> f64 {
            let rows = p.times.len().min(q.times.len());
            (0..rows)
                .step_by(every)
                .flat_map(|k| (0..n).map(move |i| (k, i)))
                .map(|(k, i)| (p.positions[k * n + i] - q.positions[k * n + i]).abs())
                .fold(0.0, f64::max)
        };
        let (ah, bh) = (run(&case, None, dt / 2.0), run(&case, Some(wide), dt / 2.0));
        gaps += gap(&a, &b, 1);
        gaps_half += gap(&ah, &bh, 2);
    }
    // the contrast: in exogenous space the positions run ahead of dt v' (a test that can fail)
    assert!(plain_worst > 1e-9, "{plain_worst:e}");
    // first order: half the step, about half the gap
    assert!(gaps_half < 0.8 * gaps, "{gaps_half:e} vs {gaps:e}");
    println!(
        "plain CDMP: |y' - y - dt v'| up to {plain_worst:.2e} half ranges; gap to it summed over \
         the cases {gaps:.3e} at dt, {gaps_half:.3e} at dt / 2"
    );
}

#[test]
fn a_limited_motion_is_slower_but_arrives() {
    // 0 -> 1.5 rad in 1 s wants ~2.8 rad/s; limited to 1 rad/s and 5 rad/s^2 it takes longer
    let lim = cdmp::Limits::new(vec![-2.0], vec![2.0]).unwrap();
    let kin = KinematicLimits::new(vec![1.0], vec![5.0]).unwrap();
    let p = Primitive::min_jerk(&DmpConfig::default(), &[0.0], &[1.5], 1.0, Some(lim))
        .unwrap()
        .with_kinematic_limits(Some(kin.clone()))
        .unwrap();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(4.0),
        tau: None,
    };
    let tr = p.rollout(&[0.0], &[1.5], &opts, &mut NoCoupling).unwrap();
    assert!(tr.bound_activity.active());
    assert_eq!(kin_violations(&tr, &kin, 1e-3), 0);
    let vmax = tr.velocities.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(vmax > 0.99 && vmax <= 1.0, "{vmax}");
    let last = *tr.positions.last().unwrap();
    assert!((last - 1.5).abs() < 1e-3, "{last}");
    // the plain CDMP is done by ~1.2 s; the limited one needs at least 1.5 rad / 1 rad/s
    let arrive = |tr: &Trajectory| {
        tr.positions
            .iter()
            .position(|y| (y - 1.5).abs() < 0.01)
            .unwrap() as f64
            * 1e-3
    };
    let plain = p
        .clone()
        .with_kinematic_limits(None)
        .unwrap()
        .rollout(&[0.0], &[1.5], &opts, &mut NoCoupling)
        .unwrap();
    assert!(arrive(&tr) > 1.5 && arrive(&tr) > arrive(&plain) + 0.3);
}

#[test]
fn a_position_margin_keeps_a_pushed_motion_off_the_limits() {
    let lim = cdmp::Limits::new(vec![-1.0], vec![1.0]).unwrap();
    let kin = KinematicLimits::new(vec![2.0], vec![20.0])
        .unwrap()
        .with_position_margin(0.01)
        .unwrap();
    let p = Primitive::min_jerk(&DmpConfig::default(), &[0.0], &[0.9], 1.0, Some(lim))
        .unwrap()
        .with_kinematic_limits(Some(kin.clone()))
        .unwrap();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(3.0),
        tau: None,
    };
    let mut push = cdmp::coupling::ConstantCoupling::new(vec![1e6]);
    let tr = p.rollout(&[0.0], &[0.9], &opts, &mut push).unwrap();
    let top = tr.positions.iter().fold(f64::MIN, |m, &y| m.max(y));
    assert!(top <= 0.99 + 1e-9 && top > 0.98, "{top}");
    assert_eq!(kin_violations(&tr, &kin, 1e-3), 0);
}

#[test]
fn kinematic_limits_round_trip_and_are_checked() {
    let lim = cdmp::Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).unwrap();
    let kin = KinematicLimits::new(vec![1.0, 2.0], vec![3.0, 4.0]).unwrap();
    let p = Primitive::min_jerk(
        &DmpConfig::default(),
        &[0.0, 1.0],
        &[0.5, 1.5],
        1.0,
        Some(lim),
    )
    .unwrap()
    .with_kinematic_limits(Some(kin.clone()))
    .unwrap();
    let back = Primitive::from_json(&p.to_json()).unwrap();
    assert_eq!(back.kinematic_limits(), Some(&kin));
    let short = KinematicLimits::new(vec![1.0], vec![3.0]).unwrap();
    assert!(p.clone().with_kinematic_limits(Some(short)).is_err());
    let plain = p.with_space(cdmp::Space::Joint);
    assert!(plain.is_err() || plain.unwrap().with_kinematic_limits(Some(kin)).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Per-step noise on the weights between steps (Eq. 32), any seed, any dt.
    #[test]
    fn per_step_weight_noise_keeps_the_kinematic_bounds(seed in any::<u64>(), sigma in 0.0f64..1e5,
                                                       dt in 1e-4f64..2e-2) {
        let mut rng = StdRng::seed_from_u64(seed);
        let case = random_case(&mut rng);
        let kin = random_kin(&mut rng, case.start.len());
        let cfg = DmpConfig::with_basis(case.n_basis);
        let p = Primitive::min_jerk(&cfg, &case.start, &case.goal, case.tau, Some(case.limits.clone()))
            .unwrap()
            .with_kinematic_limits(Some(kin.clone()))
            .unwrap();
        let mut it = p.integrator(&case.start, &case.goal, None).unwrap();
        let mut c = cdmp::coupling::ConstantCoupling::new(case.coupling.clone());
        let n = case.start.len();
        let mut prev: Option<(Vec<f64>, Vec<f64>)> = None;
        for _ in 0..300 {
            for w in it.weights_mut() {
                *w = rng.random_range(-1.0..1.0) * sigma;
            }
            let out = it.step(dt, &mut c);
            for i in 0..n {
                let (vm, am) = (kin.v_max()[i] * (1.0 + SLACK), kin.a_max()[i] * (1.0 + SLACK));
                prop_assert!(case.limits.contains(i, out.y[i]));
                prop_assert!(out.dy[i].abs() <= vm, "dy {} > {}", out.dy[i], vm);
                prop_assert!(out.ddy[i].abs() <= am, "ddy {} > {}", out.ddy[i], am);
                if let Some((py, pv)) = &prev {
                    prop_assert!((out.y[i] - py[i]).abs() <= vm * dt + 1e-12);
                    prop_assert!((out.dy[i] - pv[i]).abs() <= am * dt + 1e-12);
                }
            }
            prev = Some((out.y.to_vec(), out.dy.to_vec()));
        }
    }
}
