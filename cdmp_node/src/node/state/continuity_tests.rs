//! The motion the controller executes across preemptions, splices and stops: a plan that
//! preempts a moving arm continues the running reference's point (position and velocity) at its
//! stamp; consecutive online segments agree exactly where they overlap, whatever the coupling
//! does between them; a stop ramps down within `a_max`.

use std::time::{Duration, Instant};

use super::*;
use crate::node::checks;
use crate::node::config::tests::SMALL;
use crate::ros::convert::seconds;
use crate::ros::msgs::{JointLimits, JointState, JointTrajectory, LinkDistanceArray};
use cdmp::planning::{CdmpPlanner, MeasuredDistances, MinJerkExogenous};
use cdmp::Coupling;

fn js(p: &[f64]) -> JointState {
    JointState {
        name: vec!["a".into(), "b".into()],
        position: p.to_vec(),
        ..Default::default()
    }
}

/// A joint state measured at `at`: stamped with `at` on `n`'s clock (the departure check compares
/// stamped states only).
fn js_at(n: &NodeState, p: &[f64], at: Instant) -> JointState {
    let mut m = js(p);
    m.header.stamp = n.ros_time(at);
    m
}

fn trajs(out: &[Output]) -> Vec<JointTrajectory> {
    out.iter()
        .filter_map(|o| match o {
            Output::Trajectory(t) => Some(t.clone()),
            _ => None,
        })
        .collect()
}

/// A plan-mode node; `plan` is added to its `[plan]` section.
fn plan_node(plan: &str) -> NodeState {
    let cfg =
        NodeConfig::parse(&SMALL.replace("[plan]", &format!("[plan]\n{plan}"))).expect("valid");
    NodeState::new(cfg, Box::new(MinJerkExogenous), Box::new(NoKinematics))
}

/// The point of `t` at `offset` s from its first point.
fn point_at(t: &JointTrajectory, offset: f64) -> &crate::ros::msgs::JointTrajectoryPoint {
    t.points
        .iter()
        .find(|p| (seconds(&p.time_from_start) - offset).abs() < 1e-6)
        .unwrap_or_else(|| panic!("no point at {offset} s"))
}

#[test]
fn a_plan_that_preempts_a_moving_arm_continues_its_reference() {
    let mut n = plan_node("");
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    let first = trajs(&n.on_goal(&js(&[0.9, 1.9]), t0));
    assert_eq!(first.len(), 1);
    // 0.4 s later the arm is on the reference; a new goal preempts it
    let t1 = t0 + Duration::from_millis(400);
    let on_ref = n.published().unwrap().position_at(t1).to_vec();
    n.on_joint_state(&js(&on_ref), t1);
    let out = n.on_goal(&js(&[-0.5, 1.2]), t1);
    let second = trajs(&out);
    assert_eq!(second.len(), 1, "{out:?}");
    // the first plan started one lead (0.03 s) after t0; the second repeats its points from
    // t1 - 0.1 s (0.27 s into it: a controller clock lagging by up to 0.1 s) and takes over at
    // t1 + lead (0.40 s into it, on the 10 ms grid): a controller receiving it before then
    // follows the same reference up to there
    for k in 0..13 {
        let mut p = point_at(&first[0], 0.27 + 0.01 * k as f64).clone();
        p.time_from_start = second[0].points[k].time_from_start.clone();
        assert_eq!(second[0].points[k], p);
    }
    let p0 = &second[0].points[13];
    assert!((seconds(&p0.time_from_start) - 0.13).abs() < 1e-9);
    let at = point_at(&first[0], 0.40);
    for (q, w) in p0.positions.iter().zip(&at.positions) {
        assert!((q - w).abs() < 1e-12, "{q} vs {w}");
    }
    for (v, w) in p0.velocities.iter().zip(&at.velocities) {
        assert!((v - w).abs() < 1e-9, "{v} vs {w}");
    }
    assert!(at.velocities.iter().any(|v| v.abs() > 0.1), "the arm moves");
    // stamped with that point's instant
    let stamp = second[0].header.stamp.clone();
    assert!(stamp.sec != 0 || stamp.nanosec != 0);
    // the contrast: started at rest, a velocity step of the full velocity
    let mut rest = plan_node("start_velocity = \"rest\"");
    rest.on_joint_state(&js(&[0.0, 1.0]), t0);
    rest.on_goal(&js(&[0.9, 1.9]), t0);
    rest.on_joint_state(&js(&on_ref), t1);
    let r = trajs(&rest.on_goal(&js(&[-0.5, 1.2]), t1));
    assert!(r[0].points[0].velocities.iter().all(|v| *v == 0.0));
}

