//! The reference the controller follows: the last trajectory published, with the instant of its
//! first point. A new plan or online motion continues it: it starts at one of its points (the
//! first one at or after the new motion's start instant), position *and* velocity, and is
//! stamped with that point's instant, so that a controller with joint_trajectory_controller's
//! semantics hands over from the old reference to the new one without a step.
//!
//! Why the reference and not the measured velocity: the controller tracks the reference, so the
//! reference is what its next command must continue (a measured velocity carries the tracking
//! error and the sensor noise into the new plan, and is not published by every driver). The
//! measured position is still compared with the reference: when the arm has departed from it
//! by more than `plan.departure_tolerance_rad` (a refused or late segment, a blocked arm, a
//! collision), the node plans from the measured position at rest instead and says so.

use std::time::{Duration, Instant};

use crate::ros::convert;
use crate::ros::msgs::{JointTrajectory, JointTrajectoryPoint};

/// How far back before the planning instant a continuing motion repeats the running reference
/// [s]: a controller whose clock lags the node's by up to this much (a busy machine; the
/// simulator measured 47 ms behind next to two CPU-bound processes) still finds the reference
/// it is following in the new message, instead of blending from it to a future first point.
pub(super) const PREFIX_BACK_S: f64 = 0.1;

/// The instant the prefix of a motion planned at `now` starts from ([`PREFIX_BACK_S`] before).
pub(super) fn prefix_from(now: Instant) -> Instant {
    now.checked_sub(Duration::from_secs_f64(PREFIX_BACK_S))
        .unwrap_or(now)
}

/// A published trajectory as the controller follows it.
#[derive(Debug, Clone)]
pub(super) struct Published {
    /// Instant of the first point (its stamp, or the publication for an unstamped message).
    start: Instant,
    /// `time_from_start` of every point [s].
    times: Vec<f64>,
    /// Positions and velocities, row-major (`times.len()` rows of `n`).
    pos: Vec<f64>,
    vel: Vec<f64>,
    n: usize,
    /// The points as published (for the prefix of the next motion).
    points: Vec<JointTrajectoryPoint>,
}

/// The state a new motion starts from: a point of the reference and its instant.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Handover {
    /// Instant of the point (the new trajectory's stamp).
    pub at: Instant,
    /// Positions [rad].
    pub q: Vec<f64>,
    /// Velocities [rad/s].
    pub dq: Vec<f64>,
}

impl Published {
    /// The trajectory `traj` whose first point is due at `start`.
    pub fn new(traj: &JointTrajectory, start: Instant) -> Self {
        let n = traj.joint_names.len();
        let mut p = Self {
            start,
            times: Vec::with_capacity(traj.points.len()),
            pos: Vec::with_capacity(traj.points.len() * n),
            vel: Vec::with_capacity(traj.points.len() * n),
            n,
            points: traj.points.clone(),
        };
        for pt in &traj.points {
            p.times.push(convert::seconds(&pt.time_from_start));
            p.pos.extend_from_slice(&pt.positions);
            if pt.velocities.len() == n {
                p.vel.extend_from_slice(&pt.velocities);
            } else {
                p.vel.extend(std::iter::repeat_n(0.0, n));
            }
        }
        p
    }

    /// Instant of the first point.
    pub fn start_instant(&self) -> Instant {
        self.start
    }

    /// Instant of the last point.
    pub fn end(&self) -> Instant {
        self.start + Duration::from_secs_f64(self.times.last().copied().unwrap_or(0.0).max(0.0))
    }

    /// The reference's position at `at`: the last point at or before it (the first point before
    /// the start, the last after the end).
    pub fn position_at(&self, at: Instant) -> &[f64] {
        let k = self.index_at_or_before(at);
        &self.pos[k * self.n..(k + 1) * self.n]
    }

    /// The handover to a motion starting at `at` or later: the first point at or after `at`
    /// while the reference is running (`None` when it is over, or at rest from there on: the
    /// new motion then starts from the measured state at rest as before).
    pub fn handover(&self, at: Instant) -> Option<Handover> {
        if self.times.is_empty() || at >= self.end() {
            return None;
        }
        let t = at.saturating_duration_since(self.start).as_secs_f64();
        let k = self.times.partition_point(|&tk| tk < t - 1e-9);
        let k = k.min(self.times.len() - 1);
        let row = k * self.n..(k + 1) * self.n;
        let dq = self.vel[row.clone()].to_vec();
        let moving = (k..self.times.len()).any(|j| {
            self.vel[j * self.n..(j + 1) * self.n]
                .iter()
                .any(|v| *v != 0.0)
        });
        if !moving {
            return None;
        }
        Some(Handover {
            at: self.start + Duration::from_secs_f64(self.times[k].max(0.0)),
            q: self.pos[row].to_vec(),
            dq,
        })
    }

