//! The plan loop: the pending goal planned at most `plan.max_plan_rate_hz` times a second (on
//! arrival or at the tick), the plan checked before it is published, and its status; in online
//! mode the tick also keeps the running motion's segments coming.

use std::time::{Duration, Instant};

use cdmp::planning::{PlanRequest, Planner, PlannerKind};
use cdmp::{Coupling, NoCoupling};

use super::reference::{Handover, Published};
use super::status::report_values;
use super::{Level, NodeState, Output, PendingGoal, Status};
use crate::node::checks;
use crate::node::config::{Mode, StartVelocity};
use crate::node::validate::{self, Rejected, F};
use crate::ros::convert;

impl NodeState {
    /// When the pending goal (if any) may be planned; `now` if at once.
    pub fn due(&self, now: Instant) -> Option<Instant> {
        self.pending.as_ref()?;
        Some(match self.last_plan {
            Some(t) => t + self.min_interval(),
            None => now,
        })
    }

    fn min_interval(&self) -> Duration {
        let r = self.cfg.plan.max_plan_rate_hz;
        if r > 0.0 {
            Duration::from_secs_f64(1.0 / r)
        } else {
            Duration::ZERO
        }
    }

    /// Timer: plans the pending goal when its slot has come; in online mode also advances the
    /// running motion and streams its next segment.
    pub fn on_tick(&mut self, now: Instant) -> Vec<Output> {
        let mut out = if self.due(now).is_some_and(|d| d <= now) {
            self.plan_pending(now)
        } else {
            Vec::new()
        };
        if self.cfg.node.mode == Mode::Online {
            // distance samples stream segments as they come; the tick keeps the stream going
            // without them (at most `period_s` between two segments)
            let period = self.cfg.online.period_s;
            let due = self.online.as_ref().is_some_and(|m| {
                m.last_segment
                    .is_none_or(|t| now.duration_since(t).as_secs_f64() >= 0.75 * period)
            });
            if due {
                out.extend(self.step_online(now));
            }
        }
        out
    }