#[test]
fn the_handover_moves_later_when_joint_states_arrive_late() {
    let mut n = plan_node("");
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    let first = trajs(&n.on_goal(&js(&[0.9, 1.9]), t0));
    let t1 = t0 + Duration::from_millis(400);
    let measured = t1 - Duration::from_millis(40);
    let on_ref = n.published().unwrap().position_at(measured).to_vec();
    assert!(
        (n.lead_s(t1) - 0.03).abs() < 1e-12,
        "no delay seen: plan.lead_s"
    );
    // measured 40 ms before the node handled it: trajectories take as long the other way, so
    // the lead becomes 0.03 + 2 x 0.04 = 0.11 s
    let stale = js_at(&n, &on_ref, measured);
    n.on_joint_state(&stale, t1);
    assert!((n.lead_s(t1) - 0.11).abs() < 1e-9, "{}", n.lead_s(t1));
    let second = trajs(&n.on_goal(&js(&[-0.5, 1.2]), t1));
    assert_eq!(second.len(), 1);
    // the first reference's points from t1 - 0.1 s (0.27 s into it: it started one lead after
    // t0) up to the handover at 0.48 s come first, unchanged: a trajectory arriving up to 0.11 s
    // late finds the same reference
    for k in 0..=21 {
        let want = point_at(&first[0], 0.27 + 0.01 * k as f64);
        let got = &second[0].points[k];
        for j in 0..2 {
            assert!(
                (got.positions[j] - want.positions[j]).abs() < 1e-12,
                "point {k}"
            );
            assert!(
                (got.velocities[j] - want.velocities[j]).abs() < 1e-9,
                "point {k}"
            );
        }
    }
    // the new plan differs from the old reference after the handover
    let after = |t: &JointTrajectory, k: usize| t.points[k].velocities.clone();
    assert_ne!(after(&second[0], 30), point_at(&first[0], 0.57).velocities);
    // a delay beyond plan.lead_max_s caps the lead; one over a second (another clock) is ignored
    let t2 = t1 + Duration::from_millis(10);
    n.on_joint_state(&js_at(&n, &on_ref, t2 - Duration::from_millis(500)), t2);
    assert!((n.lead_s(t2) - 0.15).abs() < 1e-12, "{}", n.lead_s(t2));
    let mut m = plan_node("");
    m.on_joint_state(&js_at(&m, &on_ref, t2 - Duration::from_millis(1500)), t2);
    assert!((m.lead_s(t2) - 0.03).abs() < 1e-12, "{}", m.lead_s(t2));
}

#[test]
fn a_departed_arm_is_planned_from_its_measured_position_at_rest() {
    let mut n = plan_node("");
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    n.on_goal(&js(&[0.9, 1.9]), t0);
    let t1 = t0 + Duration::from_millis(400);
    // the arm did not move (blocked): 0.1 rad or more behind its reference
    let blocked = js_at(&n, &[0.0, 1.0], t1);
    n.on_joint_state(&blocked, t1);
    let out = n.on_goal(&js(&[-0.5, 1.2]), t1);
    let t = trajs(&out);
    assert_eq!(t[0].points[0].positions, vec![0.0, 1.0]);
    assert!(t[0].points[0].velocities.iter().all(|v| *v == 0.0));
    let s = out
        .iter()
        .find_map(|o| match o {
            Output::Status(s) => Some(s),
            _ => None,
        })
        .unwrap();
    assert!(
        s.message.contains("departure_tolerance_rad"),
        "{}",
        s.message
    );
}

