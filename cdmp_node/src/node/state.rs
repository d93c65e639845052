//! The node's logic without DDS: inputs in, statuses and trajectories out.
//!
//! [`NodeState`] holds the last good state (measured joints, active limits, obstacles, link
//! distances) and reacts to each input with a list of [`Output`]s. A refused input changes
//! nothing. Goals are validated when they arrive and planned at most `plan.max_plan_rate_hz`
//! times a second: a goal arriving sooner waits in a single slot, where a later goal replaces
//! it (coalescing: memory stays bounded whatever the input rate).

use std::time::{Duration, Instant};

use cdmp::{Coupling, Integrator, Limits, NoCoupling};

use super::config::{Mode, NodeConfig};
use crate::ros::msgs::{
    JointLimits, JointState, JointTrajectory, LinkDistanceArray, MarkerArray, PointStamped, Time,
};
use cdmp::coupling::LinkDistance;
use cdmp::planning::{
    GoalSolver, LinkCouplingSource, NoLinkCoupling, Obstacles, PlanReport, PlanRequest, Planner,
};

use super::validate::{self, Rejected, F};
use crate::ros::convert;

/// Severity of a status, as `diagnostic_msgs/DiagnosticStatus.level`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Accepted as is.
    Ok = 0,
    /// Accepted with a change the user should know about (adjusted goal, coupling off...).
    Warn = 1,
    /// Rejected.
    Error = 2,
}

/// What one input did: published on `/cdmp/status`.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// The input topic, e.g. `/cdmp/goal`.
    pub input: &'static str,
    /// Severity.
    pub level: Level,
    /// One line: `accepted: ...` or `rejected: <reason naming field and value>`.
    pub message: String,
    /// Machine-readable details: `result`, `field`, `value`, `stamp`, ...
    pub values: Vec<(String, String)>,
}

impl Status {
    fn accepted(input: &'static str, level: Level, what: String, stamp: Option<&Time>) -> Self {
        let mut values = vec![("result".to_string(), "accepted".to_string())];
        if let Some(s) = stamp {
            values.push(("stamp".into(), stamp_text(s)));
        }
        Self {
            input,
            level,
            message: format!("accepted: {what}"),
            values,
        }
    }

    fn rejected(input: &'static str, r: &Rejected, stamp: Option<&Time>) -> Self {
        let mut values = vec![
            ("result".to_string(), "rejected".to_string()),
            ("field".to_string(), r.field.clone()),
            ("value".to_string(), r.value.clone()),
            ("reason".to_string(), r.reason.clone()),
        ];
        if let Some(s) = stamp {
            values.push(("stamp".into(), stamp_text(s)));
        }
        Self {
            input,
            level: Level::Error,
            message: format!("rejected: {}", r.reason),
            values,
        }
    }

    fn with(mut self, key: &str, value: impl ToString) -> Self {
        self.values.push((key.to_string(), value.to_string()));
        self
    }

