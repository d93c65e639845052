//! The motion a controller executes, across preemptions: random sequences of plans, each started
//! from the previous one's state at a random instant (position *and* velocity), with goal
//! changes at random steps, random weights and couplings up to 1e8 rad/s^2. Over every sample
//! of the whole sequence: `|v| <= v_max`, `|dv| <= a_max dt` between consecutive samples (across
//! splices too), positions strictly inside the limits, every value finite, and the output clamp
//! never acted (`y = d tanh(xi) + o` within 1e-12 of the half range). The same checks fail for
//! the controls: a preempting plan started at rest (the velocity step of a start without
//! velocity) and a CDMP without kinematic limits (no braking).

use cdmp::coupling::{Coupling, CouplingInput};
use cdmp::{Demonstration, DmpConfig, Integrator, KinematicLimits, Limits, Primitive};

fn uniform(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// A coupling of random sign and strength up to `gain` on every DoF, switched every 37 calls.
struct Push {
    gain: f64,
    seed: u64,
    calls: u64,
    now: Vec<f64>,
}

impl Coupling for Push {
    fn joint_acceleration(&mut self, _input: &CouplingInput<'_>, ddq: &mut [f64]) {
        if self.calls % 37 == 0 {
            let g = self.gain;
            let seed = &mut self.seed;
            self.now = (0..ddq.len())
                .map(|_| g * (2.0 * uniform(seed) - 1.0))
                .collect();
        }
        self.calls += 1;
        ddq.copy_from_slice(&self.now[..ddq.len()]);
    }
}

/// What the checks found over a sequence.
#[derive(Debug, Default)]
struct Found {
    samples: usize,
    over_velocity: usize,
    over_acceleration: usize,
    outside: usize,
    not_finite: usize,
    clamped: usize,
    start_jumps: usize,
    splices: usize,
}

/// The checks of one sample against the previous one.
struct Checker<'a> {
    lim: &'a Limits,
    kin: &'a KinematicLimits,
    dt: f64,
    prev: Option<Vec<f64>>,
    found: Found,
}

impl Checker<'_> {
    fn sample(&mut self, y: &[f64], dy: &[f64], xi: Option<&[f64]>) {
        let f = &mut self.found;
        f.samples += 1;
        for i in 0..y.len() {
            let (l, u) = (self.lim.lower()[i], self.lim.upper()[i]);
            if !(y[i].is_finite() && dy[i].is_finite()) {
                f.not_finite += 1;
            }
            if !(y[i] > l && y[i] < u) {
                f.outside += 1;
            }
            if dy[i].abs() > self.kin.v_max()[i] * (1.0 + 1e-9) {
                f.over_velocity += 1;
            }
            if let Some(prev) = &self.prev {
                if (dy[i] - prev[i]).abs() > self.kin.a_max()[i] * self.dt * (1.0 + 1e-9) {
                    f.over_acceleration += 1;
                }
            }
            if let Some(xi) = xi {
                let d = self.lim.half_range(i);
                let free = d * xi[i].tanh() + self.lim.centre(i);
                if (free - y[i]).abs() > 1e-12 * d {
                    f.clamped += 1;
                }
            }
        }
        self.prev = Some(dy.to_vec());
    }
}

/// One random sequence of `plans` plans; `with_velocity`: each plan starts with the previous
/// one's velocity (else at rest, the control); `braking`: kinematic limits on the CDMP (else
/// none, the control).
fn sequence(seed: u64, plans: usize, with_velocity: bool, braking: bool) -> Found {
    let mut seed = seed;
    let mut r = move || uniform(&mut seed);
    let nd = 1 + (r() * 7.0) as usize;
    let lower: Vec<f64> = (0..nd).map(|_| -1.0 - r()).collect();
    let upper: Vec<f64> = (0..nd).map(|_| 0.5 + r()).collect();
    let lim = Limits::new(lower.clone(), upper.clone()).unwrap();
    let kin = KinematicLimits::new(
        (0..nd).map(|_| 0.5 + 2.5 * r()).collect(),
        (0..nd).map(|_| 3.0 + 30.0 * r()).collect(),
    )
    .unwrap();
    let dt = [1e-3, 2e-3, 5e-3, 1e-2][(r() * 4.0) as usize];
    let inside = |r: &mut dyn FnMut() -> f64, i: usize| {
        lower[i] + (0.05 + 0.9 * r()) * (upper[i] - lower[i])
    };
    let n = 201;
    let times: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let amp: Vec<f64> = (0..nd).map(|_| r() - 0.5).collect();
    let positions = times
        .iter()
        .map(|&t| (0..nd).map(|i| amp[i] * (4.0 * t).sin()).collect())
        .collect();
    let d = Demonstration::new(times, positions);
    let mut prim = Primitive::imitate(&DmpConfig::with_basis(20), &d, Some(lim.clone())).unwrap();
    if braking {
        prim = prim.with_kinematic_limits(Some(kin.clone())).unwrap();
    }
    let w: Vec<f64> = prim
        .weights()
        .iter()
        .map(|w| w * (1.0 + 200.0 * (r() - 0.5)))
        .collect();
    prim.set_weights(&w).unwrap();
    let mut ck = Checker {
        lim: &lim,
        kin: &kin,
        dt,
        prev: None,
        found: Found::default(),
    };
    let mut state: (Vec<f64>, Vec<f64>) =
        ((0..nd).map(|i| inside(&mut r, i)).collect(), vec![0.0; nd]);
    let gain = [0.0, 10.0, 1e3, 1e8][(r() * 4.0) as usize];
    let mut push = Push {
        gain,
        seed: 7 + (r() * 1e6) as u64,
        calls: 0,
        now: vec![0.0; nd],
    };
    for plan in 0..plans {
        let goal: Vec<f64> = (0..nd).map(|i| inside(&mut r, i)).collect();
        let tau = 0.3 + r();
        let mut it: Integrator = prim.integrator(&state.0, &goal, Some(tau)).unwrap();
        if with_velocity {
            it.set_start_velocity(&state.1).unwrap();
        }
        if plan > 0 {
            ck.found.splices += 1;
        }
        let steps = 20 + (r() * 300.0) as usize;
        let change_at = (r() * steps as f64) as usize;
        for k in 0..steps {
            if k == change_at {
                let g: Vec<f64> = (0..nd).map(|i| inside(&mut r, i)).collect();
                it.set_goal(&g).unwrap();
            }
            let xi = it.dmp_state().0.to_vec();
            let o = it.step(dt, &mut push);
            if k == 0 && plan > 0 {
                // the preempting plan's first sample is the previous plan's state at the splice
                let jump =
                    o.dy.iter()
                        .zip(&state.1)
                        .any(|(a, b)| (a - b).abs() > 1e-9 * (1.0 + b.abs()));
                ck.found.start_jumps += usize::from(jump);
                // that state was already checked as the previous plan's last sample
                ck.prev = Some(o.dy.to_vec());
                continue;
            }
            let (y, dy) = (o.y.to_vec(), o.dy.to_vec());
            ck.sample(&y, &dy, Some(&xi));
            state = (y, dy);
        }
    }
    ck.found
}

