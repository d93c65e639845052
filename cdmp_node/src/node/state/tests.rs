//! Unit tests of the node's logic.

use super::*;
use crate::node::config::tests::SMALL;
use cdmp::planning::{CdmpPlanner, MinJerkExogenous};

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
    let end = &last.points[last.points.len() - 1].positions;
    assert!(
        (end[0] - 0.9).abs() < 2e-3 && (end[1] - 1.9).abs() < 2e-3,
        "{end:?}"
    );
}

/// A link coupling source pushing joint 0 down hard (stands in for the kinematic model).
struct Push;
impl LinkCouplingSource for Push {
    fn coupling(&mut self, _: &[LinkDistance]) -> Option<Box<dyn Coupling + Send>> {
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
        if fresh {
            n.on_link_distances(&LinkDistanceArray::default(), now);
        }
        let mut out = n.update_coupling(now);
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
