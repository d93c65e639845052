//! Unit tests of the node's logic.

use std::time::{Duration, Instant};

use super::*;
use crate::node::checks;
use crate::node::config::tests::SMALL;
use crate::ros::msgs::{JointLimits, JointState, LinkDistanceArray, PointStamped};
use cdmp::planning::{CdmpPlanner, MeasuredDistances, MinJerkExogenous};
use cdmp::{Coupling, NoCoupling};

fn node(extra: &str) -> NodeState {
    let cfg = NodeConfig::parse(&format!("{SMALL}{extra}")).expect("valid");
    NodeState::new(cfg, Box::new(MinJerkExogenous), Box::new(NoKinematics))
}

fn js(n: &[&str], p: &[f64]) -> JointState {
    JointState {
        name: n.iter().map(|s| s.to_string()).collect(),
        position: p.to_vec(),
        ..Default::default()
    }
}

fn statuses(out: &[Output]) -> Vec<&Status> {
    out.iter()
        .filter_map(|o| match o {
            Output::Status(s) => Some(s),
            _ => None,
        })
        .collect()
}

fn trajectories(out: &[Output]) -> usize {
    out.iter()
        .filter(|o| matches!(o, Output::Trajectory(_)))
        .count()
}

#[test]
fn goal_without_state_is_rejected() {
    let mut n = node("");
    let out = n.on_goal(&js(&["a"], &[0.5]), Instant::now());
    assert_eq!(trajectories(&out), 0);
    assert!(
        statuses(&out)[0].message.contains("no valid /joint_states"),
        "{out:?}"
    );
}

#[test]
fn goal_is_planned_and_bounded() {
    let mut n = node("");
    let t0 = Instant::now();
    assert!(n
        .on_joint_state(&js(&["a", "b"], &[0.0, 1.0]), t0)
        .is_empty());
    let out = n.on_goal(&js(&["a", "b"], &[0.9, 1.9]), t0);
    assert_eq!(trajectories(&out), 1, "{out:?}");
    let s = statuses(&out)[0];
    assert_eq!(s.get("result"), Some("accepted"));
    assert_eq!(s.get("points"), Some("101"));
}

#[test]
fn goal_on_a_stale_state_is_rejected() {
    let mut n = node("[inputs]\njoint_state_timeout_s = 0.5\n");
    let t0 = Instant::now();
    n.on_joint_state(&js(&["a", "b"], &[0.0, 1.0]), t0);
    let out = n.on_goal(&js(&["a"], &[0.5]), t0 + Duration::from_millis(800));
    assert_eq!(trajectories(&out), 0);
    let s = statuses(&out)[0];
    assert!(
        s.message
            .contains("is 0.800 s old, more than inputs.joint_state_timeout_s = 0.5"),
        "{}",
        s.message
    );
    n.on_joint_state(
        &js(&["a", "b"], &[0.0, 1.0]),
        t0 + Duration::from_millis(900),
    );
    let out = n.on_goal(&js(&["a"], &[0.5]), t0 + Duration::from_millis(1000));
    assert_eq!(trajectories(&out), 1);
}

#[test]
fn burst_is_coalesced() {
    let mut n = node("");
    let t0 = Instant::now();
    n.on_joint_state(&js(&["a", "b"], &[0.0, 1.0]), t0);
    let mut planned = 0;
    let mut superseded = 0;
    for k in 0..1000 {
        let now = t0 + Duration::from_micros(1000 * k);
        let out = n.on_goal(&js(&["a"], &[0.5 * (k % 2) as f64]), now);
        let mut out2 = n.on_tick(now);
        out2.extend(out);
        planned += trajectories(&out2);
        superseded += statuses(&out2)
            .iter()
            .filter(|s| s.get("superseded").is_some())
            .count();
    }
    // 1 s of goals at 1 kHz, at most 200 plans a second
    assert!(planned <= 201, "{planned}");
    assert!(planned >= 150, "{planned}");
    assert_eq!(
        planned + superseded,
        1000 - usize::from(n.pending.is_some())
    );
}

#[test]
fn limits_excluding_state_rejected_and_state_kept() {
    let mut n = node("");
    let t0 = Instant::now();
    n.on_joint_state(&js(&["a", "b"], &[0.0, 1.0]), t0);
    let before = n.limits().clone();
    let msg = JointLimits {
        name: vec!["a".into()],
        lower: vec![0.2],
        upper: vec![0.8],
        ..Default::default()
    };
    let out = n.on_limits(&msg, t0);
    assert_eq!(statuses(&out)[0].get("result"), Some("rejected"));
    assert_eq!(n.limits(), &before);
    let ok = JointLimits {
        lower: vec![-0.5],
        upper: vec![0.5],
        ..msg
    };
    let out = n.on_limits(&ok, t0);
    assert_eq!(statuses(&out)[0].get("result"), Some("accepted"));
    // goal now outside the narrowed limits
    let out = n.on_goal(&js(&["a"], &[0.7]), t0);
    assert_eq!(trajectories(&out), 0);
    assert!(statuses(&out)[0].message.contains("[-0.5, 0.5]"), "{out:?}");
}