/// A link coupling whose strength changes with every segment (every call).
struct Changing(u32);
impl LinkCouplingSource for Changing {
    fn coupling(&mut self, _: MeasuredDistances<'_>) -> Option<Box<dyn Coupling + Send>> {
        self.0 += 1;
        let a = if self.0 % 2 == 0 { 400.0 } else { -600.0 };
        Some(Box::new(cdmp::coupling::ConstantCoupling::new(vec![
            a,
            -0.5 * a,
        ])))
    }
}

/// An online-mode node whose link coupling changes at every segment.
fn online_node() -> NodeState {
    let cfg = NodeConfig::parse(&SMALL.replace(
        "name = \"cdmp_test\"",
        "name = \"cdmp_test\"\nmode = \"online\"",
    ))
    .expect("valid");
    let mut n = NodeState::new(cfg, Box::new(CdmpPlanner::new(10)), Box::new(NoKinematics));
    n.set_link_coupling(Box::new(Changing(0)));
    n
}

#[test]
fn online_segments_splice_exactly_while_the_coupling_changes() {
    let mut n = online_node();
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    let mut segs: Vec<(JointTrajectory, Instant, Instant)> = Vec::new();
    let out = n.on_goal(&js(&[0.9, 1.9]), t0);
    segs.extend(
        trajs(&out)
            .into_iter()
            .map(|t| (t, n.published().unwrap().start_instant(), t0)),
    );
    for k in 1..=40 {
        let now = t0 + Duration::from_millis(20 * k);
        // fresh distances every tick: the coupling is on and changes each segment
        let mut out = n.on_link_distances(&LinkDistanceArray::default(), now);
        out.extend(n.on_tick(now));
        for t in trajs(&out) {
            segs.push((t, n.published().unwrap().start_instant(), now));
        }
    }
    assert!(segs.len() >= 30, "{}", segs.len());
    let mut compared = 0;
    for w in segs.windows(2) {
        let ((a, ta, _), (b, tb, tick)) = (&w[0], &w[1]);
        let offset = tb.duration_since(*ta).as_secs_f64();
        // b repeats a's points from its tick up to its splice (tick + lead), and the splice
        // point itself is a's state there: every point of b up to the splice agrees with a (an
        // integrator that ran away from what a said disagrees at the splice)
        let lead = n.cfg.plan.lead_s;
        let splice = (*tick + Duration::from_secs_f64(lead))
            .saturating_duration_since(*tb)
            .as_secs_f64();
        let expected = (splice / 0.01).round() as usize + 1;
        let same = b
            .points
            .iter()
            .take_while(|q| {
                let t = ((offset + seconds(&q.time_from_start)) * 100.0).round() / 100.0;
                a.points
                    .iter()
                    .find(|p| (seconds(&p.time_from_start) - t).abs() < 1e-6)
                    .is_some_and(|p| {
                        (0..2).all(|j| {
                            (p.positions[j] - q.positions[j]).abs() < 1e-12
                                && (p.velocities[j] - q.velocities[j]).abs() < 1e-12
                        })
                    })
            })
            .count();
        if b.points.len() > expected {
            assert!(
                same >= expected,
                "splice at +{offset} s: {same} points agree, {expected} expected"
            );
            compared += 1;
        }
    }
    assert!(compared >= 25, "{compared}");
}