    /// The published points from the last one at or before `from` up to the one before the
    /// handover point at `to`, and the instant of the first: what a motion taking over at `to`
    /// repeats before its own points, so that a controller receiving it any time before `to`
    /// finds the reference it follows unchanged up to `to` (it samples a trajectory whose start
    /// is past between its own points). Empty when `from` is not before `to`.
    pub fn prefix(&self, from: Instant, to: Instant) -> (Instant, Vec<JointTrajectoryPoint>) {
        let (k0, mut out) = (self.index_at_or_before(from), Vec::new());
        let t0 = self.times.get(k0).copied().unwrap_or(0.0);
        let first_at = self.start + Duration::from_secs_f64(t0.max(0.0));
        if first_at >= to {
            return (to, out);
        }
        for (k, p) in self.points.iter().enumerate().skip(k0) {
            if self.start + Duration::from_secs_f64(self.times[k].max(0.0)) >= to {
                break;
            }
            let mut p = p.clone();
            p.time_from_start = convert::duration(self.times[k] - t0);
            out.push(p);
        }
        (first_at, out)
    }

    fn index_at_or_before(&self, at: Instant) -> usize {
        if self.times.is_empty() {
            return 0;
        }
        let t = at.saturating_duration_since(self.start).as_secs_f64();
        self.times
            .partition_point(|&tk| tk <= t + 1e-9)
            .saturating_sub(1)
            .min(self.times.len() - 1)
    }
}

/// `traj`, whose first point is due at `at`, preceded by `prefix` (the old reference's points
/// from `first_at`, see [`Published::prefix`]): its points shifted by `at - first_at`. Returns
/// the instant of the new first point.
pub(super) fn with_prefix(
    traj: &mut JointTrajectory,
    at: Instant,
    (first_at, prefix): (Instant, Vec<JointTrajectoryPoint>),
) -> Instant {
    if prefix.is_empty() {
        return at;
    }
    let shift = at.saturating_duration_since(first_at).as_secs_f64();
    for p in &mut traj.points {
        p.time_from_start = convert::duration(convert::seconds(&p.time_from_start) + shift);
    }
    let mut points = prefix;
    points.append(&mut traj.points);
    traj.points = points;
    first_at
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(times: &[f64], pos: &[f64], vel: &[f64]) -> JointTrajectory {
        let names = vec!["a".to_string()];
        convert::trajectory_segment(&names, times, pos, vel, &vec![0.0; times.len()], false)
    }

    #[test]
    fn the_handover_is_the_first_point_at_or_after_the_instant() {
        let t0 = Instant::now();
        let p = Published::new(
            &traj(
                &[0.0, 0.01, 0.02, 0.03],
                &[0.0, 0.1, 0.2, 0.3],
                &[1.0, 2.0, 3.0, 0.0],
            ),
            t0,
        );
        let h = p.handover(t0 + Duration::from_millis(15)).unwrap();
        assert_eq!((h.q.clone(), h.dq.clone()), (vec![0.2], vec![3.0]));
        assert_eq!(h.at, t0 + Duration::from_secs_f64(0.02));
        let h = p.handover(t0 + Duration::from_millis(10)).unwrap();
        assert_eq!(h.dq, vec![2.0], "a point exactly at the instant is taken");
        // before the start: the first point
        assert_eq!(
            p.handover(t0 - Duration::from_millis(5)).unwrap().dq,
            vec![1.0]
        );
        // at rest from there on, or over: none
        assert!(p.handover(t0 + Duration::from_millis(25)).is_none());
        assert!(p.handover(t0 + Duration::from_millis(40)).is_none());
        assert_eq!(p.position_at(t0 + Duration::from_millis(15)), &[0.1]);
        assert_eq!(p.position_at(t0 + Duration::from_secs(1)), &[0.3]);
    }
}
