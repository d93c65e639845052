//! The first rollout of a freshly imitated primitive (what `bench_vs_python.sh`'s
//! `ratio_vs_movement_primitives` times: every step's basis window computed) against the same
//! primitive rolled out again on its grid (the basis read from its phase table), DMP and CDMP,
//! base and work-tree crates in interleaved rounds (7 DoF, 50 basis, 2000 steps of 1 ms).
//! Usage: fresh [ROUNDS=101]
#[cfg(not(feature = "base"))]
use cdmp as cdmp_base; // the crate against itself: ab_speed.sh links another commit's
use cdmp_ab::{arg, demo, median, min};
use std::time::Instant;

/// A new primitive of crate `$c` (bounded or not), its start and goal, and the grid's options.
macro_rules! setup {
    ($c:ident, $bounded:expr) => {{
        use $c::{Demonstration, DmpConfig, Limits, Primitive, RolloutOptions};
        let (times, positions) = demo(7);
        let d = Demonstration::new(times, positions);
        let lim = Limits::new(vec![-1.0; 7], vec![1.5; 7]).unwrap();
        let p =
            Primitive::imitate(&DmpConfig::with_basis(50), &d, $bounded.then_some(lim)).unwrap();
        let opts = RolloutOptions {
            dt: 1e-3,
            duration: Some(2.0),
            tau: Some(2.0),
        };
        (
            p,
            d.positions[0].clone(),
            d.positions[d.len() - 1].clone(),
            opts,
        )
    }};
}

/// A primitive whose phase table for the grid of [`setup`] is built (two rollouts on it).
macro_rules! warm {
    ($c:ident, $bounded:expr) => {{
        let (p, s, g, opts) = setup!($c, $bounded);
        for _ in 0..2 {
            p.rollout(&s, &g, &opts, &mut $c::NoCoupling).unwrap();
        }
        p
    }};
}

/// (us of the first rollout of a new primitive, us of a rollout of `$warm` on its table).
macro_rules! time {
    ($c:ident, $bounded:expr, $warm:expr) => {{
        let (fresh, s, g, opts) = setup!($c, $bounded);
        let t0 = Instant::now();
        let tr = fresh.rollout(&s, &g, &opts, &mut $c::NoCoupling).unwrap();
        let t_fresh = t0.elapsed().as_secs_f64() * 1e6;
        drop(tr);
        let t0 = Instant::now();
        let tr = $warm.rollout(&s, &g, &opts, &mut $c::NoCoupling).unwrap();
        let t_table = t0.elapsed().as_secs_f64() * 1e6;
        drop(tr);
        (t_fresh, t_table)
    }};
}

fn main() {
    let rounds: usize = arg(1, 101);
    let warm = (
        warm!(cdmp_base, false),
        warm!(cdmp_base, true),
        warm!(cdmp, false),
        warm!(cdmp, true),
    );
    // per crate and kind: fresh, table
    let mut t: [[Vec<f64>; 2]; 4] = Default::default();
    let mut put = |k: usize, (f, tb): (f64, f64)| {
        t[k][0].push(f);
        t[k][1].push(tb);
    };
    for _ in 0..rounds {
        put(0, time!(cdmp_base, false, warm.0));
        put(1, time!(cdmp_base, true, warm.1));
        put(2, time!(cdmp, false, warm.2));
        put(3, time!(cdmp, true, warm.3));
    }
    println!("fresh primitive's first rollout vs a rollout on its phase table, 7 DoF, 50 basis, 2000 steps;");
    println!("{rounds} interleaved rounds [us], min / median");
    println!("                       fresh             table       fresh/table (min)");
    for (name, k) in [
        ("base DMP", 0),
        ("base CDMP", 1),
        ("work tree DMP", 2),
        ("work tree CDMP", 3),
    ] {
        let [f, tb] = &mut t[k];
        println!(
            "{name:>15}   {:6.1} / {:6.1}   {:6.1} / {:6.1}    {:.2}",
            min(f),
            median(f),
            min(tb),
            median(tb),
            min(f) / min(tb)
        );
    }
}