#[test]
fn online_segments_repeat_the_last_one_up_to_a_splice_that_follows_the_delay() {
    let mut n = online_node();
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    // (segment, instant of its first point, tick, lead at the tick)
    let mut segs: Vec<(JointTrajectory, Instant, Instant, f64)> = Vec::new();
    let out = n.on_goal(&js(&[0.9, 1.9]), t0);
    let first = n.published().unwrap().start_instant();
    let lead0 = n.lead_s(t0);
    segs.extend(trajs(&out).into_iter().map(|t| (t, first, t0, lead0)));
    for k in 1..=40u64 {
        let now = t0 + Duration::from_millis(20 * k);
        if k == 10 {
            // a joint state that took 60 ms to arrive: the lead grows to 0.15 s
            let at = now - Duration::from_millis(60);
            let q = n.reference_at(at).unwrap().to_vec();
            n.on_joint_state(&js_at(&n, &q, at), now);
        }
        // fresh distances every tick: the coupling changes each segment
        let mut out = n.on_link_distances(&LinkDistanceArray::default(), now);
        out.extend(n.on_tick(now));
        let lead = n.lead_s(now);
        for t in trajs(&out) {
            segs.push((t, n.published().unwrap().start_instant(), now, lead));
        }
    }
    let at = |start: Instant, p: &crate::ros::msgs::JointTrajectoryPoint| {
        start + Duration::from_secs_f64(seconds(&p.time_from_start))
    };
    let (mut long_leads, mut diverged) = (0, 0);
    for w in segs.windows(2) {
        let ((a, ta, _, _), (b, tb, tick, lead)) = (&w[0], &w[1]);
        let splice = *tick + Duration::from_secs_f64(*lead);
        // b starts before its tick (a controller getting it late finds its reference there),
        // or with a, which had not started by then
        assert!(
            *tb <= *tick || tb == ta,
            "a segment starting after its tick"
        );
        let mut repeated = 0;
        for q in &b.points {
            let t = at(*tb, q);
            let Some(p) = a.points.iter().find(|p| {
                let d = at(*ta, p);
                d.max(t).duration_since(d.min(t)) < Duration::from_micros(1)
            }) else {
                continue;
            };
            let same = (0..2).all(|j| {
                (p.positions[j] - q.positions[j]).abs() < 1e-12
                    && (p.velocities[j] - q.velocities[j]).abs() < 1e-12
            });
            if t <= splice + Duration::from_micros(1) {
                // up to the splice (included): a's points, bit for bit
                assert!(same, "a point {:?} before the splice differs", t - *tb);
                repeated += 1;
            } else if !same {
                diverged += 1;
            }
        }
        let expected = (splice.duration_since(*tb).as_secs_f64() / 0.01).round() as usize;
        assert!(
            repeated >= expected,
            "{repeated} points repeated, {expected} expected"
        );
        if *lead > 0.14 {
            long_leads += 1;
        }
    }
    // after the late joint state the splice lies 0.15 s ahead: a segment arriving up to that
    // late changes nothing the controller has already followed
    assert!((n.lead_s(t0 + Duration::from_millis(200)) - 0.15).abs() < 1e-9);
    assert!(long_leads >= 20, "{long_leads}");
    // and the changing coupling does act after each splice (the test can see a difference)
    assert!(diverged > 0);
    assert!(segs.len() >= 30, "{}", segs.len());
}

