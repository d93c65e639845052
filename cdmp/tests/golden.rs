//! Today's outputs stay today's: rollouts of a DMP, a CDMP and a CDMP with active velocity and
//! acceleration limits (7 DoF, 50 basis functions, 2000 steps), and the first step of the online
//! integrator, compared with a fixture written before the speed work (phase
//! tables). `CDMP_WRITE_GOLDEN=1 cargo test --release -p cdmp --test golden` rewrites it.

mod common;

use cdmp::{DmpConfig, KinematicLimits, Limits, NoCoupling, Primitive, RolloutOptions};

/// Every 41st value (all DoFs and phases are hit; the fixture stays small).
fn decimate(v: Vec<f64>) -> Vec<f64> {
    v.into_iter().step_by(41).collect()
}

fn outputs() -> Vec<(String, Vec<f64>)> {
    let d = common::demo::hump(7);
    let cfg = DmpConfig::with_basis(50);
    let lim = Limits::new(vec![-1.0; 7], vec![1.5; 7]).unwrap();
    let dmp = Primitive::imitate(&cfg, &d, None).unwrap();
    let cdmp = Primitive::imitate(&cfg, &d, Some(lim)).unwrap();
    let kin = KinematicLimits::new(vec![0.2; 7], vec![2.0; 7]).unwrap();
    let cdmp_kin = cdmp.clone().with_kinematic_limits(Some(kin)).unwrap();
    let start = d.positions[0].clone();
    // a goal the demonstration did not have, so that the forcing scaling acts
    let goal: Vec<f64> = d.positions[d.len() - 1].iter().map(|g| g + 0.2).collect();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(2.0),
        tau: Some(2.0),
    };
    let mut out = Vec::new();
    for (name, p) in [("dmp", &dmp), ("cdmp", &cdmp), ("cdmp_kin", &cdmp_kin)] {
        for round in 0..2 {
            // twice: a second rollout on the same grid must give the same result
            let tr = p.rollout(&start, &goal, &opts, &mut NoCoupling).unwrap();
            let mut v = tr.positions.clone();
            v.extend_from_slice(&tr.velocities);
            v.extend_from_slice(&tr.accelerations);
            out.push((format!("{name}_{round}"), decimate(v)));
        }
        let mut it = p.integrator(&start, &goal, Some(2.0)).unwrap();
        let mut v = Vec::new();
        for _ in 0..500 {
            let o = it.step(1e-3, &mut NoCoupling);
            v.extend_from_slice(o.y);
            v.extend_from_slice(o.dy);
        }
        out.push((format!("{name}_step"), decimate(v)));
    }
    out
}

#[test]
fn outputs_match_the_fixture_within_1e_12() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/golden_rollouts.json");
    let now = outputs();
    if std::env::var("CDMP_WRITE_GOLDEN").is_ok() {
        let map: std::collections::BTreeMap<_, _> = now.into_iter().collect();
        std::fs::write(&path, serde_json::to_string(&map).unwrap()).unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path).expect("fixture");
    let golden: std::collections::BTreeMap<String, Vec<f64>> = serde_json::from_str(&text).unwrap();
    for (name, v) in now {
        let g = &golden[&name];
        assert_eq!(g.len(), v.len(), "{name}");
        let mut worst = 0.0f64;
        for (a, b) in v.iter().zip(g) {
            // positions and velocities absolute; accelerations relative to their size
            let e = (a - b).abs() / b.abs().max(1.0);
            worst = worst.max(e);
        }
        println!("{name}: worst difference {worst:.2e}");
        assert!(worst < 1e-12, "{name}: {worst:e}");
    }
}

/// The phase table gives bit for bit the activations the kernels give: a rollout (which uses the
/// table) equals stepping an integrator by hand (which evaluates the kernels), and a step with
/// another dt leaves the table without changing the result.
#[test]
fn the_phase_table_changes_nothing() {
    let d = common::demo::hump(7);
    let lim = Limits::new(vec![-1.0; 7], vec![1.5; 7]).unwrap();
    let p = Primitive::imitate(&DmpConfig::with_basis(50), &d, Some(lim)).unwrap();
    let start = d.positions[0].clone();
    let goal = d.positions[d.len() - 1].clone();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(2.0),
        tau: Some(2.0),
    };
    let by_hand = |dts: &dyn Fn(usize) -> f64, prepare: bool| -> Vec<f64> {
        let mut it = p.integrator(&start, &goal, Some(2.0)).unwrap();
        if prepare {
            it.prepare_grid(1e-3, 2000);
        }
        let mut v = Vec::new();
        for k in 0..2000 {
            let o = it.step(dts(k), &mut NoCoupling);
            v.extend_from_slice(o.y);
            v.extend_from_slice(it.last_activations());
        }
        v
    };
    let tr = p.rollout(&start, &goal, &opts, &mut NoCoupling).unwrap();
    let plain = by_hand(&|_| 1e-3, false);
    let tabled = by_hand(&|_| 1e-3, true);
    assert_eq!(plain, tabled);
    for k in 0..2000 {
        assert_eq!(
            &tr.positions[k * 7..(k + 1) * 7],
            &plain[k * 57..k * 57 + 7]
        );
    }
    // off the grid half-way: the same as never having had a table
    let odd = |k: usize| if k < 1000 { 1e-3 } else { 7e-4 };
    assert_eq!(by_hand(&odd, true), by_hand(&odd, false));
}

/// A table of other kernels is refused by an integrator: it would give wrong activations.
#[test]
fn a_table_of_other_kernels_is_refused() {
    use cdmp::dmp::{Basis, PhaseTable};
    use std::sync::Arc;
    let d = common::demo::hump(7);
    let p = Primitive::imitate(&DmpConfig::with_basis(50), &d, None).unwrap();
    let start = d.positions[0].clone();
    let goal = d.positions[d.len() - 1].clone();
    let a_s = p.config().alpha_s;
    let other = Basis::new(50, a_s, 2.0); // same size, other widths
    let mut it = p.integrator(&start, &goal, Some(2.0)).unwrap();
    assert!(!it.set_phase_table(Arc::new(PhaseTable::new(&other, a_s, 2.0, 1e-3, 10))));
    assert!(it.set_phase_table(Arc::new(PhaseTable::new(p.basis(), a_s, 2.0, 1e-3, 10))));
    let mut it = p.integrator(&start, &goal, Some(2.0)).unwrap();
    it.step(1e-3, &mut NoCoupling);
    assert!(!it.set_phase_table(Arc::new(PhaseTable::new(p.basis(), a_s, 2.0, 1e-3, 10))));
}
