//! The node's logic without DDS: inputs in, statuses and trajectories out.
//!
//! [`NodeState`] holds the last good state (measured joints, active limits, obstacles, link
//! distances) and reacts to each input with a list of [`Output`]s. A refused input changes
//! nothing. Goals are validated when they arrive and planned at most `plan.max_plan_rate_hz`
//! times a second: a goal arriving sooner waits in a single slot, where a later goal replaces
//! it (coalescing: memory stays bounded whatever the input rate).

mod online;
mod status;

use status::report_values;
pub use status::{Level, NoKinematics, Output, Status};

use std::time::{Duration, Instant};

use cdmp::{Coupling, Integrator, Limits, NoCoupling};

use super::config::{Mode, NodeConfig};
use crate::ros::msgs::{
    JointLimits, JointState, LinkDistanceArray, MarkerArray, PointStamped, Time,
};
use cdmp::coupling::LinkDistance;
use cdmp::planning::{
    GoalSolver, LinkCouplingSource, NoLinkCoupling, Obstacles, PlanRequest, Planner,
};

use super::checks;
use super::validate::{self, Rejected, F};
use crate::ros::convert;

/// The node's topic and service names: relative to its namespace as written here
/// ([`Topics::RELATIVE`]), resolved against the namespace and the remap rules
/// ([`Topics::resolve`]). The default is the shipped config's (namespace `/cdmp`,
/// `joint_states:=/joint_states`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topics {
    /// Joint goals in.
    pub goal: &'static str,
    /// Cartesian goals in.
    pub goal_point: &'static str,
    /// Obstacles in.
    pub obstacles: &'static str,
    /// Limits in.
    pub limits: &'static str,
    /// Measured state in.
    pub joint_states: &'static str,
    /// Link distances in.
    pub link_distances: &'static str,
    /// Trajectories out.
    pub trajectory: &'static str,
    /// Status out.
    pub status: &'static str,
    /// The learning service.
    pub learn: &'static str,
    /// Learning progress out.
    pub learning_progress: &'static str,
    /// The learned trajectory out (latched).
    pub learned_trajectory: &'static str,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            goal: "/cdmp/goal",
            goal_point: "/cdmp/goal_point",
            obstacles: "/cdmp/obstacles",
            limits: "/cdmp/limits",
            joint_states: "/joint_states",
            link_distances: "/cdmp/link_distances",
            trajectory: "/cdmp/trajectory",
            status: "/cdmp/status",
            learn: "/cdmp/learn",
            learning_progress: "/cdmp/learning_progress",
            learned_trajectory: "/cdmp/learned_trajectory",
        }
    }
}

impl Topics {
    /// The names as the node writes them (relative to its namespace), in field order.
    pub const RELATIVE: [&'static str; 11] = [
        "goal",
        "goal_point",
        "obstacles",
        "limits",
        "joint_states",
        "link_distances",
        "trajectory",
        "status",
        "learn",
        "learning_progress",
        "learned_trajectory",
    ];

    /// Every name resolved by `names` (the strings live as long as the process: a node
    /// resolves its names once).
    pub fn resolve(names: &crate::ros::names::Names) -> anyhow::Result<Self> {
        let mut r = Vec::with_capacity(Self::RELATIVE.len());
        for n in Self::RELATIVE {
            let full = names.resolve(n)?;
            r.push(&*Box::leak(full.into_boxed_str()));
        }
        Ok(Self {
            goal: r[0],
            goal_point: r[1],
            obstacles: r[2],
            limits: r[3],
            joint_states: r[4],
            link_distances: r[5],
            trajectory: r[6],
            status: r[7],
            learn: r[8],
            learning_progress: r[9],
            learned_trajectory: r[10],
        })
    }
}

/// A validated goal waiting to be planned.
#[derive(Debug, Clone)]
struct PendingGoal {
    input: &'static str,
    positions: Vec<f64>,
    stamp: Time,
    note: String,
    /// Whether the goal was pulled inside the limits (the status is then a warning).
    adjusted: bool,
}

/// A motion of the online mode: an integrator stepped with the wall clock.
struct OnlineMotion {
    it: Integrator,
    started: Instant,
    duration: f64,
    input: &'static str,
    stamp: Time,
    segments: u64,
    /// When the last segment was streamed.
    last_segment: Option<Instant>,
    /// Times the link coupling switched off (distances stale) during this motion.
    stale_events: u64,
    /// Segments computed from distances matched to the joint state of their instant.
    matched_segments: u64,
}