#[test]
fn new_limits_while_moving_ramp_the_motion_down_within_a_max() {
    let mut n = plan_node("");
    let kin = cdmp::KinematicLimits::new(vec![2.0, 2.0], vec![8.0, 8.0]).unwrap();
    n.set_kinematic_limits(Some(kin.clone()));
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    let first = trajs(&n.on_goal(&js(&[0.9, 1.9]), t0));
    assert_eq!(first.len(), 1);
    let t1 = t0 + Duration::from_millis(500);
    let on_ref = n.published().unwrap().position_at(t1).to_vec();
    n.on_joint_state(&js(&on_ref), t1);
    let msg = JointLimits {
        name: vec!["a".into(), "b".into()],
        lower: vec![-0.95, 0.05],
        upper: vec![0.95, 1.95],
        ..Default::default()
    };
    let out = n.on_limits(&msg, t1);
    let stop = trajs(&out);
    assert_eq!(stop.len(), 1, "{out:?}");
    let s = &stop[0];
    let lead = Duration::from_secs_f64(n.cfg.plan.lead_s);
    // the first plan started one lead after t0
    let at = reference::Published::new(&first[0], t0 + lead)
        .handover(t1 + lead)
        .unwrap();
    // the old reference's points up to the handover, then the ramp from it
    let k = s
        .points
        .iter()
        .position(|p| p.velocities == at.dq)
        .expect("the handover point");
    for (q, w) in s.points[k].positions.iter().zip(&at.q) {
        assert!((q - w).abs() < 1e-12, "{q} vs {w}");
    }
    for p in &s.points[..k] {
        assert!(first[0].points.iter().any(|f| f.positions == p.positions));
    }
    assert!(s.points[k].velocities.iter().any(|v| v.abs() > 0.1));
    assert!(s
        .points
        .last()
        .unwrap()
        .velocities
        .iter()
        .all(|v| *v == 0.0));
    checks::check_kinematic(s, Some(&kin)).expect("within a_max");
    // a second stop has nothing left to ramp down... until the ramp is over it continues it
    let done = t1 + Duration::from_secs(2);
    assert!(n.stop_motion(done, "cancel", "cancel").is_empty());
}

#[test]
fn an_online_motion_whose_arm_is_blocked_is_replanned_from_the_measured_position() {
    let cfg = NodeConfig::parse(&SMALL.replace(
        "name = \"cdmp_test\"",
        "name = \"cdmp_test\"\nmode = \"online\"\n[online]\nreplan_on_departure = true",
    ))
    .expect("valid");
    let mut n = NodeState::new(cfg, Box::new(CdmpPlanner::new(10)), Box::new(NoKinematics));
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    n.on_goal(&js(&[0.9, 1.9]), t0);
    let mut replans = Vec::new();
    for k in 1..=50 {
        let now = t0 + Duration::from_millis(20 * k);
        // the arm does not move
        let blocked = js_at(&n, &[0.0, 1.0], now);
        n.on_joint_state(&blocked, now);
        let out = n.on_tick(now);
        let replanned = out
            .iter()
            .any(|o| matches!(o, Output::Status(s) if s.get("online") == Some("replan")));
        for o in out {
            match o {
                Output::Status(s) if s.get("online") == Some("replan") => replans.push(s),
                // the re-planned motion's first segment starts where the arm is
                Output::Trajectory(t) if replanned => {
                    assert_eq!(t.points[0].positions, vec![0.0, 1.0]);
                    assert!(t.points[0].velocities.iter().all(|v| *v == 0.0));
                }
                _ => {}
            }
        }
    }
    assert!(!replans.is_empty(), "the departure was never noticed");
    assert!(
        replans[0].message.contains("departure_tolerance_rad"),
        "{}",
        replans[0].message
    );
    // ...and a tracking arm is never re-planned
    let mut m = NodeState::new(
        NodeConfig::parse(&SMALL.replace(
            "name = \"cdmp_test\"",
            "name = \"cdmp_test\"\nmode = \"online\"\n[online]\nreplan_on_departure = true",
        ))
        .expect("valid"),
        Box::new(CdmpPlanner::new(10)),
        Box::new(NoKinematics),
    );
    m.on_joint_state(&js(&[0.0, 1.0]), t0);
    m.on_goal(&js(&[0.9, 1.9]), t0);
    for k in 1..=50 {
        let now = t0 + Duration::from_millis(20 * k);
        let q = m.reference_at(now).map_or(vec![0.0, 1.0], <[f64]>::to_vec);
        let tracking = js_at(&m, &q, now);
        m.on_joint_state(&tracking, now);
        let out = m.on_tick(now);
        assert!(
            !out.iter()
                .any(|o| matches!(o, Output::Status(s) if s.get("online") == Some("replan"))),
            "tick {k}"
        );
    }
}

