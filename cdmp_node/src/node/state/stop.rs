//! Every stop ramps down: cancel, new limits, SIGINT/SIGTERM while the arm moves. The running
//! reference is continued from its handover point (as a new plan would be) by a braking
//! trajectory: every joint decelerates at its `a_max` (`cdmp::braking_trajectory`) to rest, so
//! the controller never sees a reference that ends in motion or jumps to rest.

use std::time::Instant;

use super::reference::Published;
use super::{Level, NodeState, Output, Status};
use crate::node::checks;
use crate::node::validate::Rejected;
use crate::ros::convert;

/// Without velocity and acceleration limits a stop takes this long [s] (each joint decelerates
/// uniformly from its velocity).
const STOP_WITHOUT_LIMITS_S: f64 = 0.5;

impl NodeState {
    /// Ends the running motion (plan or online) with a ramp to rest, published from the
    /// reference's handover point; `input` and `why` name the cause in the status. Nothing is
    /// published when the reference is already at rest or over. A pending goal is dropped.
    pub fn stop_motion(&mut self, now: Instant, input: &'static str, why: &str) -> Vec<Output> {
        self.online = None;
        self.pending = None;
        let lead = std::time::Duration::from_secs_f64(self.cfg.plan.lead_s);
        let Some(h) = self.published.as_ref().and_then(|p| p.handover(now + lead)) else {
            return Vec::new();
        };
        let a: Vec<f64> = match &self.kinematic {
            Some(k) => k.a_max().to_vec(),
            None => {
                h.dq.iter()
                    .map(|v| (v.abs() / STOP_WITHOUT_LIMITS_S).max(1e-9))
                    .collect()
            }
        };
        let tr = cdmp::braking_trajectory(&h.q, &h.dq, &a, self.cfg.plan.dt_s);
        let names = self.names().to_vec();
        let mut traj = convert::joint_trajectory(
            &names,
            &tr.times,
            &tr.positions,
            &tr.velocities,
            &tr.accelerations,
        );
        let zero = vec![0.0; names.len()];
        let checked = checks::check_start_and_hard(&traj, &h.q, &zero, &self.hard)
            .and_then(|()| checks::check_continuity(&traj, &h.q, &h.dq))
            .and_then(|()| checks::check_kinematic(&traj, self.kinematic.as_ref()))
            .and_then(|()| checks::jtc_accepts(&traj, &names, checks::JTC_PLAN, None));
        if let Err(e) = checked {
            return vec![Output::Status(Status::rejected(
                input,
                &Rejected {
                    field: "trajectory".into(),
                    value: "stop".into(),
                    reason: format!("internal error, stopping trajectory not published: {e}"),
                },
                None,
            ))];
        }
        traj.header.stamp = self.ros_time(h.at);
        self.published = Some(Published::new(&traj, h.at));
        self.trajectories += 1;
        let duration = tr.times.last().copied().unwrap_or(0.0);
        let st = Status::accepted(
            input,
            Level::Warn,
            format!("motion stopped ({why}): ramp to rest over {duration:.3} s"),
            None,
        )
        .with("stop", why)
        .with("stop_duration_s", format!("{duration}"));
        vec![Output::Trajectory(self.outgoing(traj)), Output::Status(st)]
    }
}