#[test]
fn stale_link_distances_switch_coupling_off() {
    let mut n = online_node();
    let t0 = Instant::now();
    let out = n.on_link_distances(&LinkDistanceArray::default(), t0);
    assert!(n.coupling_on());
    assert_eq!(statuses(&out)[0].get("coupling"), Some("on"));
    assert!(n
        .update_coupling(t0 + Duration::from_millis(100))
        .is_empty());
    let out = n.update_coupling(t0 + Duration::from_millis(300));
    assert!(!n.coupling_on());
    assert!(statuses(&out)[0].message.contains("link coupling off"));
}

#[test]
fn online_mode_streams_bounded_segments_and_ends_at_rest() {
    let cfg = NodeConfig::parse(
        &SMALL
            .replace("[plan]", "[plan]\nplanner = \"cdmp\"")
            .replace(
                "name = \"cdmp_test\"",
                "name = \"cdmp_test\"\nmode = \"online\"",
            ),
    )
    .expect("valid");
    let mut n = NodeState::new(cfg, Box::new(CdmpPlanner::new(10)), Box::new(NoKinematics));
    let t0 = Instant::now();
    n.on_joint_state(&js(&["a", "b"], &[0.0, 1.0]), t0);
    let out = n.on_goal(&js(&["a", "b"], &[0.9, 1.9]), t0);
    assert_eq!(trajectories(&out), 1, "{out:?}");
    assert_eq!(statuses(&out)[0].get("online"), Some("start"));
    let mut segs = Vec::new();
    let mut finished = false;
    for k in 1..=60 {
        let out = n.on_tick(t0 + Duration::from_millis(20 * k));
        for o in &out {
            if let Output::Trajectory(t) = o {
                segs.push(t.clone());
            }
        }
        if statuses(&out)
            .iter()
            .any(|s| s.get("online") == Some("finished"))
        {
            finished = true;
            break;
        }
    }
    assert!(finished && segs.len() >= 40, "{}", segs.len());
    let lim = n.limits().clone();
    for s in &segs[..segs.len() - 1] {
        checks::check_segment(s, n.names(), &lim, false).expect("bounded");
    }
    let last = segs.last().expect("segments");
    checks::check_trajectory(last, n.names(), &lim).expect("final at rest");
    // what a joint_trajectory_controller of these joints accepts (it must allow a nonzero
    // velocity at the end of a streamed segment)
    for s in &segs[..segs.len() - 1] {
        checks::jtc_accepts(s, n.names(), checks::JTC_STREAM, None).expect("controller accepts");
    }
    checks::jtc_accepts(last, n.names(), checks::JTC_PLAN, None).expect("controller accepts");
    let end = &last.points[last.points.len() - 1].positions;
    assert!(
        (end[0] - 0.9).abs() < 2e-3 && (end[1] - 1.9).abs() < 2e-3,
        "{end:?}"
    );
}

/// A link coupling source pushing joint 0 down hard (stands in for the kinematic model).
struct Push;
impl LinkCouplingSource for Push {
    fn coupling(&mut self, _: MeasuredDistances<'_>) -> Option<Box<dyn Coupling + Send>> {
        Some(Box::new(cdmp::coupling::ConstantCoupling::new(vec![
            -1e4, 0.0,
        ])))
    }
}

fn online_node() -> NodeState {
    let cfg = NodeConfig::parse(&SMALL.replace(
        "name = \"cdmp_test\"",
        "name = \"cdmp_test\"\nmode = \"online\"",
    ))
    .expect("valid");
    NodeState::new(cfg, Box::new(CdmpPlanner::new(10)), Box::new(NoKinematics))
}

/// Final position of joint 0 after an online motion to 0.9, with distances refreshed every
/// tick (`fresh`) or only at the start (stale after 0.2 s), and whether it stayed inside.
fn online_end(fresh: bool) -> (f64, bool) {
    let mut n = online_node();
    n.set_link_coupling(Box::new(Push));
    let t0 = Instant::now();
    n.on_joint_state(&js(&["a", "b"], &[0.0, 1.0]), t0);
    n.on_link_distances(&LinkDistanceArray::default(), t0);
    n.on_goal(&js(&["a"], &[0.9]), t0);
    let mut last_a = f64::NAN;
    let mut inside = true;
    for k in 1..=200 {
        let now = t0 + Duration::from_millis(20 * k);
        // a fresh sample streams a segment at once (react_to_distances); the tick then waits
        let mut out = if fresh {
            n.on_link_distances(&LinkDistanceArray::default(), now)
        } else {
            Vec::new()
        };
        out.extend(n.update_coupling(now));
        out.extend(n.on_tick(now));
        for o in &out {
            if let Output::Trajectory(t) = o {
                for p in &t.points {
                    inside &= n.limits().contains(0, p.positions[0]);
                }
                last_a = t.points[t.points.len() - 1].positions[0];
            }
        }
        if n.online.is_none() {
            break;
        }
    }
    (last_a, inside)
}