#[test]
fn preempted_sequences_stay_inside_every_bound_with_no_velocity_step() {
    let mut total = Found::default();
    for case in 1..=600u64 {
        let f = sequence(case.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1, 6, true, true);
        assert!(
            f.over_velocity
                + f.over_acceleration
                + f.outside
                + f.not_finite
                + f.clamped
                + f.start_jumps
                == 0,
            "case {case}: {f:?}"
        );
        total.samples += f.samples;
        total.splices += f.splices;
    }
    eprintln!("{} samples, {} splices", total.samples, total.splices);
    assert!(
        total.splices >= 3000 && total.samples > 100_000,
        "{total:?}"
    );
}

#[test]
fn the_controls_fail_the_same_checks() {
    // started at rest while the arm moves: a velocity step at the splice, i.e. |dv| > a_max dt
    let (mut at_rest, mut unbraked) = (0, 0);
    for case in 1..=200u64 {
        let seed = case.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        at_rest += sequence(seed, 6, false, true).start_jumps;
        let f = sequence(seed, 6, true, false);
        unbraked += f.over_velocity + f.over_acceleration;
    }
    assert!(at_rest > 100, "a start at rest should jump: {at_rest}");
    assert!(
        unbraked > 100,
        "no braking should exceed v_max or a_max: {unbraked}"
    );
}

#[test]
fn a_start_that_cannot_brake_inside_the_limits_is_refused_with_its_numbers() {
    let lim = Limits::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
    let kin = KinematicLimits::new(vec![2.0, 2.0], vec![10.0, 10.0]).unwrap();
    let prim = Primitive::min_jerk(
        &DmpConfig::with_basis(10),
        &[0.0, 0.0],
        &[0.5, 0.5],
        1.0,
        Some(lim),
    )
    .unwrap()
    .with_kinematic_limits(Some(kin))
    .unwrap();
    // 0.95 rad, moving up at 1.5 rad/s: braking at 10 rad/s^2 needs 0.1125 rad, 0.05 are left
    let mut it = prim
        .integrator(&[0.95, 0.0], &[0.5, 0.5], Some(1.0))
        .unwrap();
    let e = it.set_start_velocity(&[1.5, 0.0]).unwrap_err().to_string();
    assert!(
        e.contains("start_velocity[0]") && e.contains("1.5") && e.contains("0.1125"),
        "{e}"
    );
    // faster than v_max
    let e = it.set_start_velocity(&[0.0, -2.5]).unwrap_err().to_string();
    assert!(
        e.contains("start_velocity[1]") && e.contains("v_max"),
        "{e}"
    );
    // moving away from the near limit is fine, and the first sample carries the velocity
    it.set_start_velocity(&[-1.5, 0.3]).unwrap();
    let o = it.step(1e-3, &mut cdmp::NoCoupling);
    assert!(
        (o.dy[0] + 1.5).abs() < 1e-12 && (o.dy[1] - 0.3).abs() < 1e-12,
        "{:?}",
        o.dy
    );
    // after the first step it is too late
    assert!(it.set_start_velocity(&[0.0, 0.0]).is_err());
}

#[test]
fn a_plain_dmp_continues_the_start_velocity_too() {
    let prim = Primitive::min_jerk(&DmpConfig::with_basis(10), &[0.0], &[1.0], 1.0, None).unwrap();
    let mut it = prim.integrator(&[0.2], &[1.0], Some(1.0)).unwrap();
    it.set_start_velocity(&[-0.7]).unwrap();
    let o = it.step(1e-3, &mut cdmp::NoCoupling);
    assert!((o.dy[0] + 0.7).abs() < 1e-12, "{:?}", o.dy);
}