#[test]
fn online_segments_under_a_strong_field_stay_within_a_max() {
    let cfg = NodeConfig::parse(&SMALL.replace(
        "name = \"cdmp_test\"",
        "name = \"cdmp_test\"\nmode = \"online\"",
    ))
    .expect("valid");
    let mut n = NodeState::new(cfg, Box::new(CdmpPlanner::new(10)), Box::new(NoKinematics));
    let kin = cdmp::KinematicLimits::new(vec![2.0, 2.0], vec![25.0, 25.0]).unwrap();
    n.set_kinematic_limits(Some(kin.clone()));
    n.set_link_coupling(Box::new(Changing(0)));
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    let mut all = trajs(&n.on_goal(&js(&[0.9, 1.9]), t0));
    for k in 1..=120 {
        let now = t0 + Duration::from_millis(20 * k);
        let q = n.reference_at(now).map_or(vec![0.0, 1.0], <[f64]>::to_vec);
        n.on_joint_state(&js(&q), now);
        let mut out = n.on_link_distances(&LinkDistanceArray::default(), now);
        out.extend(n.on_tick(now));
        for o in &out {
            if let Output::Status(s) = o {
                assert!(!s.message.contains("internal error"), "{}", s.message);
            }
        }
        all.extend(trajs(&out));
    }
    assert!(all.len() > 30, "{}", all.len());
    for t in &all {
        checks::check_kinematic(t, Some(&kin)).expect("within the limits");
    }
}

#[test]
fn a_motion_ending_in_slow_motion_is_braked_not_zeroed() {
    // the last point at 0.2 rad/s (under a_max dt = 0.25), the one before at 0.45: zeroing the
    // last velocity would step by 0.45 rad/s in one 10 ms period (45 rad/s^2)
    let kin = cdmp::KinematicLimits::new(vec![2.0], vec![25.0]).unwrap();
    let tr = cdmp::Trajectory {
        n_dofs: 1,
        times: vec![0.0, 0.01],
        positions: vec![0.0, 0.002],
        velocities: vec![0.45, 0.2],
        accelerations: vec![-25.0, -20.0],
        ..Default::default()
    };
    let tr = super::stop::with_braking_tail(Some(&kin), tr, 0.01);
    assert!(tr.times.len() > 2);
    assert_eq!(*tr.velocities.last().unwrap(), 0.0);
    for w in tr.velocities.windows(2) {
        assert!((w[1] - w[0]).abs() <= 0.25 + 1e-12, "{:?}", tr.velocities);
    }
}

#[test]
fn a_plan_held_back_by_the_limits_is_not_reported_as_reaching_its_goal() {
    let mut n = NodeState::new(
        NodeConfig::parse(SMALL).expect("valid"),
        Box::new(CdmpPlanner::new(10)),
        Box::new(NoKinematics),
    );
    let t0 = Instant::now();
    n.on_joint_state(&js(&[0.0, 1.0]), t0);
    let status_of = |out: &[Output]| {
        out.iter()
            .find_map(|o| match o {
                Output::Status(s) if s.get("reached").is_some() => Some(s.clone()),
                _ => None,
            })
            .expect("a plan status")
    };
    // reachable: a plain success
    let s = status_of(&n.on_goal(&js(&[0.5, 1.2]), t0));
    assert_eq!(
        (s.get("reached"), s.level),
        (Some("true"), Level::Ok),
        "{s:?}"
    );
    // 0.05 rad/s cannot cover 0.9 rad even over 4x the plan's duration
    let slow = cdmp::KinematicLimits::new(vec![0.05, 0.05], vec![8.0, 8.0]).unwrap();
    n.set_kinematic_limits(Some(slow));
    let t1 = t0 + Duration::from_secs(30);
    n.on_joint_state(&js(&[0.0, 1.0]), t1);
    let s = status_of(&n.on_goal(&js(&[0.9, 1.0]), t1));
    assert_eq!(
        (s.get("reached"), s.level),
        (Some("false"), Level::Warn),
        "{s:?}"
    );
    assert!(
        s.message.contains("plan.goal_tolerance_rad") && s.message.contains("from the goal at a"),
        "{}",
        s.message
    );
}