/// The latest valid `/cdmp/link_distances` sample.
struct DistanceSample {
    distances: Vec<LinkDistance>,
    received: Instant,
    /// The measured joint positions with the sample's stamp (from `/joint_states`), if any.
    joint_positions: Option<Vec<f64>>,
}

/// Joint states kept to match link-distance samples by stamp (0.5 s at 100 Hz).
const STATE_HISTORY: usize = 50;

/// Nanoseconds of a stamp (0 for the zero stamp).
fn stamp_ns(t: &Time) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

/// The node's state and logic.
pub struct NodeState {
    online: Option<OnlineMotion>,
    links: Box<dyn LinkCouplingSource + Send>,
    has_link_coupling: bool,
    cfg: NodeConfig,
    hard: Limits,
    limits: Limits,
    state: Option<(Vec<f64>, Instant)>,
    /// Recent measured states by stamp (nonzero stamps only), newest last.
    state_history: std::collections::VecDeque<(i64, Vec<f64>)>,
    last_state_error: Option<(String, Instant)>,
    obstacles: Obstacles,
    distances: Option<DistanceSample>,
    /// Times the link coupling switched off because distances went stale (online mode).
    pub stale_events: u64,
    /// An instant and the system-clock time at it: stamps of online segments.
    epoch: (Instant, std::time::SystemTime),
    coupling_on: bool,
    pending: Option<PendingGoal>,
    last_plan: Option<Instant>,
    planner: Box<dyn Planner + Send>,
    solver: Box<dyn GoalSolver + Send>,
    kinematic: Option<cdmp::KinematicLimits>,
    /// Count of trajectories published.
    pub trajectories: u64,
    /// The resolved topic names (statuses name their input by them).
    topics: Topics,
}

impl NodeState {
    /// A node with the config's hardware limits active, no measured state and no obstacles.
    pub fn new(
        cfg: NodeConfig,
        planner: Box<dyn Planner + Send>,
        solver: Box<dyn GoalSolver + Send>,
    ) -> Self {
        let hard = cfg.hard_limits();
        Self {
            online: None,
            links: Box::new(NoLinkCoupling),
            has_link_coupling: false,
            limits: hard.clone(),
            hard,
            cfg,
            state: None,
            state_history: std::collections::VecDeque::with_capacity(STATE_HISTORY),
            last_state_error: None,
            obstacles: Obstacles::new(),
            distances: None,
            stale_events: 0,
            epoch: (Instant::now(), std::time::SystemTime::now()),
            coupling_on: false,
            pending: None,
            last_plan: None,
            planner,
            solver,
            kinematic: None,
            trajectories: 0,
            topics: Topics::default(),
        }
    }

    /// Sets the resolved topic names.
    pub fn set_topics(&mut self, topics: Topics) {
        self.topics = topics;
    }

    /// The node config as it stands (run-time parameter changes included).
    pub fn config(&self) -> &NodeConfig {
        &self.cfg
    }

    /// Takes a run-time change of `[plan]` (validated by the caller) and its planner: from the
    /// next goal on; a motion in progress keeps its integrator.
    pub fn set_plan(&mut self, plan: super::config::PlanSection, planner: Box<dyn Planner + Send>) {
        self.cfg.plan = plan;
        self.planner = planner;
    }

    /// Takes a run-time change of `kinematics.link_field_factor` (the caller passes the link
    /// coupling source built with it).
    pub fn set_link_field_factor(
        &mut self,
        factor: f64,
        links: Box<dyn LinkCouplingSource + Send>,
    ) {
        if let Some(k) = &mut self.cfg.kinematics {
            k.link_field_factor = factor;
        }
        self.set_link_coupling(links);
    }

    /// The message as published: `[output] fields` applied (accelerations dropped for
    /// `positions_velocities`), after every check has passed on the full message.
    fn outgoing(
        &self,
        mut traj: crate::ros::msgs::JointTrajectory,
    ) -> crate::ros::msgs::JointTrajectory {
        if self.cfg.output.fields == super::config::OutputFields::PositionsVelocities {
            for p in &mut traj.points {
                p.accelerations.clear();
            }
        }
        traj
    }