#[test]
fn online_link_coupling_acts_only_while_distances_are_fresh() {
    let (with, inside) = online_end(true);
    let (stale, _) = online_end(false);
    // the strong push drives joint 0 towards its lower limit, never beyond it
    assert!(inside);
    assert!(with < -0.9, "{with}");
    assert!((stale - 0.9).abs() < 0.01, "{stale}");
}

#[test]
fn goal_point_refused_without_kinematics() {
    let mut n = node("");
    let t0 = Instant::now();
    n.on_joint_state(&js(&["a", "b"], &[0.0, 1.0]), t0);
    let mut m = PointStamped::default();
    m.point.x = 0.3;
    let out = n.on_goal_point(&m, t0);
    assert!(statuses(&out)[0].message.contains("kinematics"), "{out:?}");
}

fn time_of(ns: i64) -> Time {
    Time {
        sec: (ns / 1_000_000_000) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

fn stamped(mut m: JointState, ns: i64) -> JointState {
    m.header.stamp = time_of(ns);
    m
}

fn distances_at(ns: i64) -> LinkDistanceArray {
    let mut m = LinkDistanceArray::default();
    m.header.stamp = time_of(ns);
    m
}

/// What a link coupling source was given: the paired joint positions and the prediction flag.
type Seen = std::sync::Arc<std::sync::Mutex<Vec<(Option<Vec<f64>>, bool)>>>;

/// Records what the link coupling source was given.
struct Record(Seen);
impl LinkCouplingSource for Record {
    fn coupling(&mut self, m: MeasuredDistances<'_>) -> Option<Box<dyn Coupling + Send>> {
        self.0
            .lock()
            .unwrap()
            .push((m.joint_positions.map(<[f64]>::to_vec), m.predict));
        Some(Box::new(NoCoupling))
    }
}

/// An online node whose link coupling source records what it is given.
fn recording_online_node() -> (NodeState, Seen) {
    let mut n = online_node();
    let seen = Seen::default();
    n.set_link_coupling(Box::new(Record(seen.clone())));
    (n, seen)
}

/// Distances are paired with the joint state of the same stamp (the bridge samples both at one
/// physics step); each fresh sample streams one segment at once and the tick adds none; a stale
/// spell is counted and reported when the motion finishes.
#[test]
fn online_loop_pairs_stamps_reacts_to_samples_and_counts_stale_spells() {
    let (mut n, seen) = recording_online_node();
    let t0 = Instant::now();
    let base = 1_000_000_000_000i64;
    n.on_joint_state(&stamped(js(&["a", "b"], &[0.0, 1.0]), base), t0);
    n.on_goal(&js(&["a"], &[0.5]), t0);
    let mut finished = None;
    let (mut reacted, mut ticked) = (0, 0);
    let mut sent: Vec<Vec<f64>> = vec![vec![0.0, 1.0]];
    for k in 1..=400i64 {
        let now = t0 + Duration::from_millis(10 * k as u64);
        let ns = base + k * 10_000_000;
        // distances stop between 0.3 s and 0.6 s (a stale spell of 0.3 s > 0.2 s; the motion
        // lasts 1 s)
        let live = !(30..60).contains(&k);
        // the arm tracks its reference (one that did not would be re-planned from where it is)
        let q = n.reference_at(now).map_or(vec![0.0, 1.0], <[f64]>::to_vec);
        n.on_joint_state(&stamped(js(&["a", "b"], &q), ns), now);
        sent.push(q);
        let mut out = Vec::new();
        if live {
            let o = n.on_link_distances(&distances_at(ns), now);
            reacted += o
                .iter()
                .filter(|o| matches!(o, Output::Trajectory(_)))
                .count();
            out.extend(o);
        }
        out.extend(n.update_coupling(now));
        let o = n.on_tick(now);
        ticked += o
            .iter()
            .filter(|o| matches!(o, Output::Trajectory(_)))
            .count();
        out.extend(o);
        if let Some(s) = statuses(&out)
            .into_iter()
            .find(|s| s.get("online") == Some("finished"))
        {
            finished = Some(s.clone());
            break;
        }
    }
    let s = finished.expect("the motion finishes");
    assert_eq!(s.get("stale_events"), Some("1"), "{s:?}");
    let seen = seen.lock().unwrap();
    assert!(!seen.is_empty());
    // every coupling was built from distances paired with their joint state, with prediction on
    assert!(
        seen.iter().all(|(q, predict)| *predict
            && q.as_ref().is_some_and(|q| sent.iter().any(|s| s == q))),
        "{seen:?}"
    );
    assert_eq!(
        s.get("segments_matched_to_joint_states"),
        Some(seen.len().to_string().as_str())
    );
    // while samples come every 10 ms they drive the loop (from 0 to 0.3 s and from 0.6 s up to
    // the last segment, which covers the motion's last plan.lead_max_s + online.period_s); the
    // tick streams only in the stale spell
    assert!(reacted >= 50, "{reacted}");
    assert!((8..=16).contains(&ticked), "{ticked}");
    assert_eq!(n.stale_events, 1);
}

/// A distance sample whose stamp matches no joint state is used unpaired (world anchors).
#[test]
fn unpaired_distance_samples_are_used_without_joint_positions() {
    let (mut n, seen) = recording_online_node();
    let t0 = Instant::now();
    n.on_joint_state(&stamped(js(&["a", "b"], &[0.0, 1.0]), 5_000_000), t0);
    n.on_goal(&js(&["a"], &[0.5]), t0);
    n.on_link_distances(&distances_at(7_000_000), t0 + Duration::from_millis(5));
    n.on_link_distances(&distances_at(0), t0 + Duration::from_millis(15));
    let seen = seen.lock().unwrap();
    assert!(
        seen.len() >= 2 && seen.iter().all(|(q, _)| q.is_none()),
        "{seen:?}"
    );
}

/// Online segments carry the instant of their first point on the system clock (`stamp_segments`):
/// each repeats the last one from 0.1 s before its tick (from the motion's first point early on);
/// with `stamp_segments = false` the stamp is 0.
#[test]
fn online_segments_are_stamped_with_their_first_point() {
    let stamps = |stamp: bool| {
        let cfg = NodeConfig::parse(&SMALL.replace(
            "name = \"cdmp_test\"",
            &format!("name = \"cdmp_test\"\nmode = \"online\"\n[online]\nstamp_segments = {stamp}"),
        ))
        .expect("valid");
        let mut n = NodeState::new(cfg, Box::new(CdmpPlanner::new(10)), Box::new(NoKinematics));
        let t0 = Instant::now();
        n.on_joint_state(&js(&["a", "b"], &[0.0, 1.0]), t0);
        let mut out = n.on_goal(&js(&["a"], &[0.5]), t0);
        out.extend(n.on_tick(t0 + Duration::from_millis(20)));
        out.extend(n.on_tick(t0 + Duration::from_millis(300)));
        out.into_iter()
            .filter_map(|o| match o {
                Output::Trajectory(t) => Some(stamp_ns(&t.header.stamp)),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
    let on = stamps(true);
    assert_eq!(on.len(), 3, "{on:?}");
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i64;
    assert!((now - on[0]).abs() < 5_000_000_000, "{on:?} vs {now}");
    // the first segment starts at t0 + lead (0.03 s); the second repeats it from there; the
    // third from its point at or before 0.3 - 0.1 s (0.17 s into the first one)
    assert_eq!(on[1], on[0], "{on:?}");
    assert_eq!(on[2] - on[0], 170_000_000, "{on:?}");
    assert_eq!(stamps(false), vec![0, 0, 0]);
}

#[test]
fn random_goals_give_trajectories_a_joint_trajectory_controller_accepts() {
    use rand::{Rng, SeedableRng};
    for fields in ["positions_velocities_accelerations", "positions_velocities"] {
        let mut n = node(&format!("[output]\nfields = \"{fields}\"\n"));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let mut t = Instant::now();
        let mut published = 0;
        for _ in 0..200 {
            let start = [rng.random_range(-0.99..0.99), rng.random_range(0.01..1.99)];
            let goal = [rng.random_range(-1.2..1.2), rng.random_range(-0.2..2.2)];
            t += Duration::from_millis(50);
            n.on_joint_state(&js(&["a", "b"], &start), t);
            for o in n.on_goal(&js(&["a", "b"], &goal), t) {
                if let Output::Trajectory(tr) = o {
                    published += 1;
                    checks::jtc_accepts(&tr, n.names(), checks::JTC_PLAN, None)
                        .unwrap_or_else(|e| panic!("{fields}: {e}"));
                    let with_acc = fields == "positions_velocities_accelerations";
                    assert!(tr
                        .points
                        .iter()
                        .all(|p| p.accelerations.len() == if with_acc { 2 } else { 0 }));
                    // stamped: from rest one lead ahead, continuing at the handover point
                    assert!(tr.header.stamp.sec > 0, "plan mode: a stamped start");
                }
            }
        }
        assert!(published > 50, "{fields}: only {published} goals planned");
    }
}
