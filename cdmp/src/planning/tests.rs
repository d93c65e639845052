//! Unit tests of the planners.

use super::*;
use crate::NoCoupling;

#[test]
fn plans_integrate_at_most_at_1ms() {
    assert_eq!(substeps(0.01), 10);
    assert_eq!(substeps(0.001), 1);
    assert_eq!(substeps(0.0005), 1);
    assert_eq!(substeps(0.0025), 3);
}

#[test]
fn min_jerk_is_bounded_and_ends_at_rest() {
    let lim = Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).expect("valid");
    let obstacles = Obstacles::new();
    let req = PlanRequest {
        start: &[0.0, 0.1],
        start_velocity: None,
        goal: &[0.999, 1.99],
        limits: &lim,
        duration_s: 2.0,
        dt_s: 0.01,
        obstacles: &obstacles,
        kinematic: None,
    };
    let p = MinJerkExogenous.plan(&req, &mut NoCoupling).expect("plans");
    assert_eq!(p.times.len(), 201);
    assert_eq!(*p.times.last().expect("non-empty"), 2.0);
    let last = p.positions.len() - 2;
    assert!((p.positions[last] - 0.999).abs() < 1e-9);
    assert!((p.positions[last + 1] - 1.99).abs() < 1e-9);
    assert!(p.velocities[last].abs() < 1e-12 && p.accelerations[last].abs() < 1e-9);
    for (k, q) in p.positions.iter().enumerate() {
        assert!(lim.contains(k % 2, *q), "sample {k}: {q}");
    }
}

#[test]
fn cdmp_planner_reaches_the_goal_inside_the_limits() {
    let lim = Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).expect("valid");
    let obstacles = Obstacles::new();
    let req = PlanRequest {
        start: &[0.0, 0.1],
        start_velocity: None,
        goal: &[0.99, 1.99],
        limits: &lim,
        duration_s: 2.0,
        dt_s: 0.01,
        obstacles: &obstacles,
        kinematic: None,
    };
    let p = CdmpPlanner::new(20)
        .plan(&req, &mut NoCoupling)
        .expect("plans");
    assert_eq!(p.times.len(), 201);
    let last = p.positions.len() - 2;
    assert!(
        (p.positions[last] - 0.99).abs() < 1e-3,
        "{}",
        p.positions[last]
    );
    assert!((p.positions[last + 1] - 1.99).abs() < 1e-3);
    assert!(p.velocities[last].abs() < 1e-2, "{}", p.velocities[last]);
    for (k, q) in p.positions.iter().enumerate() {
        assert!(lim.contains(k % 2, *q), "sample {k}: {q}");
    }
}

#[test]
fn cached_planner_matches_the_exogenous_min_jerk() {
    let lim = Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).expect("valid");
    let obstacles = Obstacles::new();
    let mut cached = CdmpCachedPlanner::new(20);
    for (start, goal) in [([0.0, 0.1], [0.99, 1.99]), ([0.5, 1.5], [-0.9, 0.2])] {
        let req = PlanRequest {
            start: &start,
            start_velocity: None,
            goal: &goal,
            limits: &lim,
            duration_s: 2.0,
            dt_s: 0.01,
            obstacles: &obstacles,
            kinematic: None,
        };
        let a = cached.plan(&req, &mut NoCoupling).expect("plans");
        let b = MinJerkExogenous.plan(&req, &mut NoCoupling).expect("plans");
        let err = a
            .positions
            .iter()
            .zip(&b.positions)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-2, "{err}"); // the DMP reproduces the demonstration to ~1e-3 of its amplitude
        assert!(a
            .positions
            .iter()
            .enumerate()
            .all(|(k, q)| lim.contains(k % 2, *q)));
    }
}

#[test]
fn sample_times_end_exactly() {
    let t = sample_times(2.0, 0.001);
    assert_eq!(t.len(), 2001);
    assert_eq!(t[2000], 2.0);
    assert!(t.windows(2).all(|w| w[1] > w[0]));
}
