use super::*;
use crate::coupling::ConstantCoupling;
use crate::planning::Obstacles;

fn joints() -> Vec<String> {
    ["a", "b", "c", "d"].iter().map(|s| s.to_string()).collect()
}

fn limits() -> Limits {
    Limits::new(vec![-1.0, 0.0, -2.0, 0.2], vec![1.0, 2.0, 2.0, 1.8]).unwrap()
}

/// 3 s at 100 Hz of joints `d` and `b` (in that order): `d` rises to within 0.0005 of its upper
/// limit 1.8 (inside the 0.001 margin: pulled) and comes back; `b` a smooth S.
fn demo() -> JointDemonstration {
    let times: Vec<f64> = (0..=300).map(|k| k as f64 * 0.01).collect();
    let positions = times
        .iter()
        .map(|&t| {
            let u = t / 3.0;
            let d = 0.5 + (1.8 - 0.0005 - 0.5) * (std::f64::consts::PI * u).sin().powi(2);
            let b = 0.3 + 1.2 * (10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5));
            vec![d, b]
        })
        .collect();
    JointDemonstration {
        joint_names: vec!["d".into(), "b".into()],
        times,
        positions,
        ..Default::default()
    }
}

fn teaching<'a>(
    j: &'a [String],
    l: &'a Limits,
    hold: &'a [f64],
    cfg: &'a DmpConfig,
) -> Teaching<'a> {
    Teaching {
        joints: j,
        limits: l,
        hold,
        margin: 1e-3,
        dmp: cfg,
    }
}

#[test]
fn a_subset_in_any_order_is_taught_inside_the_limits() {
    let (j, l, hold) = (joints(), limits(), [0.1, 9.0, -0.5, 9.0]);
    let cfg = DmpConfig::with_basis(60);
    let t = teach(&demo(), &teaching(&j, &l, &hold, &cfg)).unwrap();
    assert_eq!(t.moved, ["b", "d"]);
    assert!(t.rmse_rad <= 0.01, "rmse {:?}", t.rmse_per_joint);
    assert!((t.duration_s - 3.0).abs() < 1e-12);
    // the samples within the margin of d's upper limit were pulled, and reported
    assert!(!t.pulled.is_empty());
    assert!(t
        .pulled
        .iter()
        .all(|p| p.joint == "d" && p.used < 1.8 && p.value > p.used));
    let p = &t.primitive;
    assert_eq!(p.n_dofs(), 4);
    // held joints: constant, zero forcing; a rollout with their goal at their start keeps them
    assert_eq!(p.start()[0], 0.1);
    assert_eq!(p.goal()[2], -0.5);
    let mut goal = p.goal().to_vec();
    goal[1] = 1.9; // a new goal for b
    goal[3] = 1.0; // and d
    let tr = p
        .rollout(
            p.start(),
            &goal,
            &RolloutOptions::default(),
            &mut NoCoupling,
        )
        .unwrap();
    assert_eq!(tr.limit_violations(&l), 0);
    let (lo, hi) = tr.dof_range(0);
    assert!(
        (lo - 0.1).abs() < 1e-12 && (hi - 0.1).abs() < 1e-12,
        "{lo} {hi}"
    );
    let end = tr.position(tr.len() - 1);
    assert!(
        (end[1] - 1.9).abs() < 0.01 && (end[3] - 1.0).abs() < 0.02,
        "{end:?}"
    );
}

#[test]
fn velocities_and_accelerations_are_used_when_given() {
    let (j, l, hold) = (joints(), limits(), [0.0, 1.0, 0.0, 1.0]);
    let cfg = DmpConfig::with_basis(30);
    let mut d = demo();
    // keep b only, far from its limits, with exact derivatives
    d.joint_names = vec!["b".into()];
    d.positions = d.times.iter().map(|t| vec![0.3 + 0.2 * t]).collect();
    d.velocities = d.times.iter().map(|_| vec![0.2]).collect();
    d.accelerations = d.times.iter().map(|_| vec![0.0]).collect();
    let t = teach(&d, &teaching(&j, &l, &hold, &cfg)).unwrap();
    assert!(t.pulled.is_empty());
    assert!(t.rmse_rad < 0.01, "{}", t.rmse_rad);
    // one sample's velocities missing: refused, naming it
    d.velocities[7].clear();
    let e = teach(&d, &teaching(&j, &l, &hold, &cfg)).unwrap_err();
    assert_eq!(e.sample, Some(7));
    assert!(
        e.to_string()
            .contains("demonstration.points[7].velocities = length 0"),
        "{e}"
    );
}

