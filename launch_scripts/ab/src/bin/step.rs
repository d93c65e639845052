//! `Integrator::step` of a DMP and a CDMP (criterion's set-up: 50 basis, `tau` = 1e9, one
//! integrator stepped on and on), base and work-tree crates in interleaved rounds.
//! Usage: step [ROUNDS=31] [DOFS=7] [STEPS_PER_ROUND=50000]
#[cfg(not(feature = "base"))]
use cdmp as cdmp_base; // the crate against itself: ab_speed.sh links another commit's
use cdmp_ab::{arg, demo, median, min};
use std::hint::black_box;
use std::time::Instant;

macro_rules! integrator {
    ($c:ident, $bounded:expr, $nd:expr) => {{
        use $c::{Demonstration, DmpConfig, Limits, Primitive};
        let (times, positions) = demo($nd);
        let d = Demonstration::new(times, positions);
        let lim = Limits::new(vec![-1.0; $nd], vec![1.5; $nd]).unwrap();
        let p =
            Primitive::imitate(&DmpConfig::with_basis(50), &d, $bounded.then_some(lim)).unwrap();
        p.integrator(&d.positions[0], &d.positions[d.len() - 1], Some(1e9))
            .unwrap()
    }};
}

/// ns per step of `$n` steps.
macro_rules! time {
    ($c:ident, $it:expr, $n:expr) => {{
        let t0 = Instant::now();
        let mut acc = 0.0;
        for _ in 0..$n {
            acc += black_box($it.step(black_box(1e-3), &mut $c::NoCoupling).y[0]);
        }
        black_box(acc);
        t0.elapsed().as_secs_f64() * 1e9 / $n as f64
    }};
}

fn main() {
    let (rounds, nd, n): (usize, usize, usize) = (arg(1, 31), arg(2, 7), arg(3, 50_000));
    let mut its = (
        integrator!(cdmp_base, false, nd),
        integrator!(cdmp_base, true, nd),
        integrator!(cdmp, false, nd),
        integrator!(cdmp, true, nd),
    );
    let mut t: [Vec<f64>; 4] = Default::default();
    for _ in 0..rounds {
        t[0].push(time!(cdmp_base, its.0, n));
        t[1].push(time!(cdmp_base, its.1, n));
        t[2].push(time!(cdmp, its.2, n));
        t[3].push(time!(cdmp, its.3, n));
    }
    let mn: Vec<f64> = t.iter().map(|v| min(v)).collect();
    let md: Vec<f64> = t.iter_mut().map(|v| median(v)).collect();
    println!("step, {nd} DoF, 50 basis; {rounds} interleaved rounds of {n} steps [ns per step]");
    println!("          DMP min / median   CDMP min / median   CDMP/DMP (min)");
    for (name, k) in [("base", 0), ("work tree", 2)] {
        println!(
            "{name:>9}   {:7.1} / {:7.1}    {:7.1} / {:7.1}    {:.3}",
            mn[k],
            md[k],
            mn[k + 1],
            md[k + 1],
            mn[k + 1] / mn[k]
        );
    }
}
