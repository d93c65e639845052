//! Bit-for-bit comparison of the base and work-tree crates: for each of CASES random cases (1-19
//! DoF, 5-64 basis functions, bounded or not, kinematic limits, weights scaled by up to +-150,
//! goals anywhere, dt of 1, 2 or 5 ms), three rollouts (uncoupled or a constant coupling of up to
//! +-25 rad/s^2) and one run of 400 `Integrator::step`s (dt changing and once NaN, couplings of up
//! to +-40 rad/s^2, weights written through `weights_mut`). Prints how many runs differ; exits 1
//! when any does. Usage: same [CASES=3000]
#[cfg(not(feature = "base"))]
use cdmp as cdmp_base; // the crate against itself: ab_speed.sh links another commit's
use cdmp_ab::arg;

type Run = (Vec<f64>, Vec<f64>, Vec<f64>);

macro_rules! runs {
    ($c:ident, $seed:expr) => {{
        use $c::coupling::ConstantCoupling;
        use $c::{Demonstration, DmpConfig, KinematicLimits, Limits, NoCoupling, Primitive};
        let mut seed: u64 = $seed;
        let mut r = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let nd = 1 + (r() * 19.0) as usize;
        let nb = 5 + (r() * 60.0) as usize;
        let n = 501;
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
        let cfg = DmpConfig::with_basis(nb);
        let mut p = Primitive::imitate(&cfg, &d, bounded.then_some(lim)).unwrap();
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
        let opts = $c::RolloutOptions {
            dt: [1e-3, 2e-3, 5e-3][(r() * 3.0) as usize],
            duration: Some(1.0 + r()),
            tau: Some(0.5 + r()),
        };
        let mut out: Vec<Run> = Vec::new();
        for _ in 0..3 {
            let tr = if r() < 0.5 {
                p.rollout(&start, &goal, &opts, &mut NoCoupling).unwrap()
            } else {
                let a = (0..nd).map(|_| (r() - 0.5) * 50.0).collect();
                p.rollout(&start, &goal, &opts, &mut ConstantCoupling::new(a))
                    .unwrap()
            };
            out.push((tr.positions, tr.velocities, tr.accelerations));
        }
        let mut it = p.integrator(&start, &goal, Some(0.5 + r())).unwrap();
        let mut cc = ConstantCoupling::new((0..nd).map(|_| (r() - 0.5) * 80.0).collect());
        let mut run: Run = Default::default();
        for k in 0..400 {
            let dt = match k % 97 {
                13 => f64::NAN,
                50 => 3e-3,
                _ => 1e-3,
            };
            if k % 61 == 7 {
                it.weights_mut().iter_mut().for_each(|v| *v *= 1.001);
            }
            let o = if (k / 50) % 2 == 0 {
                it.step(dt, &mut NoCoupling)
            } else {
                it.step(dt, &mut cc)
            };
            run.0.extend_from_slice(o.y);
            run.1.extend_from_slice(o.dy);
            run.2.extend_from_slice(o.ddy);
        }
        out.push(run);
        out
    }};
}

fn main() {
    let cases: u64 = arg(1, 3000);
    let same = |u: &[f64], v: &[f64]| {
        u.len() == v.len() && u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits())
    };
    let (mut bad, mut total) = (0, 0);
    for case in 1..=cases {
        let seed = case.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        for (a, b) in runs!(cdmp, seed).iter().zip(&runs!(cdmp_base, seed)) {
            total += 1;
            if !(same(&a.0, &b.0) && same(&a.1, &b.1) && same(&a.2, &b.2)) {
                bad += 1;
                if bad <= 5 {
                    println!("case {case} differs");
                }
            }
        }
    }
    println!("runs differing: {bad} of {total}");
    std::process::exit(i32::from(bad > 0));
}
