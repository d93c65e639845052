//! Whole rollouts (7 DoF, 50 basis, 2000 steps of 1 ms) of a DMP and a CDMP, base and work-tree
//! crates in interleaved rounds. Usage: rollout [ROUNDS=41]
#[cfg(not(feature = "base"))]
use cdmp as cdmp_base; // the crate against itself: ab_speed.sh links another commit's
use cdmp_ab::{arg, demo, median, min};
use std::time::Instant;

macro_rules! primitive {
    ($c:ident, $bounded:expr) => {{
        use $c::{Demonstration, DmpConfig, Limits, Primitive};
        let (times, positions) = demo(7);
        let d = Demonstration::new(times, positions);
        let lim = Limits::new(vec![-1.0; 7], vec![1.5; 7]).unwrap();
        let p =
            Primitive::imitate(&DmpConfig::with_basis(50), &d, $bounded.then_some(lim)).unwrap();
        (p, d.positions[0].clone(), d.positions[d.len() - 1].clone())
    }};
}

/// us per rollout of 20.
macro_rules! time {
    ($c:ident, $p:expr) => {{
        let opts = $c::RolloutOptions {
            dt: 1e-3,
            duration: Some(2.0),
            tau: Some(2.0),
        };
        let t0 = Instant::now();
        for _ in 0..20 {
            let tr =
                $p.0.rollout(&$p.1, &$p.2, &opts, &mut $c::NoCoupling)
                    .unwrap();
            std::hint::black_box(tr);
        }
        t0.elapsed().as_secs_f64() * 1e6 / 20.0
    }};
}

fn main() {
    let rounds: usize = arg(1, 41);
    let p = (
        primitive!(cdmp_base, false),
        primitive!(cdmp_base, true),
        primitive!(cdmp, false),
        primitive!(cdmp, true),
    );
    let mut t: [Vec<f64>; 4] = Default::default();
    for _ in 0..rounds {
        t[0].push(time!(cdmp_base, p.0));
        t[1].push(time!(cdmp_base, p.1));
        t[2].push(time!(cdmp, p.2));
        t[3].push(time!(cdmp, p.3));
    }
    let mn: Vec<f64> = t.iter().map(|v| min(v)).collect();
    let md: Vec<f64> = t.iter_mut().map(|v| median(v)).collect();
    println!("rollout, 7 DoF, 50 basis, 2000 steps; {rounds} interleaved rounds [us]");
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