    pub(super) fn plan_pending(&mut self, now: Instant) -> Vec<Output> {
        let Some(goal) = self.pending.take() else {
            return Vec::new();
        };
        self.last_plan = Some(now);
        let reject = |r: Rejected| {
            vec![Output::Status(Status::rejected(
                goal.input,
                &r,
                Some(&goal.stamp),
            ))]
        };
        let measured = match self.fresh_state(now) {
            Ok(q) => q,
            Err(r) => return reject(r),
        };
        let (start, adj) = match validate::start_state(
            &measured,
            self.names(),
            &self.limits,
            self.cfg.plan.start_policy,
        ) {
            Ok(s) => s,
            Err(r) => return reject(r),
        };
        // the limits may have changed since the goal was validated
        if let Err(r) = validate::goal_still_inside(&goal.positions, self.names(), &self.limits) {
            return reject(r);
        }
        let mut note = goal.note.clone();
        for (dof, got, used) in &adj {
            note.push_str(&format!(
                "; measured start of {} = {} pulled inside the limits to {}",
                self.names()[*dof],
                F(*got),
                F(*used)
            ));
        }
        // a running reference is continued from its state at the handover point
        let handover = self.handover(now, &measured, &mut note);
        if self.cfg.node.mode == Mode::Online {
            let adjusted = goal.adjusted || !adj.is_empty();
            return self.start_online(&goal, &start, handover, &note, adjusted, now);
        }
        // an integrated plan's points are published as a controller interpolates them
        // (samples.rs): its integrator starts half a step ahead of the handover point
        let integrated = self.cfg.plan.planner != PlannerKind::MinJerk;
        let (start, start_velocity) = match &handover {
            Some(h) if integrated => (
                super::samples::integrator_start(&h.q, &h.dq, self.cfg.plan.dt_s),
                Some(h.dq.clone()),
            ),
            Some(h) => (h.q.clone(), Some(h.dq.clone())),
            None => (start, None),
        };
        let t_plan = Instant::now();
        let link = self.links.plan_coupling(&self.obstacles);
        let coupled = link.is_some();
        let mut coupling: Box<dyn Coupling + Send> = link.unwrap_or_else(|| Box::new(NoCoupling));
        let planned = self.plan_with(
            &start,
            start_velocity.as_deref(),
            &goal.positions,
            |p, req| p.plan(req, coupling.as_mut()),
        );
        let plan = match planned {
            Ok(p) => p,
            Err(e) => {
                return reject(Rejected {
                    field: "plan".into(),
                    value: self.planner.name().into(),
                    reason: format!("planning failed: {e}"),
                })
            }
        };
        let mut plan =
            super::stop::with_braking_tail(self.kinematic.as_ref(), plan, self.cfg.plan.dt_s);
        if integrated {
            super::samples::as_controller_samples(&mut plan, &self.limits);
        }
        let mut traj = convert::joint_trajectory(
            self.names(),
            &plan.times,
            &plan.positions,
            &plan.velocities,
            &plan.accelerations,
        );
        // last guard: nothing outside the active limits or non-finite is ever published
        let tol: Vec<f64> = (0..self.names().len())
            .map(|i| 2.0 * validate::start_margin(&self.limits, i, self.cfg.plan.start_policy))
            .collect();
        let checked = checks::check_trajectory(&traj, self.names(), &self.limits)
            .and_then(|()| match &handover {
                // the first point is the reference's state, which the measured one is near
                Some(h) => {
                    checks::check_start_and_hard(&traj, &h.q, &vec![0.0; h.q.len()], &self.hard)
                        .and_then(|()| checks::check_continuity(&traj, &h.q, &h.dq))
                }
                None => checks::check_start_and_hard(&traj, &measured, &tol, &self.hard),
            })
            .and_then(|()| checks::check_kinematic(&traj, self.kinematic.as_ref()))
            .and_then(|()| checks::jtc_accepts(&traj, self.names(), checks::JTC_PLAN, None));
        if let Err(e) = checked {
            return reject(Rejected {
                field: "trajectory".into(),
                value: self.planner.name().into(),
                reason: format!("internal error, trajectory not published: {e}"),
            });
        }
        let plan_us = t_plan.elapsed().as_secs_f64() * 1e6;
        let first_point_at = match &handover {
            Some(h) => {
                // the old reference's points from now up to the handover come first: the
                // controller follows it unchanged until then, whenever the message arrives
                let first = self.take_over(&mut traj, now, h.at);
                traj.header.stamp = self.ros_time(first);
                first
            }
            None => {
                // from rest: stamped one lead ahead, so that the controller starts it at the
                // instant the node records (a zero stamp starts on receipt, whenever that is: a
                // plan preempting it would then continue a reference shifted by the delivery
                // delay; measured in preempt.sh next to two CPU hogs: a 1.4 x a_max step)
                let at = now + self.lead(now);
                traj.header.stamp = self.ros_time(at);
                at
            }
        };
        self.publish_reference(Published::new(&traj, first_point_at));
        self.trajectories += 1;
        let adjusted = goal.adjusted || !adj.is_empty();
        let status = self.planned_status(&goal, &plan, &traj, &note, adjusted, plan_us, coupled);
        vec![
            Output::Trajectory(self.outgoing(traj)),
            Output::Status(status),
        ]
    }

    /// The state a motion planned at `now` starts from: the running reference's point at or
    /// after `now + lead` ([`Self::lead_s`]: position and velocity), unless `plan.start_velocity = "rest"`,
    /// the reference is over or at rest, or the measured position has departed from the
    /// reference by more than `plan.departure_tolerance_rad` (then `None`: the measured position
    /// at rest, and `note` says why).
    pub(super) fn handover(
        &self,
        now: Instant,
        measured: &[f64],
        note: &mut String,
    ) -> Option<Handover> {
        if self.cfg.plan.start_velocity == StartVelocity::Rest {
            return None;
        }
        let p = self.published()?;
        let h = p.handover(now + self.lead(now))?;
        let tol = self.cfg.plan.departure_tolerance_rad;
        // compared with where the reference was when the measured sample came (unknown while no
        // trajectory had started)
        if let Some(reference) = self.state_measured_at.and_then(|t| self.reference_at(t)) {
            let (j, off) = measured
                .iter()
                .zip(reference)
                .map(|(m, r)| (m - r).abs())
                .enumerate()
                .fold((0, 0.0), |b, (j, d)| if d > b.1 { (j, d) } else { b });
            if off > tol {
                note.push_str(&format!(
                    "; the measured {} is {} rad from the reference (more than \
                     plan.departure_tolerance_rad = {}): planned from the measured position at rest",
                    self.names()[j],
                    F(off),
                    F(tol)
                ));
                return None;
            }
        }
        Some(h)
    }

