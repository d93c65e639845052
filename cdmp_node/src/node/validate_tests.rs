//! Unit tests of the message validation.

use super::*;
use crate::node::checks::check_trajectory;
use crate::ros::convert::{duration, joint_trajectory};
use crate::ros::msgs::Duration;
use crate::ros::msgs::{LinkDistance, Point, Vector3};

fn names() -> Vec<String> {
    ["a", "b", "c"].iter().map(|s| s.to_string()).collect()
}
fn lim() -> Limits {
    Limits::new(vec![-1.0, 0.0, -2.0], vec![1.0, 2.0, 2.0]).expect("valid")
}
fn js(n: &[&str], p: &[f64]) -> JointState {
    JointState {
        name: n.iter().map(|s| s.to_string()).collect(),
        position: p.to_vec(),
        ..Default::default()
    }
}
const START: [f64; 3] = [0.0, 1.0, 0.0];

fn goal(n: &[&str], p: &[f64]) -> Checked<JointGoal> {
    joint_goal(&js(n, p), &names(), &START, &lim(), BoundaryPolicy::Reject)
}

#[test]
fn goal_full_and_partial() {
    let g = goal(&["c", "a", "b"], &[0.5, 0.2, 1.5]).expect("valid");
    assert_eq!(g.positions, vec![0.2, 1.5, 0.5]);
    assert!(g.held.is_empty());
    let g = goal(&["b"], &[1.9]).expect("valid");
    assert_eq!(g.positions, vec![0.0, 1.9, 0.0]);
    assert_eq!(g.held, vec![0, 2]);
}

#[test]
fn goal_rejections_name_field_and_value() {
    let r = goal(&["a", "b"], &[0.0, f64::NAN]).expect_err("nan");
    assert_eq!((r.field.as_str(), r.value.as_str()), ("position[1]", "NaN"));
    assert!(
        r.reason.contains("position[1] (b) = NaN is not finite"),
        "{r}"
    );
    let r = goal(&["a"], &[f64::INFINITY]).expect_err("inf");
    assert_eq!(r.value, "inf");
    let r = goal(&["a", "b"], &[0.0]).expect_err("len");
    assert!(
        r.reason.contains("position has 1 entries but name has 2"),
        "{r}"
    );
    let r = goal(&["a", "zz"], &[0.0, 0.0]).expect_err("unknown");
    assert!(
        r.reason.contains("name[1] = 'zz' is not an active joint"),
        "{r}"
    );
    let r = goal(&["a", "a"], &[0.0, 0.0]).expect_err("dup");
    assert!(r.reason.contains("appears more than once"), "{r}");
    let r = goal(&[], &[]).expect_err("empty");
    assert_eq!(r.field, "name");
    let r = goal(&["b"], &[2.0]).expect_err("on limit");
    assert!(
        r.reason
            .contains("position[0] (b) = 2 is not strictly inside the active limits [0, 2]"),
        "{r}"
    );
    let r = goal(&["c"], &[1e300]).expect_err("huge");
    assert!(
        r.reason
            .contains("position[0] (c) = 1e300 is not strictly inside"),
        "{r}"
    );
}

#[test]
fn goal_pulled_inside_is_reported() {
    let g = joint_goal(
        &js(&["a"], &[5.0]),
        &names(),
        &START,
        &lim(),
        BoundaryPolicy::PullInside { margin: 0.01 },
    )
    .expect("pulled");
    assert!((g.positions[0] - 0.99).abs() < 1e-12);
    assert_eq!(g.adjusted.len(), 1);
}

#[test]
fn measured_state_ignores_other_joints() {
    let q =
        measured_state(&js(&["x", "c", "b", "a"], &[9.0, 0.3, 0.2, 0.1]), &names()).expect("ok");
    assert_eq!(q, vec![0.1, 0.2, 0.3]);
    let r = measured_state(&js(&["a", "b"], &[0.0, 0.0]), &names()).expect_err("missing");
    assert!(r.reason.contains("'c'"), "{r}");
    let r =
        measured_state(&js(&["a", "b", "c"], &[0.0, f64::NAN, 0.0]), &names()).expect_err("nan");
    assert_eq!(r.field, "position[1]");
}

fn limits_msg(n: &[&str], l: &[f64], u: &[f64]) -> JointLimits {
    JointLimits {
        name: n.iter().map(|s| s.to_string()).collect(),
        lower: l.to_vec(),
        upper: u.to_vec(),
        ..Default::default()
    }
}

