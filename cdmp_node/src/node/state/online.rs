//! The online mode: a CDMP integrator stepped with the wall clock, its coupling from the latest
//! measured link distances, and short segments streamed ahead of it.
//!
//! Segments splice exactly: each segment is a preview of the integrator over the horizon, and
//! the couplings the preview used are recorded; the next call advances the integrator to the
//! splice instant (the lead ahead of now, [`super::lead`]: longer while `/joint_states` arrive
//! late) by replaying them, so that the integrator's state there *is* the last segment's, bit
//! for bit. The next segment repeats the last one's points from before now up to the splice and
//! continues from that state: a new coupling or goal changes only what follows the splice, and a
//! controller that gets the segment late (up to the splice) finds its reference unchanged. Each
//! segment reaches `max(online.horizon_s, plan.lead_max_s + online.period_s)` past its splice,
//! beyond the next one. Only when the splice lies beyond the last segment (a tick later than
//! that) does the integrator step with the live coupling (counted as `late_steps`).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use cdmp::coupling::CouplingInput;
use cdmp::planning::MeasuredDistances;
use cdmp::{Coupling, NoCoupling};

/// The live coupling, its every output recorded (the preview of a segment).
struct Recording<'a> {
    live: &'a mut dyn Coupling,
    values: VecDeque<Vec<f64>>,
}

impl Coupling for Recording<'_> {
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        self.live.joint_acceleration(input, ddq);
        self.values.push_back(ddq.to_vec());
    }
}

/// The recorded couplings, in order (the integrator's advance over a published segment).
struct Replay<'a>(&'a mut VecDeque<Vec<f64>>);

impl Coupling for Replay<'_> {
    fn joint_acceleration(&mut self, _input: &CouplingInput<'_>, ddq: &mut [f64]) {
        match self.0.pop_front() {
            Some(v) => ddq.copy_from_slice(&v),
            None => ddq.fill(0.0),
        }
    }
}

use super::reference::{Handover, Published};
use super::{Level, NodeState, OnlineMotion, Output, PendingGoal, Status};
use crate::node::checks;
use crate::node::validate::{Rejected, F};
use crate::ros::convert;

