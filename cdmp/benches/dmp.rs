//! criterion benchmarks of the core hot paths: one `step` and one whole `rollout`
//! (7 DoF, 50 basis functions per DoF, 2000 steps of 1 ms), DMP, CDMP, CDMP with velocity and
//! acceleration limits (inactive and active), and imitation.

#[path = "../tests/common/demo.rs"]
mod demo;

use cdmp::{DmpConfig, Limits, NoCoupling, Primitive, RolloutOptions};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let d = demo::hump(7);
    let cfg = DmpConfig::with_basis(50);
    let lim = Limits::new(vec![-1.0; 7], vec![1.5; 7]).unwrap();
    let dmp = Primitive::imitate(&cfg, &d, None).unwrap();
    let cdmp = Primitive::imitate(&cfg, &d, Some(lim)).unwrap();
    // the same CDMP with velocity and acceleration limits (crate::feasible): loose ones that never
    // act (the check's cost) and tight ones that act on most steps (the projection's cost)
    let kin = |v: f64, a: f64| cdmp::KinematicLimits::new(vec![v; 7], vec![a; 7]).unwrap();
    let cdmp_kin = cdmp
        .clone()
        .with_kinematic_limits(Some(kin(100.0, 1e4)))
        .unwrap();
    let cdmp_kin_tight = cdmp
        .clone()
        .with_kinematic_limits(Some(kin(0.2, 2.0)))
        .unwrap();
    let start = d.positions[0].clone();
    let goal = d.positions[d.len() - 1].clone();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(2.0),
        tau: Some(2.0),
    };
    c.bench_function("imitate_7dof_50basis_1001samples", |b| {
        b.iter(|| Primitive::imitate(&cfg, black_box(&d), None).unwrap())
    });
    for (name, p) in [
        ("dmp", &dmp),
        ("cdmp", &cdmp),
        ("cdmp_kin_inactive", &cdmp_kin),
        ("cdmp_kin_active", &cdmp_kin_tight),
    ] {
        c.bench_function(&format!("rollout_{name}_7dof_50basis_2000steps"), |b| {
            b.iter(|| {
                p.rollout(black_box(&start), black_box(&goal), &opts, &mut NoCoupling)
                    .unwrap()
            })
        });
        let mut it = p.integrator(&start, &goal, Some(1e9)).unwrap();
        c.bench_function(&format!("step_{name}_7dof_50basis"), |b| {
            b.iter(|| {
                let out = it.step(black_box(1e-3), &mut NoCoupling);
                black_box(out.y[0])
            })
        });
    }
}

/// One PI² update on the via-point task: 5 rollouts of a 7-DoF CDMP (2000 steps), costs, update,
/// and the noise-free evaluation rollout.
fn pi2_update(c: &mut Criterion) {
    use cdmp::pi2::{Pi2, Pi2Config, Rollout, RolloutCost, ViaPointTask};
    let n = 7;
    let lim = Limits::new(vec![-1.0; n], vec![1.5; n]).unwrap();
    let start = vec![0.0; n];
    let goal = vec![0.8; n];
    let p = Primitive::min_jerk(&DmpConfig::with_basis(50), &start, &goal, 2.0, Some(lim)).unwrap();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(2.0),
        tau: None,
    };
    let task = ViaPointTask {
        via: vec![0.6; n],
        t_via: 1.0,
        weight: 1e4,
        acc_weight: 1e-4,
        tolerance: 0.01,
    };
    let mut pi2 = Pi2::new(Pi2Config::default(), p, &start, &goal, opts).unwrap();
    let mut ev = |rs: &[Rollout]| -> cdmp::Result<Vec<RolloutCost>> {
        Ok(rs.iter().map(|r| task.cost(r)).collect())
    };
    c.bench_function("pi2_update_7dof_50basis_2000steps_5rollouts", |b| {
        b.iter(|| pi2.next_iter(&mut ev).unwrap())
    });
}

criterion_group!(benches_group, benches, pi2_update);
criterion_main!(benches_group);
