//! The node's logic without DDS: inputs in, statuses and trajectories out.
//!
//! [`NodeState`] holds the last good state (measured joints, active limits, obstacles, link
//! distances) and reacts to each input with a list of [`Output`]s. A refused input changes
//! nothing. Goals are validated when they arrive and planned at most `plan.max_plan_rate_hz`
//! times a second: a goal arriving sooner waits in a single slot, where a later goal replaces
//! it (coalescing: memory stays bounded whatever the input rate).
//!
//! One `impl NodeState` per input, each in its file: the measurements (`/joint_states`,
//! `/cdmp/link_distances`) in `measured.rs`, the goals in `goals.rs`, the limits and obstacles
//! in `constraints.rs`, the plan loop in `plan.rs`, the online mode in `online.rs`; the statuses
//! in `status.rs`, the topic names in `topics.rs`. Here: the state itself and its settings.

mod constraints;
mod goals;
mod lead;
mod measured;
mod online;
mod plan;
mod reference;
mod samples;
mod skill;
mod status;
mod stop;
mod topics;

pub use status::{Level, NoKinematics, Output, Status};
pub use topics::Topics;

use std::time::Instant;

use cdmp::coupling::LinkDistance;
use cdmp::planning::{GoalSolver, LinkCouplingSource, NoLinkCoupling, Obstacles, Planner};
use cdmp::{Integrator, Limits};

use super::config::NodeConfig;
use crate::ros::msgs::Time;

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
    /// Instant of the integrator's time 0.
    started: Instant,
    /// The couplings of the last segment's steps, in order ([`online`]'s exact splices).
    replay: std::collections::VecDeque<Vec<f64>>,
    /// Steps taken beyond the last streamed segment (late calls), with the live coupling.
    late_steps: u64,
    /// Whether the motion continues a reference (its first segment then repeats that
    /// reference's points up to the splice, as every later segment does).
    continues: bool,
    /// The joint goal (for a re-plan from the measured state).
    goal: Vec<f64>,
    /// Times the motion was re-planned from the measured state (the arm left the reference).
    replans: u64,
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

/// Published trajectories kept for [`NodeState::reference_at`] (over half a second of online
/// segments at 50 Hz).
const REFERENCE_HISTORY: usize = 32;

/// Nanoseconds of a stamp (0 for the zero stamp).
fn stamp_ns(t: &Time) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

/// The node's state and logic.
pub struct NodeState {
    online: Option<OnlineMotion>,
    /// The last few published trajectories, newest last: the newest is what the controller
    /// follows (the next motion continues it); the others say where the reference was at the
    /// instant a measured sample is compared at.
    reference_history: std::collections::VecDeque<reference::Published>,
    links: Box<dyn LinkCouplingSource + Send>,
    has_link_coupling: bool,
    cfg: NodeConfig,
    hard: Limits,
    limits: Limits,
    state: Option<(Vec<f64>, Instant)>,
    /// When the latest measured state was measured (its stamp on the node's clock, its arrival
    /// when unstamped): where the reference is compared with it.
    state_measured_at: Option<Instant>,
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
    /// The largest recent delivery delay of `/joint_states` (the splice lead, [`lead`]).
    delay: lead::DelayPeak,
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
            reference_history: std::collections::VecDeque::with_capacity(REFERENCE_HISTORY),
            links: Box::new(NoLinkCoupling),
            has_link_coupling: false,
            limits: hard.clone(),
            hard,
            cfg,
            state: None,
            state_measured_at: None,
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
            delay: lead::DelayPeak::default(),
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

    /// The node's instant of the ROS time (system clock) `ns` [ns] (`None` when out of range).
    fn instant_of_stamp(&self, ns: i64) -> Option<Instant> {
        let stamp =
            std::time::UNIX_EPOCH + std::time::Duration::from_nanos(u64::try_from(ns).ok()?);
        match stamp.duration_since(self.epoch.1) {
            Ok(d) => self.epoch.0.checked_add(d),
            Err(e) => self.epoch.0.checked_sub(e.duration()),
        }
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

    /// Puts the running reference's points from [`reference::PREFIX_BACK_S`] before `now` up to
    /// `at` in front of `traj` (whose first point is due at `at`; see
    /// [`reference::Published::prefix`]); returns the instant of the new first point (`at`
    /// when nothing is running).
    fn take_over(
        &self,
        traj: &mut crate::ros::msgs::JointTrajectory,
        now: Instant,
        at: Instant,
    ) -> Instant {
        match self.published() {
            Some(p) => reference::with_prefix(traj, at, p.prefix(reference::prefix_from(now), at)),
            None => at,
        }
    }

    /// The last trajectory published (what the controller follows), if any.
    fn published(&self) -> Option<&reference::Published> {
        self.reference_history.back()
    }

    /// Records `p` as the reference the controller now follows.
    fn publish_reference(&mut self, p: reference::Published) {
        if self.reference_history.len() == REFERENCE_HISTORY {
            self.reference_history.pop_front();
        }
        self.reference_history.push_back(p);
    }

    /// The reference position at `at`: from the newest published trajectory that had started
    /// by then (`None` before the first one).
    fn reference_at(&self, at: Instant) -> Option<&[f64]> {
        self.reference_history
            .iter()
            .rev()
            .find(|p| p.start_instant() <= at)
            .map(|p| p.position_at(at))
    }

    fn names(&self) -> &[String] {
        &self.cfg.joints.names
    }

    /// The active limits.
    #[cfg(test)]
    pub fn limits(&self) -> &Limits {
        &self.limits
    }
}

#[cfg(test)]
mod continuity_tests;
#[cfg(test)]
mod tests;
