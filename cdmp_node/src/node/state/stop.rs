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

/// Without velocity and acceleration limits a stop takes at most this long [s] (each joint
/// decelerates uniformly from its velocity, at least at [`STOP_MIN_DECELERATION`]).
const STOP_WITHOUT_LIMITS_S: f64 = 0.5;

/// The least deceleration of a stop without kinematic limits [rad/s^2]: a slow joint stops at
/// once instead of creeping on for half a second.
const STOP_MIN_DECELERATION: f64 = 1.0;

impl NodeState {
    /// Ends the running motion (plan or online) with a ramp to rest, published from the
    /// reference's handover point; `input` and `why` name the cause in the status. Nothing is
    /// published when the reference is already at rest or over. A pending goal is dropped.
    pub fn stop_motion(&mut self, now: Instant, input: &'static str, why: &str) -> Vec<Output> {
        self.online = None;
        self.pending = None;
        let lead = self.lead(now);
        let Some(h) = self.published().and_then(|p| p.handover(now + lead)) else {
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
        let dt = self.cfg.plan.dt_s;
        let from = super::samples::integrator_start(&h.q, &h.dq, dt);
        let mut tr = cdmp::braking_trajectory(&from, &h.dq, &a, dt);
        super::samples::as_controller_samples(&mut tr, &self.hard);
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
        let first = self.take_over(&mut traj, now, h.at);
        traj.header.stamp = self.ros_time(first);
        self.publish_reference(Published::new(&traj, first));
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

/// Per-joint deceleration of a stop from velocities `dq`: `a_max` with kinematic limits, else a
/// ramp over at most [`STOP_WITHOUT_LIMITS_S`] at no less than [`STOP_MIN_DECELERATION`].
fn stop_deceleration(kin: Option<&cdmp::KinematicLimits>, dq: &[f64]) -> Vec<f64> {
    match kin {
        Some(k) => k.a_max().to_vec(),
        None => dq
            .iter()
            .map(|v| (v.abs() / STOP_WITHOUT_LIMITS_S).max(STOP_MIN_DECELERATION))
            .collect(),
    }
}

/// A motion that has not come to rest by its end (a strong coupling field, limits that slowed
/// it: a plan, or the last segment of an online motion) is extended by a braking tail instead
/// of having its last velocity set to zero (a step the controller would have to follow in one
/// period): with kinematic limits when zeroing the last velocity would step by more than
/// `a_max dt` (from the last point or the one before), without them above 1e-3 rad/s.
pub(super) fn with_braking_tail(
    kin: Option<&cdmp::KinematicLimits>,
    mut tr: cdmp::Trajectory,
    dt: f64,
) -> cdmp::Trajectory {
    let n = tr.n_dofs;
    let rows = tr.times.len();
    if rows == 0 || n == 0 {
        return tr;
    }
    let (q, v) = (
        tr.positions[(rows - 1) * n..].to_vec(),
        tr.velocities[(rows - 1) * n..].to_vec(),
    );
    let a = stop_deceleration(kin, &v);
    // with kinematic limits: braking unless setting the last velocity to zero is itself within
    // a_max dt, from the point before it as well (that one can be up to 2 a_max dt from zero);
    // without: only a noticeable velocity
    let prev = &tr.velocities[rows.saturating_sub(2) * n..rows.saturating_sub(1).max(1) * n];
    let moving = (0..n).any(|i| match kin {
        Some(_) => v[i].abs() > a[i] * dt || prev[i].abs() > a[i] * dt,
        None => v[i].abs() > 1e-3,
    });
    if !moving {
        return tr;
    }
    let tail = cdmp::braking_trajectory(&q, &v, &a, dt);
    let t_end = tr.times[rows - 1];
    // the tail's first sample is the motion's last; its braking acceleration replaces the last
    // sample's
    tr.accelerations.truncate((rows - 1) * n);
    tr.accelerations.extend_from_slice(&tail.accelerations[..n]);
    for k in 1..tail.times.len() {
        tr.times.push(t_end + tail.times[k]);
        tr.positions
            .extend_from_slice(&tail.positions[k * n..(k + 1) * n]);
        tr.velocities
            .extend_from_slice(&tail.velocities[k * n..(k + 1) * n]);
        tr.accelerations
            .extend_from_slice(&tail.accelerations[k * n..(k + 1) * n]);
    }
    tr
}