impl NodeState {
    /// The coupling of the online mode: the link term when distances are fresh and the build
    /// can compute it, else none.
    /// Also says whether the distances were matched to the joint state of their instant.
    pub(super) fn online_coupling(&mut self) -> (Box<dyn Coupling + Send>, bool) {
        if self.coupling_on {
            if let Some(d) = &self.distances {
                let measured = MeasuredDistances {
                    distances: &d.distances,
                    joint_positions: d.joint_positions.as_deref(),
                    predict: self.cfg.online.latency_compensation,
                    normal_damping: self.cfg.online.link_damping,
                    damping_margin: self.cfg.online.link_damping_margin_m,
                };
                if let Some(c) = self.links.coupling(measured) {
                    return (c, d.joint_positions.is_some());
                }
            }
        }
        (Box::new(NoCoupling), false)
    }
    /// Starts (or retargets) the online motion towards `goal`.
    pub(super) fn start_online(
        &mut self,
        goal: &PendingGoal,
        start: &[f64],
        handover: Option<Handover>,
        note: &str,
        adjusted: bool,
        now: Instant,
    ) -> Vec<Output> {
        let reject = |r: Rejected| {
            vec![Output::Status(Status::rejected(
                goal.input,
                &r,
                Some(&goal.stamp),
            ))]
        };
        if self.online.is_some() {
            // a running motion is retargeted at the splice instant (what was streamed stays):
            // the goal system moves the goal smoothly from there
            let (mut coupling, _) = self.online_coupling();
            let lead = self.lead_s(now);
            let dt = self.cfg.plan.dt_s;
            let Some(m) = &mut self.online else {
                return Vec::new();
            };
            advance(m, now, lead, dt, coupling.as_mut());
            if let Err(e) = m.it.set_goal(&goal.positions) {
                return reject(Rejected {
                    field: "position".into(),
                    value: format!("{:?}", goal.positions),
                    reason: format!("cannot retarget the online motion: {e}"),
                });
            }
            m.duration = m.it.time() + self.cfg.plan.duration_s;
            m.goal = goal.positions.clone();
            m.input = goal.input;
            m.stamp = goal.stamp.clone();
            let st = Status::accepted(
                goal.input,
                Level::Ok,
                format!("online motion retargeted{note}"),
                Some(&goal.stamp),
            )
            .with("online", "retarget");
            let mut out = vec![Output::Status(st)];
            out.extend(self.step_online(now));
            return out;
        }
        // time 0 of the motion: the handover point, or (from rest) the splice instant, so that
        // the first segment starts at the start state
        let (start, velocity, started) = match &handover {
            Some(h) => (
                super::samples::integrator_start(&h.q, &h.dq, self.cfg.plan.dt_s),
                Some(h.dq.as_slice()),
                h.at,
            ),
            None => (
                start.to_vec(),
                None,
                now + Duration::from_secs_f64(self.cfg.plan.lead_s),
            ),
        };
        let it = match self.plan_with(&start, velocity, &goal.positions, |p, req| {
            p.integrator(req)
        }) {
            Ok(it) => it,
            Err(e) => {
                return reject(Rejected {
                    field: "plan".into(),
                    value: self.planner.name().into(),
                    reason: format!("planning failed: {e}"),
                })
            }
        };
        self.online = Some(OnlineMotion {
            it,
            started,
            replay: VecDeque::new(),
            late_steps: 0,
            continues: handover.is_some(),
            goal: goal.positions.clone(),
            replans: 0,
            duration: self.cfg.plan.duration_s,
            input: goal.input,
            stamp: goal.stamp.clone(),
            segments: 0,
            last_segment: None,
            stale_events: 0,
            matched_segments: 0,
        });
        let level = if !adjusted { Level::Ok } else { Level::Warn };
        let st = Status::accepted(
            goal.input,
            level,
            format!(
                "online motion of {} s started, segments of {} s every {} s{note}",
                self.cfg.plan.duration_s, self.cfg.online.horizon_s, self.cfg.online.period_s
            ),
            Some(&goal.stamp),
        )
        .with("online", "start")
        .with("lead_s", self.cfg.plan.lead_s)
        .with("link_coupling", if self.coupling_on { "on" } else { "off" });
        let mut out = vec![Output::Status(st)];
        out.extend(self.step_online(now));
        out
    }
    /// Re-plans the online motion from the measured position at rest when the arm has left the
    /// reference by more than `plan.departure_tolerance_rad` (a refused or late segment, a
    /// blocked arm, a collision): the integrator never runs away from the robot. The measured
    /// sample is compared with the reference at the instant it was received.
    fn rejoin_robot(&mut self, now: Instant) -> Option<Output> {
        let q = self.fresh_state(now).ok()?;
        let reference = self.reference_at(self.state_measured_at?)?;
        let (j, off) = q
            .iter()
            .zip(reference)
            .map(|(m, r)| (m - r).abs())
            .enumerate()
            .fold((0, 0.0), |b, (j, d)| if d > b.1 { (j, d) } else { b });
        let tol = self.cfg.plan.departure_tolerance_rad;
        if off <= tol || self.online.is_none() || !self.cfg.online.replan_on_departure {
            return None;
        }
        let m = self.online.take()?;
        let it = self.plan_with(&q, None, &m.goal, |p, req| p.integrator(req));
        let joint = self.names()[j].clone();
        let why = format!(
            "the measured {joint} was {} rad from the reference (more than \
             plan.departure_tolerance_rad = {})",
            F(off),
            F(tol)
        );
        let (input, stamp) = (m.input, m.stamp.clone());
        match it {
            Ok(it) => {
                let replans = m.replans + 1;
                // time 0 at the splice instant: the first segment starts where the arm is
                let lead = Duration::from_secs_f64(self.cfg.plan.lead_s);
                self.online = Some(OnlineMotion {
                    it,
                    started: now + lead,
                    duration: self.cfg.plan.duration_s,
                    replay: VecDeque::new(),
                    late_steps: m.late_steps,
                    continues: false,
                    segments: 0,
                    replans,
                    ..m
                });
                self.reference_history.clear();
                Some(Output::Status(
                    Status::accepted(
                        input,
                        Level::Warn,
                        format!(
                            "online motion re-planned from the measured position at rest: {why}"
                        ),
                        Some(&stamp),
                    )
                    .with("online", "replan")
                    .with("replans", replans),
                ))
            }
            Err(e) => Some(Output::Status(Status::rejected(
                input,
                &Rejected {
                    field: "plan".into(),
                    value: joint,
                    reason: format!("{why}; re-planning from the measured position failed: {e}"),
                },
                Some(&stamp),
            ))),
        }
    }

    /// Advances the online motion to the splice instant and streams the next segment (the last
    /// one at rest).
    pub(super) fn step_online(&mut self, now: Instant) -> Vec<Output> {
        let mut out: Vec<Output> = self.rejoin_robot(now).into_iter().collect();
        out.extend(self.stream_segment(now));
        out
    }