    /// Hands `f` the planner and the planning problem from `start` to `goal`: the active limits,
    /// obstacles and kinematic limits with `[plan]`'s duration and step (the one place a
    /// [`PlanRequest`] is built, for plans and online motions alike).
    pub(super) fn plan_with<R>(
        &mut self,
        start: &[f64],
        start_velocity: Option<&[f64]>,
        goal: &[f64],
        f: impl FnOnce(&mut dyn Planner, &PlanRequest<'_>) -> R,
    ) -> R {
        let req = PlanRequest {
            start,
            start_velocity,
            goal,
            limits: &self.limits,
            duration_s: self.cfg.plan.duration_s,
            dt_s: self.cfg.plan.dt_s,
            obstacles: &self.obstacles,
            kinematic: self.kinematic.as_ref(),
        };
        f(self.planner.as_mut(), &req)
    }

    /// The status of a published plan: points, duration and its time scaling by the kinematic
    /// limits, final error, plan time, coupling, and the arm model's facts.
    #[allow(clippy::too_many_arguments)]
    fn planned_status(
        &mut self,
        goal: &PendingGoal,
        plan: &cdmp::Trajectory,
        traj: &crate::ros::msgs::JointTrajectory,
        note: &str,
        adjusted: bool,
        plan_us: f64,
        coupled: bool,
    ) -> Status {
        let end = &traj.points[traj.points.len() - 1].positions;
        let final_error = end
            .iter()
            .zip(&goal.positions)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let (worst, _) = end
            .iter()
            .zip(&goal.positions)
            .map(|(a, b)| (a - b).abs())
            .enumerate()
            .fold((0, 0.0), |b, (j, d)| if d > b.1 { (j, d) } else { b });
        let tol = self.cfg.plan.goal_tolerance_rad;
        let reached = final_error <= tol;
        let level = if adjusted || !reached {
            Level::Warn
        } else {
            Level::Ok
        };
        let scaling = cdmp::planning::time_scaling(plan, self.cfg.plan.duration_s);
        let limited = plan.bound_activity.limited_steps;
        let mut what = format!(
            "planned {} points over {} s with {}{note}",
            traj.points.len(),
            F(plan.times.last().copied().unwrap_or(0.0)),
            self.planner.name()
        );
        if limited > 0 || scaling > 1.0 {
            what.push_str(&format!(
                "; the velocity/acceleration limits slowed {limited} steps, time scaling x{scaling:.2}"
            ));
        }
        if !reached {
            // never a plain success: the limits or the coupling held the motion back
            what.push_str(&format!(
                "; it ends {} rad from the goal at {} (more than plan.goal_tolerance_rad = {}): \
                 the goal is not reached",
                F(final_error),
                self.names()[worst],
                F(tol)
            ));
        }
        let mut status = Status::accepted(goal.input, level, what, Some(&goal.stamp))
            .with("reached", reached)
            .with("points", traj.points.len())
            .with("final_error", format!("{final_error:.3e}"))
            .with("plan_us", format!("{plan_us:.0}"))
            .with("link_coupling", if coupled { "on" } else { "off" })
            .with("goal", format!("{:?}", goal.positions))
            .with(
                "kinematic_limits",
                if self.kinematic.is_some() {
                    "on"
                } else {
                    "off"
                },
            )
            .with("kinematic_limited_steps", limited)
            .with("time_scaling", format!("{scaling:.3}"));
        status
            .values
            .extend(report_values(&self.links.report(plan, &self.obstacles)));
        status
    }
}