fn limits(m: &JointLimits) -> Checked<Limits> {
    joint_limits(m, &names(), &lim(), &lim(), Some(&START))
}

#[test]
fn limits_update_subset() {
    let l = limits(&limits_msg(&["b"], &[0.5], &[1.5])).expect("valid");
    assert_eq!(l.lower(), &[-1.0, 0.5, -2.0]);
    assert_eq!(l.upper(), &[1.0, 1.5, 2.0]);
}

#[test]
fn limits_rejections() {
    let r = limits(&limits_msg(&["a"], &[0.5], &[0.5])).expect_err("l>=u");
    assert!(
        r.reason
            .contains("lower[0] (a) = 0.5 must be < upper[0] = 0.5"),
        "{r}"
    );
    let r = limits(&limits_msg(&["a"], &[0.1], &[0.9])).expect_err("excludes state");
    assert!(r.reason.contains("exclude its current position 0"), "{r}");
    let r = limits(&limits_msg(&["a"], &[-3.0], &[0.9])).expect_err("hard");
    assert!(r.reason.contains("below the hardware limit -1"), "{r}");
    let r = limits(&limits_msg(&["a"], &[-0.5], &[1e9])).expect_err("hard");
    assert!(r.reason.contains("above the hardware limit 1"), "{r}");
    let r = limits(&limits_msg(&["a"], &[f64::NAN], &[0.9])).expect_err("nan");
    assert_eq!(r.field, "lower[0]");
    let r = limits(&limits_msg(&["a", "b"], &[0.0], &[0.9, 1.0])).expect_err("len");
    assert_eq!(r.field, "lower");
    let r = limits(&limits_msg(&[], &[], &[])).expect_err("empty");
    assert_eq!(r.field, "name");
    let r = limits(&limits_msg(&["q"], &[0.0], &[1.0])).expect_err("unknown");
    assert!(r.reason.contains("'q'"), "{r}");
}

fn marker(t: i32, action: i32, scale: [f64; 3]) -> Marker {
    let mut m = Marker {
        ns: "board".into(),
        id: 1,
        type_: t,
        action,
        ..Default::default()
    };
    m.header.frame_id = "world".into();
    m.scale.x = scale[0];
    m.scale.y = scale[1];
    m.scale.z = scale[2];
    m.pose.orientation.w = 1.0;
    m
}

fn obs(ms: Vec<Marker>, cur: &Obstacles) -> Checked<(Obstacles, ObstacleUpdate)> {
    obstacles(
        &MarkerArray { markers: ms },
        cur,
        &["world".to_string()],
        100.0,
        10.0,
        4,
    )
}

#[test]
fn obstacles_add_delete_deleteall() {
    let (set, up) = obs(
        vec![marker(Marker::CUBE, Marker::ADD, [0.1, 0.2, 0.01])],
        &Obstacles::new(),
    )
    .expect("add");
    assert_eq!(up.added, vec!["board/1"]);
    assert!(matches!(set["board/1"].shape, Shape::Box { .. }));
    let (set2, _) =
        obs(vec![marker(Marker::CUBE, Marker::DELETE, [0.0; 3])], &set).expect("delete");
    assert!(set2.is_empty());
    let (set3, up) = obs(vec![marker(0, Marker::DELETEALL, [0.0; 3])], &set).expect("deleteall");
    assert!(set3.is_empty() && up.cleared);
}