#[test]
fn bad_demonstrations_are_refused_naming_field_sample_joint_and_value() {
    let (j, l, hold) = (joints(), limits(), [0.0, 1.0, 0.0, 1.0]);
    let cfg = DmpConfig::with_basis(20);
    let t = |d: &JointDemonstration| teach(d, &teaching(&j, &l, &hold, &cfg)).unwrap_err();
    let mut d = demo();
    d.joint_names[1] = "zz".into();
    let e = t(&d).to_string();
    assert!(
        e.contains("joint_names[1] = 'zz'") && e.contains("unknown joint"),
        "{e}"
    );
    let mut d = demo();
    d.joint_names[1] = "d".into();
    let e = t(&d).to_string();
    assert!(
        e.contains("joint_names[1] = 'd'") && e.contains("duplicate"),
        "{e}"
    );
    let mut d = demo();
    d.times.truncate(2);
    d.positions.truncate(2);
    assert!(t(&d).to_string().contains("at least 3 samples"));
    let mut d = demo();
    d.times[5] = d.times[4];
    let e = t(&d);
    assert_eq!(e.sample, Some(5));
    assert!(
        e.to_string().contains("points[5].time_from_start = 0.04"),
        "{e}"
    );
    let mut d = demo();
    d.times[9] = f64::NAN;
    assert!(t(&d)
        .to_string()
        .contains("points[9].time_from_start = NaN: not finite"));
    let mut d = demo();
    d.positions[12][0] = f64::INFINITY;
    let e = t(&d);
    assert_eq!((e.sample, e.joint.as_deref()), (Some(12), Some("d")));
    assert!(
        e.to_string().contains("points[12].positions[0] (d) = inf"),
        "{e}"
    );
    let mut d = demo();
    d.positions[3].push(0.0);
    assert!(t(&d).to_string().contains("points[3].positions = length 3"));
    let mut d = demo();
    d.positions.pop();
    assert!(t(&d).to_string().contains("positions = 300 rows"));
    // beyond a limit by more than the margin (0.001 of the half range 0.8 = 0.0008)
    let mut d = demo();
    d.positions[150][0] = 1.8 + 0.001;
    let e = t(&d);
    assert_eq!((e.sample, e.joint.as_deref()), (Some(150), Some("d")));
    let s = e.to_string();
    assert!(
        s.contains("points[150].positions[0] (d) = 1.801") && s.contains("[0.2, 1.8]"),
        "{s}"
    );
    // within the margin beyond it: pulled
    let mut d = demo();
    d.positions[150][0] = 1.8 + 0.0005;
    let ok = teach(&d, &teaching(&j, &l, &hold, &cfg)).unwrap();
    assert!(ok
        .pulled
        .iter()
        .any(|p| p.sample == 150 && p.value == 1.8005));
    let mut d = demo();
    d.joint_names.clear();
    assert!(t(&d).to_string().contains("names no joint"));
}

#[test]
fn the_skill_planner_adapts_goal_duration_and_coupling_inside_the_limits() {
    let (j, l, hold) = (joints(), limits(), [0.1, 9.0, -0.5, 9.0]);
    let cfg = DmpConfig::with_basis(40);
    let taught = teach(&demo(), &teaching(&j, &l, &hold, &cfg)).unwrap();
    let mut planner = SkillPlanner::new(taught.primitive.clone());
    let obstacles = Obstacles::new();
    let start = [0.1, 0.4, -0.5, 0.6];
    let goal = [0.1, 1.7, -0.5, 0.9];
    for duration in [1.5, 3.0, 6.0] {
        let req = PlanRequest {
            start: &start,
            start_velocity: Some(&[0.0, 0.3, 0.0, -0.2]),
            goal: &goal,
            limits: &l,
            duration_s: duration,
            dt_s: 0.01,
            obstacles: &obstacles,
            kinematic: None,
        };
        let tr = planner.plan(&req, &mut NoCoupling).unwrap();
        assert_eq!(tr.limit_violations(&l), 0);
        // the requested duration, extended until arrived (at most 4x)
        let t_end = *tr.times.last().unwrap();
        assert!(
            t_end >= duration - 1e-9 && t_end <= 4.0 * duration + 1e-9,
            "{t_end}"
        );
        assert!(tr
            .position(0)
            .iter()
            .zip(&start)
            .all(|(a, b)| (a - b).abs() < 1e-12));
        assert!((tr.velocities[1] - 0.3).abs() < 1e-9);
        let end = tr.position(tr.len() - 1);
        let err = end
            .iter()
            .zip(&goal)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err <= SETTLE_RAD, "duration {duration}: {end:?}");
        // the demonstrated shape: d rises towards its upper limit on the way
        assert!(tr.dof_range(3).1 > 1.5, "{:?}", tr.dof_range(3));
        // an absurd coupling pushes against the limits and stays inside
        let mut push = ConstantCoupling::new(vec![1e6, -1e6, 1e6, 1e6]);
        let tr = planner.plan(&req, &mut push).unwrap();
        assert_eq!(tr.limit_violations(&l), 0);
        assert!(tr.positions.iter().all(|v| v.is_finite()));
        let it = planner.integrator(&req).unwrap();
        drop(it);
    }
    // another robot's size is refused
    let req = PlanRequest {
        start: &start[..3],
        start_velocity: None,
        goal: &goal[..3],
        limits: &l,
        duration_s: 1.0,
        dt_s: 0.01,
        obstacles: &obstacles,
        kinematic: None,
    };
    assert!(planner.plan(&req, &mut NoCoupling).is_err());
}