    /// [`Self::step_online`] after the departure check.
    fn stream_segment(&mut self, now: Instant) -> Vec<Output> {
        let (mut coupling, matched) = self.online_coupling();
        let names = self.cfg.joints.names.clone();
        let dt = self.cfg.plan.dt_s;
        // every segment reaches past the next splice, however much the lead grows meanwhile
        let horizon = self
            .cfg
            .online
            .horizon_s
            .max(self.cfg.plan.lead_max_s + self.cfg.online.period_s);
        let lead = self.lead_s(now);
        let Some(m) = &mut self.online else {
            return Vec::new();
        };
        advance(m, now, lead, dt, coupling.as_mut());
        let mut preview = m.it.clone();
        let remaining = (m.duration - preview.time()).max(0.0);
        let last = remaining <= horizon + 0.5 * dt;
        let steps = ((if last { remaining } else { horizon }) / dt)
            .round()
            .max(1.0) as usize;
        let n = names.len();
        let (mut times, mut pos, mut vel, mut acc) = (
            Vec::with_capacity(steps + 1),
            Vec::with_capacity((steps + 1) * n),
            Vec::with_capacity((steps + 1) * n),
            Vec::with_capacity((steps + 1) * n),
        );
        let mut rec = Recording {
            live: coupling.as_mut(),
            values: VecDeque::with_capacity(steps),
        };
        for k in 0..=steps {
            let o = if k < steps {
                preview.step(dt, &mut rec)
            } else {
                preview.current(rec.live)
            };
            times.push(k as f64 * dt);
            pos.extend_from_slice(o.y);
            vel.extend_from_slice(o.dy);
            acc.extend_from_slice(o.ddy);
        }
        m.replay = rec.values;
        let mut tr = cdmp::Trajectory {
            n_dofs: n,
            times,
            positions: pos,
            velocities: vel,
            accelerations: acc,
            ..Default::default()
        };
        if last {
            // the motion's end: a braking tail if it has not come to rest
            tr = super::stop::with_braking_tail(self.kinematic.as_ref(), tr, dt);
        }
        super::samples::as_controller_samples(&mut tr, &self.limits);
        let mut traj = convert::trajectory_segment(
            &names,
            &tr.times,
            &tr.positions,
            &tr.velocities,
            &tr.accelerations,
            last,
        );
        let mut first_point_at =
            m.started + std::time::Duration::from_secs_f64(m.it.time().max(0.0));
        // every segment repeats the reference being followed from before now up to its splice
        // (the last segment, or the reference this motion continues): a controller that gets it
        // late, up to the splice, finds its reference unchanged; one that gets it after the
        // splice samples it there (the lead grows with the measured delivery delay, lead.rs)
        let continues = m.segments > 0 || m.continues;
        let (input, stamp) = (m.input, m.stamp.clone());
        m.segments += 1;
        m.matched_segments += u64::from(matched);
        m.last_segment = Some(now);
        let (segments, stale, matched_segments) = (m.segments, m.stale_events, m.matched_segments);
        let (replans, late_steps) = (m.replans, m.late_steps);
        let rules = if last {
            checks::JTC_PLAN
        } else {
            checks::JTC_STREAM
        };
        if let Err(e) = checks::check_segment(&traj, &names, &self.limits, last)
            .and_then(|()| checks::check_kinematic(&traj, self.kinematic.as_ref()))
            .and_then(|()| checks::jtc_accepts(&traj, &names, rules, None))
        {
            self.online = None;
            return vec![Output::Status(Status::rejected(
                input,
                &Rejected {
                    field: "trajectory".into(),
                    value: "online".into(),
                    reason: format!("internal error, online motion stopped: {e}"),
                },
                Some(&stamp),
            ))];
        }
        if continues {
            // the points of the reference being followed from now up to the splice come first
            // (the controller finds it unchanged up to the splice, whenever the segment arrives)
            first_point_at = self.take_over(&mut traj, now, first_point_at);
        }
        if self.cfg.online.stamp_segments {
            traj.header.stamp = self.ros_time(first_point_at);
        }
        self.publish_reference(Published::new(&traj, first_point_at));
        self.trajectories += 1;
        let mut out = vec![Output::Trajectory(self.outgoing(traj))];
        if last {
            self.online = None;
            out.push(Output::Status(
                Status::accepted(
                    input,
                    Level::Ok,
                    format!("online motion finished after {segments} segments"),
                    Some(&stamp),
                )
                .with("online", "finished")
                .with("segments", segments)
                .with("stale_events", stale)
                .with("segments_matched_to_joint_states", matched_segments)
                .with("replans", replans)
                .with("late_steps", late_steps),
            ));
        }
        out
    }
}

/// Advances `m`'s integrator to the splice instant `now + lead` (at most its duration) by
/// replaying the couplings its last segment was computed with; steps beyond that segment (a late
/// call) take the live coupling.
fn advance(m: &mut OnlineMotion, now: Instant, lead: f64, dt: f64, live: &mut dyn Coupling) {
    let target = (now + Duration::from_secs_f64(lead))
        .saturating_duration_since(m.started)
        .as_secs_f64()
        .min(m.duration);
    while m.it.time() + 0.5 * dt < target {
        if m.replay.is_empty() {
            m.it.step(dt, live);
            m.late_steps += 1;
        } else {
            m.it.step(dt, &mut Replay(&mut m.replay));
        }
    }
    m.replay.clear();
}