#[test]
fn obstacle_rejections_are_atomic() {
    let good = marker(Marker::SPHERE, Marker::ADD, [0.1; 3]);
    let mut bad = marker(Marker::CUBE, Marker::ADD, [0.1, 0.0, 0.1]);
    bad.id = 2;
    let r = obs(vec![good.clone(), bad], &Obstacles::new()).expect_err("zero size");
    assert!(
        r.reason
            .contains("markers[1].scale.y = 0: an obstacle needs a size > 0"),
        "{r}"
    );
    let r = obs(
        vec![marker(Marker::CUBE, Marker::ADD, [0.1, -0.2, 0.1])],
        &Obstacles::new(),
    )
    .expect_err("neg");
    assert_eq!(r.value, "-0.2");
    let r = obs(vec![], &Obstacles::new()).expect_err("empty");
    assert_eq!(r.field, "markers");
    let r = obs(
        vec![marker(Marker::ARROW, Marker::ADD, [0.1; 3])],
        &Obstacles::new(),
    )
    .expect_err("type");
    assert!(r.reason.contains("type = 0"), "{r}");
    let mut far = good.clone();
    far.pose.position.x = 1e12;
    let r = obs(vec![far], &Obstacles::new()).expect_err("far");
    assert!(
        r.reason
            .contains("markers[0].pose.position.x = 1e12 is beyond"),
        "{r}"
    );
    let mut nanpos = good.clone();
    nanpos.pose.position.z = f64::NAN;
    assert!(obs(vec![nanpos], &Obstacles::new()).is_err());
    let mut noq = good.clone();
    noq.pose.orientation.w = 0.0;
    let r = obs(vec![noq], &Obstacles::new()).expect_err("quat");
    assert!(r.reason.contains("not a rotation"), "{r}");
    let mut frame = good.clone();
    frame.header.frame_id = "base_link".into();
    let r = obs(vec![frame], &Obstacles::new()).expect_err("frame");
    assert!(r.reason.contains("'base_link'"), "{r}");
    let r = obs(
        vec![marker(Marker::CUBE, Marker::DELETE, [0.0; 3])],
        &Obstacles::new(),
    )
    .expect_err("unknown");
    assert!(r.reason.contains("unknown obstacle 'board/1'"), "{r}");
    let many: Vec<Marker> = (0..5)
        .map(|i| Marker {
            id: i,
            ..good.clone()
        })
        .collect();
    let r = obs(many, &Obstacles::new()).expect_err("too many");
    assert!(r.reason.contains("max_obstacles = 4"), "{r}");
    let r = obs(vec![marker(Marker::CUBE, 7, [0.1; 3])], &Obstacles::new()).expect_err("action");
    assert!(r.reason.contains("action = 7"), "{r}");
}

#[test]
fn goal_point_checks() {
    let mut m = PointStamped::default();
    m.header.frame_id = "world".into();
    m.point = Point {
        x: 0.35,
        y: 0.091,
        z: 0.853,
    };
    assert_eq!(
        goal_point(&m, &["world".into()], 100.0).expect("ok"),
        [0.35, 0.091, 0.853]
    );
    m.point.y = f64::NEG_INFINITY;
    let r = goal_point(&m, &["world".into()], 100.0).expect_err("inf");
    assert_eq!((r.field.as_str(), r.value.as_str()), ("point.y", "-inf"));
    m.point.y = 0.0;
    m.header.frame_id = "map".into();
    assert!(goal_point(&m, &["world".into()], 100.0).is_err());
}

#[test]
fn link_distance_checks() {
    let d = LinkDistance {
        link_name: "l_upper_arm".into(),
        obstacle_id: "board/1".into(),
        distance: 0.02,
        normal: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 1.0,
        },
        ..Default::default()
    };
    let msg = LinkDistanceArray {
        distances: vec![d.clone()],
        ..Default::default()
    };
    assert_eq!(link_distances(&msg, 100.0).expect("ok")[0].distance, 0.02);
    let bad = LinkDistance {
        normal: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        ..d.clone()
    };
    let r = link_distances(
        &LinkDistanceArray {
            distances: vec![bad],
            ..Default::default()
        },
        100.0,
    )
    .expect_err("normal");
    assert!(r.reason.contains("unit vector"), "{r}");
    let bad = LinkDistance {
        distance: f64::NAN,
        ..d
    };
    assert!(link_distances(
        &LinkDistanceArray {
            distances: vec![bad],
            ..Default::default()
        },
        100.0
    )
    .is_err());
}

#[test]
fn trajectory_guard() {
    let n = vec!["a".to_string()];
    let l = Limits::new(vec![-1.0], vec![1.0]).expect("valid");
    let t = joint_trajectory(
        &n,
        &[0.0, 0.5, 1.0],
        &[0.0, 0.5, 0.9],
        &[1.0, 1.0, 0.1],
        &[0.0, 0.0, 0.3],
    );
    check_trajectory(&t, &n, &l).expect("valid");
    assert_eq!(t.points[2].velocities, vec![0.0]);
    assert_eq!(
        t.points[1].time_from_start,
        Duration {
            sec: 0,
            nanosec: 500_000_000
        }
    );
    let t = joint_trajectory(&n, &[0.0, 0.5, 1.0], &[0.0, 1.5, 0.9], &[0.0; 3], &[0.0; 3]);
    assert!(check_trajectory(&t, &n, &l)
        .expect_err("outside")
        .contains("positions[0] (a) = 1.5"));
    let t = joint_trajectory(&n, &[0.0, 0.5, 0.5], &[0.0; 3], &[0.0; 3], &[0.0; 3]);
    assert!(check_trajectory(&t, &n, &l)
        .expect_err("time")
        .contains("does not increase"));
    let t = joint_trajectory(
        &n,
        &[0.0, 0.5, 1.0],
        &[0.0; 3],
        &[f64::NAN, 0.0, 0.0],
        &[0.0; 3],
    );
    assert!(check_trajectory(&t, &n, &l)
        .expect_err("nan")
        .contains("not finite"));
    assert_eq!(duration(2.0), Duration { sec: 2, nanosec: 0 });
}

