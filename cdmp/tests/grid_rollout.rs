//! `Primitive::rollout` computes the forcing terms of a block of steps ahead of the state (they
//! do not depend on it); its references must be those of `Integrator::step` called one step at
//! a time, bit for bit, whatever the grid: substeps, phase tables (repeated rollouts, tables of
//! another step), blocks boundaries, kinematic limits, coupling, goals outside the limits'
//! interior, zero-length rollouts.

use cdmp::coupling::{ConstantCoupling, Coupling, CouplingInput};
use cdmp::{
    Demonstration, DmpConfig, KinematicLimits, Limits, NoCoupling, Primitive, RolloutOptions,
};

fn demo(nd: usize, r: &mut impl FnMut() -> f64) -> Demonstration {
    let amp: Vec<f64> = (0..nd).map(|_| 2.0 * r() - 1.0).collect();
    let n = 301;
    let times: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let positions = times
        .iter()
        .map(|&t| {
            (0..nd)
                .map(|i| amp[i] * (2.0 * t + i as f64).sin() * t)
                .collect()
        })
        .collect();
    Demonstration::new(times, positions)
}

/// A coupling that depends on the state (so that a wrong order of evaluation shows).
struct Spring(f64);

impl Coupling for Spring {
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        for (a, (q, dq)) in ddq.iter_mut().zip(input.q.iter().zip(input.dq)) {
            *a = -self.0 * q - 0.1 * self.0 * dq + input.s;
        }
    }
}

/// The references of `step`, one at a time, as `Primitive::run_substeps` made them before.
fn stepwise<C: Coupling + ?Sized>(
    p: &Primitive,
    start: &[f64],
    goal: &[f64],
    opts: &RolloutOptions,
    substeps: usize,
    c: &mut C,
) -> Vec<Vec<f64>> {
    let mut it = p.integrator(start, goal, opts.tau).unwrap();
    let h = opts.dt / substeps as f64;
    let steps = (opts.duration.unwrap() / opts.dt).round() as usize;
    it.prepare_grid(h, steps * substeps);
    let mut out = Vec::new();
    for k in 0..=steps {
        let o = if k < steps {
            it.step(h, c)
        } else {
            it.current(c)
        };
        out.push([o.y, o.dy, o.ddy].concat());
        if k < steps {
            for _ in 1..substeps {
                it.step(h, c);
            }
        }
    }
    out
}

#[test]
fn blocked_rollouts_give_the_bits_of_single_steps() {
    let mut seed = 0x853c_49e6_748f_ea9bu64;
    let mut r = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for case in 0..120 {
        let nd = 1 + (r() * 9.0) as usize;
        let d = demo(nd, &mut r);
        let cfg = DmpConfig::with_basis(3 + (r() * 40.0) as usize);
        let bounded = case % 3 != 0;
        let lim = Limits::new(vec![-1.1; nd], vec![1.2; nd]).unwrap();
        let mut p = Primitive::imitate(&cfg, &d, bounded.then_some(lim)).unwrap();
        if bounded && r() < 0.5 {
            let kin = KinematicLimits::new(vec![0.3 + 2.0 * r(); nd], vec![1.0 + 20.0 * r(); nd]);
            p = p.with_kinematic_limits(Some(kin.unwrap())).unwrap();
        }
        let start = d.positions[0].clone();
        let goal: Vec<f64> = (0..nd).map(|_| 2.0 * r() - 1.0).collect();
        let substeps = [1, 1, 2, 3][case % 4];
        let dt = [1e-3, 2e-3, 4e-3][(r() * 3.0) as usize];
        // 0 to ~700 samples: zero-length, within one block and across several
        let duration = [0.0, dt, 0.05, 0.6, 1.4][case % 5];
        let opts = RolloutOptions {
            dt,
            duration: Some(duration),
            tau: Some(0.3 + r()),
        };
        // three rollouts: the third reads the phase table built by the second
        for rep in 0..3 {
            let (a, b) = match (case + rep) % 3 {
                0 => (
                    p.rollout_substeps(&start, &goal, &opts, substeps, &mut NoCoupling),
                    stepwise(&p, &start, &goal, &opts, substeps, &mut NoCoupling),
                ),
                1 => {
                    let acc: Vec<f64> = (0..nd).map(|_| 40.0 * (r() - 0.5)).collect();
                    (
                        p.rollout_substeps(
                            &start,
                            &goal,
                            &opts,
                            substeps,
                            &mut ConstantCoupling::new(acc.clone()),
                        ),
                        stepwise(
                            &p,
                            &start,
                            &goal,
                            &opts,
                            substeps,
                            &mut ConstantCoupling::new(acc),
                        ),
                    )
                }
                _ => (
                    p.rollout_substeps(&start, &goal, &opts, substeps, &mut Spring(30.0)),
                    stepwise(&p, &start, &goal, &opts, substeps, &mut Spring(30.0)),
                ),
            };
            let a = a.unwrap();
            assert_eq!(a.len(), b.len(), "case {case}");
            for (k, row) in b.iter().enumerate() {
                let got = [
                    a.position(k),
                    &a.velocities[k * nd..(k + 1) * nd],
                    &a.accelerations[k * nd..(k + 1) * nd],
                ]
                .concat();
                for (x, y) in got.iter().zip(row) {
                    assert_eq!(
                        x.to_bits(),
                        y.to_bits(),
                        "case {case} rep {rep} sample {k}: {x} vs {y}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_table_of_another_step_serves_only_the_first_evaluation() {
    // two rollouts on a 1 ms grid build its table; a rollout with 2 substeps of 0.5 ms (another
    // grid) must match single steps too
    let mut seed = 7u64;
    let mut r = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let d = demo(3, &mut r);
    let p = Primitive::imitate(&DmpConfig::with_basis(20), &d, None).unwrap();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(0.8),
        tau: Some(0.8),
    };
    let (s, g) = (d.positions[0].clone(), vec![0.2, -0.1, 0.4]);
    for _ in 0..2 {
        p.rollout(&s, &g, &opts, &mut NoCoupling).unwrap();
    }
    let a = p
        .rollout_substeps(&s, &g, &opts, 2, &mut NoCoupling)
        .unwrap();
    let b = stepwise(&p, &s, &g, &opts, 2, &mut NoCoupling);
    for (k, row) in b.iter().enumerate() {
        assert_eq!(a.position(k), &row[..3], "sample {k}");
    }
}
