//! The scalar and the vector path of `cdmp::simd` give the same bits: random rollouts and step
//! runs (1-13 DoF, plain DMPs and CDMPs, kinematic limits, hostile weights, constant and
//! state-dependent couplings up to non-finite values, `dt` changing and once NaN), each run twice
//! in one process, once with the scalar path forced (`cdmp::simd::with_scalar`) and once at the
//! CPU's level, and compared bit for bit. On a CPU without AVX2 (or with `CDMP_FORCE_SCALAR=1`)
//! both runs take the scalar path and the test checks only that forcing it is harmless.

use cdmp::coupling::{ConstantCoupling, Coupling, CouplingInput};
use cdmp::simd::{self, Level};
use cdmp::{
    Demonstration, DmpConfig, KinematicLimits, Limits, NoCoupling, Primitive, RolloutOptions,
};

/// Positions, velocities and accelerations of one run, concatenated.
type Run = (Vec<f64>, Vec<f64>, Vec<f64>);

/// A uniform number in `[0, 1)` from xorshift64.
fn uniform(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// A coupling of the state (a wrong order of evaluation or a lane mix-up shows), which now and
/// then answers with an infinity or a NaN (the integrator must map both the same way on both
/// paths).
struct Hostile {
    gain: f64,
    calls: u64,
}

impl Coupling for Hostile {
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        self.calls += 1;
        for (i, (a, (q, dq))) in ddq.iter_mut().zip(input.q.iter().zip(input.dq)).enumerate() {
            *a = match (self.calls + i as u64) % 53 {
                5 => f64::INFINITY,
                17 => f64::NAN,
                29 => -1e300,
                _ => -self.gain * q - 0.2 * self.gain * dq + 3.0 * input.s,
            };
        }
    }
}

/// The runs of one random case: three rollouts and one run of 300 steps.
fn runs(seed: u64) -> Vec<Run> {
    let mut seed = seed;
    let mut r = move || uniform(&mut seed);
    let nd = 1 + (r() * 13.0) as usize;
    let nb = 5 + (r() * 45.0) as usize;
    let n = 301;
    let amp: Vec<f64> = (0..nd).map(|_| r() * 2.0 - 1.0).collect();
    let ph: Vec<f64> = (0..nd).map(|_| r() * 6.0).collect();
    let times: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let positions = times
        .iter()
        .map(|&t| {
            (0..nd)
                .map(|i| amp[i] * (3.0 * t + ph[i]).sin() * t)
                .collect()
        })
        .collect();
    let d = Demonstration::new(times, positions);
    let bounded = r() < 0.7;
    let lim = Limits::new(vec![-1.2; nd], vec![1.3; nd]).unwrap();
    let mut p = Primitive::imitate(&DmpConfig::with_basis(nb), &d, bounded.then_some(lim)).unwrap();
    if bounded && r() < 0.5 {
        let k = KinematicLimits::new(vec![0.5 + r() * 3.0; nd], vec![2.0 + r() * 30.0; nd]);
        p = p.with_kinematic_limits(Some(k.unwrap())).unwrap();
    }
    let wscale = if r() < 0.2 { 300.0 } else { 5.0 };
    let w: Vec<f64> = p
        .weights()
        .iter()
        .map(|w| w * (1.0 + wscale * (r() - 0.5)))
        .collect();
    p.set_weights(&w).unwrap();
    let start = d.positions[0].clone();
    let goal: Vec<f64> = (0..nd).map(|_| r() * 2.0 - 1.0).collect();
    let opts = RolloutOptions {
        dt: [1e-3, 2e-3, 5e-3][(r() * 3.0) as usize],
        duration: Some(0.5 + r()),
        tau: Some(0.5 + r()),
    };
    let mut out: Vec<Run> = Vec::new();
    for _ in 0..3 {
        let u = r();
        let tr = if u < 0.3 {
            p.rollout(&start, &goal, &opts, &mut NoCoupling).unwrap()
        } else if u < 0.65 {
            let a = (0..nd).map(|_| (r() - 0.5) * 50.0).collect();
            p.rollout(&start, &goal, &opts, &mut ConstantCoupling::new(a))
                .unwrap()
        } else {
            let mut h = Hostile {
                gain: r() * 40.0,
                calls: 0,
            };
            p.rollout(&start, &goal, &opts, &mut h).unwrap()
        };
        out.push((tr.positions, tr.velocities, tr.accelerations));
    }
    let mut it = p.integrator(&start, &goal, Some(0.5 + r())).unwrap();
    let mut cc = ConstantCoupling::new((0..nd).map(|_| (r() - 0.5) * 80.0).collect());
    let mut h = Hostile {
        gain: 25.0,
        calls: 0,
    };
    let mut run: Run = Default::default();
    for k in 0..300 {
        let dt = match k % 97 {
            13 => f64::NAN,
            50 => 3e-3,
            _ => 1e-3,
        };
        if k % 61 == 7 {
            it.weights_mut().iter_mut().for_each(|v| *v *= 1.001);
        }
        let o = match (k / 50) % 3 {
            0 => it.step(dt, &mut NoCoupling),
            1 => it.step(dt, &mut cc),
            _ => it.step(dt, &mut h),
        };
        run.0.extend_from_slice(o.y);
        run.1.extend_from_slice(o.dy);
        run.2.extend_from_slice(o.ddy);
    }
    out.push(run);
    out
}

fn same(u: &[f64], v: &[f64]) -> bool {
    u.len() == v.len() && u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits())
}

#[test]
fn the_scalar_and_the_vector_path_give_the_same_bits() {
    let level = simd::level();
    eprintln!("vector path: {}", level.name());
    let (mut bad, mut total) = (0, 0);
    for case in 1..=1500u64 {
        let seed = case.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let scalar = simd::with_scalar(|| runs(seed));
        let vector = runs(seed);
        for (k, (a, b)) in scalar.iter().zip(&vector).enumerate() {
            total += 1;
            if !(same(&a.0, &b.0) && same(&a.1, &b.1) && same(&a.2, &b.2)) {
                bad += 1;
                eprintln!("case {case}, run {k}: the paths differ");
            }
        }
    }
    assert_eq!(bad, 0, "{bad} of {total} runs differ between the paths");
}

#[test]
fn with_scalar_forces_the_scalar_path_on_this_thread_only_and_restores_it() {
    let outside = simd::level();
    let inside = simd::with_scalar(|| {
        let other = std::thread::spawn(simd::level).join().unwrap();
        (simd::level(), other)
    });
    assert_eq!(inside.0, Level::Scalar);
    assert_eq!(inside.1, outside, "another thread keeps its level");
    assert_eq!(simd::level(), outside, "restored after the closure");
    let caught = std::panic::catch_unwind(|| simd::with_scalar(|| panic!("inside")));
    assert!(caught.is_err());
    assert_eq!(simd::level(), outside, "restored after a panic");
}
