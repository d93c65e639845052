//! Cartesian goals solved inside the limits (issue 3): the paper's three points.
#![allow(clippy::approx_constant)] // 0.318 m is the paper's cup, not 1/pi

mod common;

use cdmp::kinematics::{solve_position, IkOptions};
use nalgebra::Point3;

#[test]
fn paper_points_are_reached_inside_the_limits() {
    let cfg = common::robot_config();
    let (_model, chain) = common::icub_chain();
    let limits = cfg.active_limits(&chain).expect("limits");
    let home = cfg.active_home();
    let ee = chain.link(&cfg.robot.end_effector).expect("end effector");
    for target in [
        [0.350, 0.091, 0.853],
        [0.318, 0.113, 0.670],
        [0.312, 0.190, 0.790],
    ] {
        let sol = solve_position(
            &chain,
            &limits,
            ee,
            &Point3::origin(),
            &Point3::from(target),
            &home,
            &IkOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{target:?}: {e}"));
        assert!(
            sol.residual_m < 1e-3,
            "{target:?}: residual {}",
            sol.residual_m
        );
        // the residual is real: recompute by FK
        let frames = chain.forward(&sol.q).expect("fk");
        let p = chain.link_pose(&frames, ee).translation.vector;
        let r = (p - nalgebra::Vector3::from(target)).norm();
        assert!(r < 1e-3, "{target:?}: FK residual {r}");
        for (i, &q) in sol.q.iter().enumerate() {
            assert!(
                q > limits.lower()[i] && q < limits.upper()[i],
                "{target:?}: joint {i} = {q} not strictly inside [{}, {}]",
                limits.lower()[i],
                limits.upper()[i]
            );
        }
        eprintln!(
            "target {target:?}: residual {:.3e} m in {} iterations, q = {:?}",
            sol.residual_m, sol.iterations, sol.q
        );
    }
}

#[test]
fn unreachable_and_bad_targets_give_clear_errors() {
    let cfg = common::robot_config();
    let (_model, chain) = common::icub_chain();
    let limits = cfg.active_limits(&chain).expect("limits");
    let home = cfg.active_home();
    let ee = chain.link(&cfg.robot.end_effector).expect("end effector");
    let opts = IkOptions {
        max_starts: 2,
        max_iterations: 100,
        ..IkOptions::default()
    };
    let far = solve_position(
        &chain,
        &limits,
        ee,
        &Point3::origin(),
        &Point3::new(3.0, 0.0, 0.8),
        &home,
        &opts,
    );
    match far {
        Err(cdmp::CdmpError::Unreachable { residual_m, .. }) => assert!(residual_m > 1.0),
        other => panic!("expected Unreachable, got {other:?}"),
    }
    let nan = solve_position(
        &chain,
        &limits,
        ee,
        &Point3::origin(),
        &Point3::new(f64::NAN, 0.0, 0.8),
        &home,
        &opts,
    );
    assert!(
        matches!(nan, Err(cdmp::CdmpError::NotFinite { .. })),
        "{nan:?}"
    );
    let short = solve_position(
        &chain,
        &limits,
        ee,
        &Point3::origin(),
        &Point3::new(0.3, 0.1, 0.8),
        &home[..3],
        &opts,
    );
    assert!(
        matches!(short, Err(cdmp::CdmpError::SizeMismatch { .. })),
        "{short:?}"
    );
}