    /// The ROS time (system clock) of `at`.
    fn ros_time(&self, at: Instant) -> Time {
        let t = if at >= self.epoch.0 {
            self.epoch.1 + at.duration_since(self.epoch.0)
        } else {
            self.epoch.1 - self.epoch.0.duration_since(at)
        };
        let ns = t
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        Time {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    fn names(&self) -> &[String] {
        &self.cfg.joints.names
    }

    /// The active limits.
    #[cfg(test)]
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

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

    /// `/joint_states`. Returns a status only for a refused message, at most once a second
    /// per distinct reason (the topic runs at 100 Hz).
    pub fn on_joint_state(&mut self, msg: &JointState, now: Instant) -> Vec<Output> {
        match validate::measured_state(msg, self.names()) {
            Ok(q) => {
                let key = stamp_ns(&msg.header.stamp);
                if key != 0 {
                    if self.state_history.len() == STATE_HISTORY {
                        self.state_history.pop_front();
                    }
                    self.state_history.push_back((key, q.clone()));
                }
                self.state = Some((q, now));
                self.last_state_error = None;
                Vec::new()
            }
            Err(r) => {
                let repeat = matches!(&self.last_state_error,
                    Some((m, t)) if *m == r.reason && now.duration_since(*t) < Duration::from_secs(1));
                if repeat {
                    return Vec::new();
                }
                self.last_state_error = Some((r.reason.clone(), now));
                vec![Output::Status(Status::rejected(
                    self.topics.joint_states,
                    &r,
                    Some(&msg.header.stamp),
                ))]
            }
        }
    }

    /// The measured state if fresh enough, else why not.
    fn fresh_state(&self, now: Instant) -> Result<Vec<f64>, Rejected> {
        let Some((q, t)) = &self.state else {
            return Err(Rejected {
                field: "/joint_states".into(),
                value: "none".into(),
                reason: format!(
                    "no valid {} received yet: the start state is unknown",
                    self.topics.joint_states
                ),
            });
        };
        let age = now.duration_since(*t).as_secs_f64();
        let max = self.cfg.inputs.joint_state_timeout_s;
        if max > 0.0 && age > max {
            return Err(Rejected {
                field: "/joint_states".into(),
                value: format!("{age:.3} s old"),
                reason: format!(
                    "the last {} is {age:.3} s old, more than inputs.joint_state_timeout_s = {max}",
                    self.topics.joint_states
                ),
            });
        }
        Ok(q.clone())
    }

    /// `/cdmp/goal`.
    pub fn on_goal(&mut self, msg: &JointState, now: Instant) -> Vec<Output> {
        let stamp = &msg.header.stamp;
        let start = match self.fresh_state(now) {
            Ok(q) => q,
            Err(r) => {
                return vec![Output::Status(Status::rejected(
                    self.topics.goal,
                    &r,
                    Some(stamp),
                ))]
            }
        };
        match validate::joint_goal(
            msg,
            self.names(),
            &start,
            &self.limits,
            self.cfg.plan.goal_policy,
        ) {
            Ok(g) => {
                let mut note = String::new();
                for (dof, got, used) in &g.adjusted {
                    note.push_str(&format!(
                        "; goal of {} = {} pulled inside the limits to {}",
                        self.names()[*dof],
                        F(*got),
                        used
                    ));
                }
                self.enqueue(
                    PendingGoal {
                        input: self.topics.goal,
                        positions: g.positions,
                        stamp: stamp.clone(),
                        adjusted: !g.adjusted.is_empty(),
                        note,
                    },
                    now,
                )
            }
            Err(r) => vec![Output::Status(Status::rejected(
                self.topics.goal,
                &r,
                Some(stamp),
            ))],
        }
    }

    /// `/cdmp/goal_point`: solved for a joint goal inside the limits, then as a joint goal.
    pub fn on_goal_point(&mut self, msg: &PointStamped, now: Instant) -> Vec<Output> {
        let stamp = &msg.header.stamp;
        let reject = |r: Rejected| {
            vec![Output::Status(Status::rejected(
                self.topics.goal_point,
                &r,
                Some(stamp),
            ))]
        };
        let p = match validate::goal_point(
            msg,
            &self.cfg.inputs.frames,
            self.cfg.inputs.max_coordinate_m,
        ) {
            Ok(p) => p,
            Err(r) => return reject(r),
        };
        let start = match self.fresh_state(now) {
            Ok(q) => q,
            Err(r) => return reject(r),
        };
        let q = match self.solver.solve(p, &start, &self.limits) {
            Ok(q) => q,
            Err(e) => {
                return reject(Rejected {
                    field: "point".into(),
                    value: format!("({}, {}, {})", p[0], p[1], p[2]),
                    reason: format!(
                        "point ({}, {}, {}) has no joint solution: {e}",
                        p[0], p[1], p[2]
                    ),
                })
            }
        };
        self.enqueue(
            PendingGoal {
                input: self.topics.goal_point,
                positions: q,
                stamp: stamp.clone(),
                note: format!("; IK for ({}, {}, {})", p[0], p[1], p[2]),
                adjusted: false,
            },
            now,
        )
    }

    fn enqueue(&mut self, goal: PendingGoal, now: Instant) -> Vec<Output> {
        let mut out = Vec::new();
        if let Some(old) = self.pending.take() {
            out.push(Output::Status(
                Status::accepted(
                    old.input,
                    Level::Warn,
                    "superseded by a later goal before it was planned (goals coalesced)".into(),
                    Some(&old.stamp),
                )
                .with("superseded", "true"),
            ));
        }
        self.pending = Some(goal);
        if self.due(now).is_some_and(|d| d <= now) {
            out.extend(self.plan_pending(now));
        }
        out
    }

    /// Sets the source of the online link coupling (the kinematic model).
    pub fn set_link_coupling(&mut self, links: Box<dyn LinkCouplingSource + Send>) {
        self.links = links;
        self.has_link_coupling = true;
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

    fn plan_pending(&mut self, now: Instant) -> Vec<Output> {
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
        if self.cfg.node.mode == Mode::Online {
            let adjusted = goal.adjusted || !adj.is_empty();
            return self.start_online(&goal, &start, &note, adjusted, now);
        }
        let req = PlanRequest {
            start: &start,
            goal: &goal.positions,
            limits: &self.limits,
            duration_s: self.cfg.plan.duration_s,
            dt_s: self.cfg.plan.dt_s,
            obstacles: &self.obstacles,
            kinematic: self.kinematic.as_ref(),
        };
        let t_plan = Instant::now();
        let link = self.links.plan_coupling(&self.obstacles);
        let coupled = link.is_some();
        let mut coupling: Box<dyn Coupling + Send> = link.unwrap_or_else(|| Box::new(NoCoupling));
        let plan = match self.planner.plan(&req, coupling.as_mut()) {
            Ok(p) => p,
            Err(e) => {
                return reject(Rejected {
                    field: "plan".into(),
                    value: self.planner.name().into(),
                    reason: format!("planning failed: {e}"),
                })
            }
        };
        let traj = convert::joint_trajectory(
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
            .and_then(|()| checks::check_start_and_hard(&traj, &measured, &tol, &self.hard))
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
        self.trajectories += 1;
        let adjusted = goal.adjusted || !adj.is_empty();
        let status = self.planned_status(&goal, &plan, &traj, &note, adjusted, plan_us, coupled);
        vec![
            Output::Trajectory(self.outgoing(traj)),
            Output::Status(status),
        ]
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
        let level = if adjusted { Level::Warn } else { Level::Ok };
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
        let mut status = Status::accepted(goal.input, level, what, Some(&goal.stamp))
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

    /// Sets the velocity and acceleration limits of every plan and online motion.
    pub fn set_kinematic_limits(&mut self, kin: Option<cdmp::KinematicLimits>) {
        self.kinematic = kin;
    }

    /// `/cdmp/limits`.
    pub fn on_limits(&mut self, msg: &JointLimits, now: Instant) -> Vec<Output> {
        let stamp = &msg.header.stamp;
        let state = self.fresh_state(now).ok();
        match validate::joint_limits(
            msg,
            self.names(),
            &self.hard,
            &self.limits,
            state.as_deref(),
        ) {
            Ok(l) => {
                self.limits = l;
                let mut what = format!("active limits of {} joint(s) updated", msg.name.len());
                if self.online.take().is_some() {
                    what.push_str("; the running online motion was stopped (send the goal again)");
                }
                if state.is_none() {
                    what.push_str(" (no measured state yet: not checked against it)");
                }
                let level = if state.is_none() {
                    Level::Warn
                } else {
                    Level::Ok
                };
                vec![Output::Status(
                    Status::accepted(self.topics.limits, level, what, Some(stamp))
                        .with("lower", format!("{:?}", self.limits.lower()))
                        .with("upper", format!("{:?}", self.limits.upper())),
                )]
            }
            Err(r) => vec![Output::Status(Status::rejected(
                self.topics.limits,
                &r,
                Some(stamp),
            ))],
        }
    }

    /// `/cdmp/obstacles`.
    pub fn on_obstacles(&mut self, msg: &MarkerArray) -> Vec<Output> {
        let stamp = msg.markers.first().map(|m| &m.header.stamp);
        let i = &self.cfg.inputs;
        match validate::obstacles(
            msg,
            &self.obstacles,
            &i.frames,
            i.max_coordinate_m,
            i.max_obstacle_size_m,
            i.max_obstacles,
        ) {
            Ok((set, up)) => {
                self.obstacles = set;
                let mut what = String::new();
                if up.cleared {
                    what.push_str("cleared all; ");
                }
                what.push_str(&format!(
                    "added/modified {:?}, deleted {:?}; {} obstacle(s) held",
                    up.added,
                    up.deleted,
                    self.obstacles.len()
                ));
                let level = if self.cfg.node.mode == Mode::Plan
                    && !self.obstacles.is_empty()
                    && !self.links.has_link_model()
                {
                    what.push_str(
                        " (plan mode: no link coupling, the config has no [[kinematics.capsules]])",
                    );
                    Level::Warn
                } else {
                    Level::Ok
                };
                vec![Output::Status(
                    Status::accepted(self.topics.obstacles, level, what, stamp)
                        .with("obstacles", self.obstacles.len()),
                )]
            }
            Err(r) => vec![Output::Status(Status::rejected(
                self.topics.obstacles,
                &r,
                stamp,
            ))],
        }
    }

    /// `/cdmp/link_distances`. Statuses only on refusal and when the coupling switches.
    pub fn on_link_distances(&mut self, msg: &LinkDistanceArray, now: Instant) -> Vec<Output> {
        match validate::link_distances(msg, self.cfg.inputs.max_coordinate_m) {
            Ok(d) => {
                let key = stamp_ns(&msg.header.stamp);
                let joint_positions = (key != 0)
                    .then(|| {
                        self.state_history
                            .iter()
                            .rev()
                            .find(|(k, _)| *k == key)
                            .map(|(_, q)| q.clone())
                    })
                    .flatten();
                self.distances = Some(DistanceSample {
                    distances: d,
                    received: now,
                    joint_positions,
                });
                let mut out = self.update_coupling(now);
                if self.cfg.online.react_to_distances && self.online.is_some() {
                    // the loop runs at the measurement rate: react to the sample at once
                    out.extend(self.step_online(now));
                }
                out
            }
            Err(r) => vec![Output::Status(Status::rejected(
                self.topics.link_distances,
                &r,
                Some(&msg.header.stamp),
            ))],
        }
    }

    /// Switches the link coupling on (fresh distances) or off (missing or stale), saying so.
    pub fn update_coupling(&mut self, now: Instant) -> Vec<Output> {
        let max = self.cfg.inputs.link_distance_timeout_s;
        let fresh = self
            .distances
            .as_ref()
            .is_some_and(|d| now.duration_since(d.received).as_secs_f64() <= max);
        if fresh == self.coupling_on {
            return Vec::new();
        }
        self.coupling_on = fresh;
        if !fresh && self.cfg.node.mode == Mode::Online {
            self.stale_events += 1;
            if let Some(m) = &mut self.online {
                m.stale_events += 1;
            }
        }
        if self.cfg.node.mode == Mode::Plan {
            // plan mode couples to /cdmp/obstacles, not to measured distances: nothing to say
            return Vec::new();
        }
        let what = if fresh {
            match (self.cfg.node.mode, self.has_link_coupling) {
                (Mode::Online, true) => "link distances fresh: link coupling on".to_string(),
                (Mode::Online, false) => {
                    "link distances fresh, but no [kinematics] in the config: no link coupling"
                        .to_string()
                }
                (Mode::Plan, _) => unreachable!("returned above"),
            }
        } else {
            format!(
                "link distances missing or older than inputs.link_distance_timeout_s = {max} s: link coupling off"
            )
        };
        let level = if fresh { Level::Ok } else { Level::Warn };
        vec![Output::Status(
            Status::accepted(self.topics.link_distances, level, what, None)
                .with("coupling", if fresh { "on" } else { "off" }),
        )]
    }

    /// Whether the link coupling is on (fresh link distances).
    #[cfg(test)]
    pub fn coupling_on(&self) -> bool {
        self.coupling_on
    }
}

#[cfg(test)]
mod tests;
