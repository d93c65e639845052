//! The hooks of the skill library (`crate::skills`) into the node's state: what teaching needs
//! (joints, active limits, measured state, pull-inside margin), a skill goal composed and
//! validated like `/cdmp/goal`, and the execution of a skill through the plan loop (the start
//! policy, the handover of a running reference, the current obstacles, the final check).

use std::time::Instant;

use cdmp::planning::Planner;
use cdmp::{BoundaryPolicy, Limits};

use super::{NodeState, Output, PendingGoal};
use crate::node::validate::{self, Rejected, F};
use crate::ros::msgs::{JointState, PointStamped};

impl NodeState {
    /// The node's joints, in order.
    pub(crate) fn joint_names(&self) -> &[String] {
        self.names()
    }

    /// The active limits.
    pub(crate) fn active_limits(&self) -> &Limits {
        &self.limits
    }

    /// The measured joint positions, refused when missing or older than the node accepts.
    pub(crate) fn measured_positions(&self, now: Instant) -> Result<Vec<f64>, Rejected> {
        self.fresh_state(now)
    }

    /// The pull-inside margin of the start policy, a fraction of the half range (0.001 when the
    /// policy rejects).
    pub(crate) fn pull_margin(&self) -> f64 {
        match self.cfg.plan.start_policy {
            BoundaryPolicy::PullInside { margin } => margin,
            BoundaryPolicy::Reject => 1e-3,
        }
    }

    /// The joint goal of a skill execution: `base` (the skill's goal for the joints it moves,
    /// the measured position for the others) with the joints `msg` names replaced, validated
    /// like `/cdmp/goal` (names, values, the goal policy); `note` lists goals pulled inside.
    pub(crate) fn skill_joint_goal(
        &self,
        msg: &JointState,
        base: &[f64],
    ) -> Result<(Vec<f64>, String), Rejected> {
        if msg.name.is_empty() && msg.position.is_empty() {
            validate::goal_still_inside(base, self.names(), &self.limits)?;
            return Ok((base.to_vec(), String::new()));
        }
        let g = validate::joint_goal(
            msg,
            self.names(),
            base,
            &self.limits,
            self.cfg.plan.goal_policy,
        )?;
        let mut note = String::new();
        for (dof, got, used) in &g.adjusted {
            note.push_str(&format!(
                "; goal of {} = {} pulled inside the limits to {}",
                self.names()[*dof],
                F(*got),
                used
            ));
        }
        Ok((g.positions, note))
    }

    /// The joint goal of a Cartesian skill goal: IK from the measured state, strictly inside the
    /// active limits.
    pub(crate) fn skill_point_goal(
        &mut self,
        msg: &PointStamped,
        now: Instant,
    ) -> Result<([f64; 3], Vec<f64>), Rejected> {
        let p = validate::goal_point(
            msg,
            &self.cfg.inputs.frames,
            self.cfg.inputs.max_coordinate_m,
        )?;
        let start = self.fresh_state(now)?;
        let q = self
            .solver
            .solve(p, &start, &self.limits)
            .map_err(|e| Rejected {
                field: "goal_point.point".into(),
                value: format!("({}, {}, {})", p[0], p[1], p[2]),
                reason: format!(
                    "point ({}, {}, {}) has no joint solution: {e}",
                    p[0], p[1], p[2]
                ),
            })?;
        Ok((p, q))
    }

    /// Plans `goal` with `planner` over `duration_s` at once, through the plan loop (plan mode:
    /// one trajectory; online mode: a streamed motion), as a goal of `input` would be; the
    /// node's own planner and duration are back in place afterwards. A goal waiting in the
    /// coalescing slot is superseded.
    pub(crate) fn execute_planner(
        &mut self,
        planner: Box<dyn Planner + Send>,
        goal: Vec<f64>,
        duration_s: f64,
        input: &'static str,
        note: String,
        now: Instant,
    ) -> Vec<Output> {
        let own = std::mem::replace(&mut self.planner, planner);
        let own_duration = std::mem::replace(&mut self.cfg.plan.duration_s, duration_s);
        self.pending = Some(PendingGoal {
            input,
            positions: goal,
            stamp: Default::default(),
            note,
            adjusted: false,
        });
        let out = self.plan_pending(now);
        self.planner = own;
        self.cfg.plan.duration_s = own_duration;
        out
    }
}
