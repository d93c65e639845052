//! The goals: `/cdmp/goal` (joint positions) and `/cdmp/goal_point` (a point, solved for a joint
//! goal), validated on arrival and queued in the single slot of the plan loop (a later goal
//! replaces a waiting one).

use std::time::Instant;

use super::{Level, NodeState, Output, PendingGoal, Status};
use crate::node::validate::{self, Rejected, F};
use crate::ros::msgs::{JointState, PointStamped};

impl NodeState {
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
}