fn jtc_ok() -> crate::ros::msgs::JointTrajectory {
    joint_trajectory(
        &names(),
        &[0.0, 0.5, 1.0],
        &[0.0, 1.0, 0.0, 0.1, 1.1, 0.1, 0.2, 1.2, 0.2],
        &[0.0; 9],
        &[0.0; 9],
    )
}

#[test]
fn jtc_rules_accept_our_messages_and_refuse_each_broken_rule() {
    use crate::node::checks::{jtc_accepts, JtcRules, JTC_PLAN, JTC_STREAM};
    let n = names();
    assert_eq!(jtc_accepts(&jtc_ok(), &n, JTC_PLAN, None), Ok(()));
    // accelerations left out (output.fields = positions_velocities) are accepted
    let mut t = jtc_ok();
    t.points.iter_mut().for_each(|p| p.accelerations.clear());
    assert_eq!(jtc_accepts(&t, &n, JTC_PLAN, None), Ok(()));
    type Breaker = fn(&mut crate::ros::msgs::JointTrajectory);
    let cases: [(&str, Breaker, &str); 10] = [
        (
            "no names",
            |t| t.joint_names.clear(),
            "joint_names is empty",
        ),
        (
            "partial",
            |t| {
                t.joint_names.pop();
            },
            "partial goals not allowed",
        ),
        (
            "unknown",
            |t| t.joint_names[1] = "zz".into(),
            "'zz' is not a controller joint",
        ),
        (
            "duplicate",
            |t| t.joint_names[2] = "a".into(),
            "'a' appears twice",
        ),
        ("no points", |t| t.points.clear(), "no points"),
        (
            "moving at the end",
            |t| t.points[2].velocities[1] = 0.1,
            "not zero",
        ),
        (
            "time",
            |t| t.points[2].time_from_start = duration(0.5),
            "is not after",
        ),
        (
            "sizes",
            |t| {
                t.points[1].positions.pop();
            },
            "points[1].positions has 2 entries",
        ),
        (
            "nan",
            |t| t.points[1].velocities[0] = f64::NAN,
            "not finite",
        ),
        ("effort", |t| t.points[0].effort = vec![1.0; 3], "effort"),
    ];
    for (what, brk, needle) in cases {
        let mut t = jtc_ok();
        brk(&mut t);
        let e = jtc_accepts(&t, &n, JTC_PLAN, None).expect_err(what);
        assert!(e.contains(needle), "{what}: {e}");
    }
    // a streamed segment ends in motion: accepted with allow_nonzero_velocity_at_trajectory_end
    let mut t = jtc_ok();
    t.points[2].velocities[1] = 0.1;
    assert_eq!(jtc_accepts(&t, &n, JTC_STREAM, None), Ok(()));
    // a partial goal where the controller allows them
    let mut t = jtc_ok();
    t.joint_names.truncate(2);
    t.points.iter_mut().for_each(|p| {
        p.positions.truncate(2);
        p.velocities.truncate(2);
        p.accelerations.truncate(2);
    });
    let partial = JtcRules {
        allow_partial_joints_goal: true,
        ..JTC_PLAN
    };
    assert_eq!(jtc_accepts(&t, &n, partial, None), Ok(()));
    // a nonzero stamp is a start time: a trajectory that ended before the controller's clock
    let mut t = jtc_ok();
    t.header.stamp.sec = 100;
    assert_eq!(jtc_accepts(&t, &n, JTC_PLAN, Some(100_500_000_000)), Ok(()));
    let e = jtc_accepts(&t, &n, JTC_PLAN, Some(102_000_000_000)).unwrap_err();
    assert!(e.contains("in the past"), "{e}");
}
