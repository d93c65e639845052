//! What the node answers: statuses (with their levels and values) and trajectories.

use cdmp::planning::{GoalSolver, PlanReport};
use cdmp::Limits;

use crate::node::validate::Rejected;
use crate::ros::msgs::{JointTrajectory, Time};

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
    /// Run-time parameter changes (`input` = `parameters`).
    pub fn parameters(what: String) -> Self {
        Self::accepted("parameters", Level::Ok, what, None)
    }

    pub(super) fn accepted(
        input: &'static str,
        level: Level,
        what: String,
        stamp: Option<&Time>,
    ) -> Self {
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

    pub(super) fn rejected(input: &'static str, r: &Rejected, stamp: Option<&Time>) -> Self {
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

    pub(super) fn with(mut self, key: &str, value: impl ToString) -> Self {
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

/// The status values of a plan report (`ee_final`, `link_distance_min_m`,
/// `link_distance_final_m`), as far as known.
pub(super) fn report_values(r: &PlanReport) -> Vec<(String, String)> {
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
