//! What every motion respects besides the hardware limits: the active limits (`/cdmp/limits`),
//! the velocity and acceleration limits, and the obstacles (`/cdmp/obstacles`).

use std::time::Instant;

use super::{Level, NodeState, Output, Status};
use crate::node::config::Mode;
use crate::node::validate;
use crate::ros::msgs::{JointLimits, MarkerArray};

impl NodeState {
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
                // a running motion was planned under the old limits: it ramps down
                let stop = self.stop_motion(now, self.topics.limits, "new limits");
                if !stop.is_empty() {
                    what.push_str("; the running motion ramps down to rest (send the goal again)");
                }
                if state.is_none() {
                    what.push_str(" (no measured state yet: not checked against it)");
                }
                let level = if state.is_none() {
                    Level::Warn
                } else {
                    Level::Ok
                };
                let mut out = vec![Output::Status(
                    Status::accepted(self.topics.limits, level, what, Some(stamp))
                        .with("lower", format!("{:?}", self.limits.lower()))
                        .with("upper", format!("{:?}", self.limits.upper())),
                )];
                out.extend(stop);
                out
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
}