    /// Value of `key` in `values`.
    #[cfg(test)]
    pub fn get(&self, key: &str) -> Option<&str> {
        self.values
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

fn stamp_text(t: &Time) -> String {
    format!("{}.{:09}", t.sec, t.nanosec)
}

/// What the node publishes in response to an input.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// On `/cdmp/status`.
    Status(Status),
    /// On `/cdmp/trajectory` (already checked against the active limits).
    Trajectory(JointTrajectory),
}

/// Input topic names.
pub mod topics {
    /// Joint goals.
    pub const GOAL: &str = "/cdmp/goal";
    /// Cartesian goals.
    pub const GOAL_POINT: &str = "/cdmp/goal_point";
    /// Obstacles.
    pub const OBSTACLES: &str = "/cdmp/obstacles";
    /// Limits.
    pub const LIMITS: &str = "/cdmp/limits";
    /// Measured state.
    pub const JOINT_STATES: &str = "/joint_states";
    /// Link distances.
    pub const LINK_DISTANCES: &str = "/cdmp/link_distances";
    /// Trajectories out.
    pub const TRAJECTORY: &str = "/cdmp/trajectory";
    /// Status out.
    pub const STATUS: &str = "/cdmp/status";
}

/// The status values of a plan report (`ee_final`, `link_distance_min_m`,
/// `link_distance_final_m`), as far as known.
fn report_values(r: &PlanReport) -> Vec<(String, String)> {
    let mut out = Vec::new();
    if let Some(p) = r.ee_final {
        out.push((
            "ee_final".into(),
            format!("[{:.4}, {:.4}, {:.4}]", p[0], p[1], p[2]),
        ));
    }
    if let Some(d) = r.link_distance_min_m {
        out.push(("link_distance_min_m".into(), format!("{d:.4}")));
    }
    if let Some(d) = r.link_distance_final_m {
        out.push(("link_distance_final_m".into(), format!("{d:.4}")));
    }
    out
}

/// Refuses Cartesian goals: the node config has no `[kinematics]` section.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoKinematics;

impl GoalSolver for NoKinematics {
    fn solve(&mut self, _: [f64; 3], _: &[f64], _: &Limits) -> cdmp::Result<Vec<f64>> {
        Err(cdmp::CdmpError::Unsupported {
            what: "a Cartesian goal".into(),
            reason: "the node config has no [kinematics] section (robot config with URDF and end effector)".into(),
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
}

/// A motion of the online mode: an integrator stepped with the wall clock.
struct OnlineMotion {
    it: Integrator,
    started: Instant,
    duration: f64,
    input: &'static str,
    stamp: Time,
    segments: u64,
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
    last_state_error: Option<(String, Instant)>,
    obstacles: Obstacles,
    distances: Option<(Vec<LinkDistance>, Instant)>,
    coupling_on: bool,
    pending: Option<PendingGoal>,
    last_plan: Option<Instant>,
    planner: Box<dyn Planner + Send>,
    solver: Box<dyn GoalSolver + Send>,
    /// Count of trajectories published.
    pub trajectories: u64,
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
            last_state_error: None,
            obstacles: Obstacles::new(),
            distances: None,
            coupling_on: false,
            pending: None,
            last_plan: None,
            planner,
            solver,
            trajectories: 0,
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
                    topics::JOINT_STATES,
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
                    topics::JOINT_STATES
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
                    topics::JOINT_STATES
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
                    topics::GOAL,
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
                        input: topics::GOAL,
                        positions: g.positions,
                        stamp: stamp.clone(),
                        note,
                    },
                    now,
                )
            }
            Err(r) => vec![Output::Status(Status::rejected(
                topics::GOAL,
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
                topics::GOAL_POINT,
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
                input: topics::GOAL_POINT,
                positions: q,
                stamp: stamp.clone(),
                note: format!("; IK for ({}, {}, {})", p[0], p[1], p[2]),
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
            out.extend(self.step_online(now));
        }
        out
    }

    /// The coupling of the online mode: the link term when distances are fresh and the build
    /// can compute it, else none.
    fn online_coupling(&mut self) -> Box<dyn Coupling + Send> {
        if self.coupling_on {
            if let Some((d, _)) = &self.distances {
                if let Some(c) = self.links.coupling(d) {
                    return c;
                }
            }
        }
        Box::new(NoCoupling)
    }

    /// Starts (or retargets) the online motion towards `goal`.
    fn start_online(
        &mut self,
        goal: &PendingGoal,
        start: &[f64],
        note: &str,
        now: Instant,
    ) -> Vec<Output> {
        let reject = |r: Rejected| {
            vec![Output::Status(Status::rejected(
                goal.input,
                &r,
                Some(&goal.stamp),
            ))]
        };
        if let Some(m) = &mut self.online {
            // a running motion is retargeted: the goal system moves the goal smoothly
            if let Err(e) = m.it.set_goal(&goal.positions) {
                return reject(Rejected {
                    field: "position".into(),
                    value: format!("{:?}", goal.positions),
                    reason: format!("cannot retarget the online motion: {e}"),
                });
            }
            m.duration = m.it.time() + self.cfg.plan.duration_s;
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
        let req = PlanRequest {
            start,
            goal: &goal.positions,
            limits: &self.limits,
            duration_s: self.cfg.plan.duration_s,
            dt_s: self.cfg.plan.dt_s,
            obstacles: &self.obstacles,
        };
        let it = match self.planner.integrator(&req) {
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
            started: now,
            duration: self.cfg.plan.duration_s,
            input: goal.input,
            stamp: goal.stamp.clone(),
            segments: 0,
        });
        let level = if !note.contains("pulled inside") {
            Level::Ok
        } else {
            Level::Warn
        };
        let st = Status::accepted(
            goal.input,
            level,
            format!(
                "online motion of {} s started, segments of {} s every {} s{note}",
                self.cfg.plan.duration_s, self.cfg.online.horizon_s, self.cfg.online.period_s
            ),
            Some(&goal.stamp),
        )
        .with("online", "start");
        let mut out = vec![Output::Status(st)];
        out.extend(self.step_online(now));
        out
    }

    /// Advances the online motion to `now` and streams the next segment (the last one at rest).
    fn step_online(&mut self, now: Instant) -> Vec<Output> {
        let mut coupling = self.online_coupling();
        let names = self.cfg.joints.names.clone();
        let dt = self.cfg.plan.dt_s;
        let horizon = self.cfg.online.horizon_s;
        let Some(m) = &mut self.online else {
            return Vec::new();
        };
        let elapsed = now.duration_since(m.started).as_secs_f64().min(m.duration);
        while m.it.time() + 0.5 * dt < elapsed {
            m.it.step(dt, coupling.as_mut());
        }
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
        for k in 0..=steps {
            let o = if k < steps {
                preview.step(dt, coupling.as_mut())
            } else {
                preview.current(coupling.as_mut())
            };
            times.push(k as f64 * dt);
            pos.extend_from_slice(o.y);
            vel.extend_from_slice(o.dy);
            acc.extend_from_slice(o.ddy);
        }
        let traj = convert::trajectory_segment(&names, &times, &pos, &vel, &acc, last);
        let (input, stamp) = (m.input, m.stamp.clone());
        m.segments += 1;
        let segments = m.segments;
        if let Err(e) = validate::check_segment(&traj, &names, &self.limits, last) {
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
        self.trajectories += 1;
        let mut out = vec![Output::Trajectory(traj)];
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
                .with("segments", segments),
            ));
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
        let goal_msg = JointState {
            name: self.names().to_vec(),
            position: goal.positions.clone(),
            ..Default::default()
        };
        if let Err(r) = validate::joint_goal(
            &goal_msg,
            self.names(),
            &start,
            &self.limits,
            self.cfg.plan.goal_policy,
        ) {
            return reject(r);
        }
        let mut note = goal.note.clone();
        for (dof, got, used) in &adj {
            note.push_str(&format!(
                "; measured start of {} = {got} pulled inside the limits to {used}",
                self.names()[*dof]
            ));
        }
        if self.cfg.node.mode == Mode::Online {
            return self.start_online(&goal, &start, &note, now);
        }
        let req = PlanRequest {
            start: &start,
            goal: &goal.positions,
            limits: &self.limits,
            duration_s: self.cfg.plan.duration_s,
            dt_s: self.cfg.plan.dt_s,
            obstacles: &self.obstacles,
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
        if let Err(e) = validate::check_trajectory(&traj, self.names(), &self.limits) {
            return reject(Rejected {
                field: "trajectory".into(),
                value: self.planner.name().into(),
                reason: format!("internal error, trajectory not published: {e}"),
            });
        }
        let plan_us = t_plan.elapsed().as_secs_f64() * 1e6;
        self.trajectories += 1;
        let n = self.names().len();
        let end = &traj.points[traj.points.len() - 1].positions;
        let final_error = end
            .iter()
            .zip(&goal.positions)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        debug_assert_eq!(end.len(), n);
        let level = if !note.contains("pulled inside") {
            Level::Ok
        } else {
            Level::Warn
        };
        let facts = report_values(&self.links.report(&plan, &self.obstacles));
        let status = Status::accepted(
            goal.input,
            level,
            format!(
                "planned {} points over {} s with {}{note}",
                traj.points.len(),
                self.cfg.plan.duration_s,
                self.planner.name()
            ),
            Some(&goal.stamp),
        )
        .with("points", traj.points.len())
        .with("final_error", format!("{final_error:.3e}"))
        .with("plan_us", format!("{plan_us:.0}"))
        .with("link_coupling", if coupled { "on" } else { "off" })
        .with("goal", format!("{:?}", goal.positions));
        let mut status = status;
        status.values.extend(facts);
        vec![Output::Trajectory(traj), Output::Status(status)]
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
                    Status::accepted(topics::LIMITS, level, what, Some(stamp))
                        .with("lower", format!("{:?}", self.limits.lower()))
                        .with("upper", format!("{:?}", self.limits.upper())),
                )]
            }
            Err(r) => vec![Output::Status(Status::rejected(
                topics::LIMITS,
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
                    Status::accepted(topics::OBSTACLES, level, what, stamp)
                        .with("obstacles", self.obstacles.len()),
                )]
            }
            Err(r) => vec![Output::Status(Status::rejected(
                topics::OBSTACLES,
                &r,
                stamp,
            ))],
        }
    }

    /// `/cdmp/link_distances`. Statuses only on refusal and when the coupling switches.
    pub fn on_link_distances(&mut self, msg: &LinkDistanceArray, now: Instant) -> Vec<Output> {
        match validate::link_distances(msg, self.cfg.inputs.max_coordinate_m) {
            Ok(d) => {
                self.distances = Some((d, now));
                self.update_coupling(now)
            }
            Err(r) => vec![Output::Status(Status::rejected(
                topics::LINK_DISTANCES,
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
            .is_some_and(|(_, t)| now.duration_since(*t).as_secs_f64() <= max);
        if fresh == self.coupling_on {
            return Vec::new();
        }
        self.coupling_on = fresh;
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
            Status::accepted(topics::LINK_DISTANCES, level, what, None)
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
mod tests {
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
            validate::check_segment(s, n.names(), &lim, false).expect("bounded");
        }
        let last = segs.last().expect("segments");
        validate::check_trajectory(last, n.names(), &lim).expect("final at rest");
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
}
