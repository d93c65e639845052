//! The skill interfaces of cdmp_msgs (`TeachSkill`, `ListSkills`, `DeleteSkill`, `SkillGoal`,
//! `ExecuteSkill`) and `std_srvs/SetBool` as serde structs in field order; the test compares them
//! field by field with `msgs_spec/cdmp_msgs`.

use serde::{Deserialize, Serialize};

use crate::ros::msgs::{JointState, JointTrajectory, PointStamped};

/// `cdmp_msgs/srv/TeachSkill` request.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TeachSkillRequest {
    /// Skill name, `[A-Za-z0-9_-]{1,64}`.
    pub name: String,
    /// The demonstration (empty points: the last recording).
    pub demonstration: JointTrajectory,
    /// Basis functions per joint (0: the node's `plan.n_basis`).
    pub n_basis: u32,
    /// Replace a skill of the same name.
    pub overwrite: bool,
}
impl ros2_client::Message for TeachSkillRequest {}

/// `cdmp_msgs/srv/TeachSkill` response.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TeachSkillResponse {
    /// Whether the skill was stored.
    pub success: bool,
    /// What happened, or why not.
    pub message: String,
    /// Imitation RMSE, max over the joints [rad].
    pub rmse_rad: f64,
    /// The stored file.
    pub skill_file: String,
}
impl ros2_client::Message for TeachSkillResponse {}

/// `cdmp_msgs/srv/ListSkills` request.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ListSkillsRequest {
    /// Only names starting with it.
    pub prefix: String,
}
impl ros2_client::Message for ListSkillsRequest {}

/// `cdmp_msgs/srv/ListSkills` response.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ListSkillsResponse {
    /// Sorted names (cut short to keep the reply small).
    pub names: Vec<String>,
    /// How many match.
    pub total: u32,
    /// A note (cut short, or empty).
    pub message: String,
}
impl ros2_client::Message for ListSkillsResponse {}

/// `cdmp_msgs/srv/DeleteSkill` request.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DeleteSkillRequest {
    /// The skill.
    pub name: String,
}
impl ros2_client::Message for DeleteSkillRequest {}

/// `cdmp_msgs/srv/DeleteSkill` response.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DeleteSkillResponse {
    /// Whether it was deleted.
    pub success: bool,
    /// What happened, or why not.
    pub message: String,
}
impl ros2_client::Message for DeleteSkillResponse {}

/// `std_srvs/srv/SetBool` request.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SetBoolRequest {
    /// true: start, false: stop.
    pub data: bool,
}
impl ros2_client::Message for SetBoolRequest {}

/// `std_srvs/srv/SetBool` response.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SetBoolResponse {
    /// Whether it was done.
    pub success: bool,
    /// What happened.
    pub message: String,
}
impl ros2_client::Message for SetBoolResponse {}

/// `cdmp_msgs/msg/SkillGoal`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SkillGoal {
    /// The library skill.
    pub skill: String,
    /// The named joints' goals.
    pub goal: JointState,
    /// Duration [s] (0: the demonstration's).
    pub duration_s: f64,
}
impl ros2_client::Message for SkillGoal {}

/// `cdmp_msgs/action/ExecuteSkill` goal.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ExecuteSkillGoal {
    /// The library skill.
    pub skill: String,
    /// The named joints' goals.
    pub goal: JointState,
    /// End-effector goal, used when `goal.name` is empty and its frame is set.
    pub goal_point: PointStamped,
    /// Duration [s] (0: the demonstration's).
    pub duration_s: f64,
}
impl ros2_client::Message for ExecuteSkillGoal {}

/// `cdmp_msgs/action/ExecuteSkill` result.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ExecuteSkillResult {
    /// Arrived within the tolerance.
    pub success: bool,
    /// What happened.
    pub message: String,
    /// Largest measured joint error at the end [rad].
    pub final_error_rad: f64,
    /// End-effector error at the end, for a point goal [m].
    pub ee_error_m: f64,
    /// Points of the published plan.
    pub points: u32,
}
impl ros2_client::Message for ExecuteSkillResult {}

/// `cdmp_msgs/action/ExecuteSkill` feedback.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ExecuteSkillFeedback {
    /// Phase, 0..1.
    pub progress: f64,
    /// Largest measured joint distance to the goal [rad].
    pub distance_to_goal_rad: f64,
}
impl ros2_client::Message for ExecuteSkillFeedback {}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_reflection::{ContainerFormat, Format, Named, Samples, Tracer, TracerConfig};
    use std::path::PathBuf;

    fn spec(kind: &str, name: &str) -> Vec<Vec<(String, String)>> {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../msgs_spec/cdmp_msgs")
            .join(kind)
            .join(format!("{name}.{kind}"));
        let text = std::fs::read_to_string(&p).expect("spec file");
        text.split("\n---")
            .map(|part| {
                part.lines()
                    .map(|l| l.split('#').next().unwrap_or("").trim())
                    .filter(|l| !l.is_empty() && !l.contains('='))
                    .map(|l| {
                        let mut it = l.split_whitespace();
                        let ty = it.next().unwrap_or_default();
                        let ty = ty.rsplit('/').next().unwrap_or(ty).to_string();
                        (it.next().unwrap_or_default().to_string(), ty)
                    })
                    .collect()
            })
            .collect()
    }

    fn ros_type(f: &Format) -> String {
        match f {
            Format::Bool => "bool".into(),
            Format::U32 => "uint32".into(),
            Format::F64 => "float64".into(),
            Format::Str => "string".into(),
            Format::Seq(inner) => format!("{}[]", ros_type(inner)),
            Format::TypeName(n) => n.clone(),
            other => format!("unsupported {other:?}"),
        }
    }

    fn fields<'de, T: Deserialize<'de>>(samples: &'de Samples) -> Vec<(String, String)> {
        let mut tracer = Tracer::new(TracerConfig::default());
        let name = match tracer.trace_type::<T>(samples) {
            Ok((Format::TypeName(n), _)) => n,
            _ => panic!("not a named struct"),
        };
        let registry = tracer.registry().expect("registry");
        match &registry[&name] {
            ContainerFormat::Struct(f) => f
                .iter()
                .map(|Named { name, value }| (name.clone(), ros_type(value)))
                .collect(),
            other => panic!("{name}: {other:?}"),
        }
    }

    #[test]
    fn skill_interfaces_match_msgs_spec() {
        let s = Samples::new();
        let teach = spec("srv", "TeachSkill");
        assert_eq!(teach[0], fields::<TeachSkillRequest>(&s));
        assert_eq!(teach[1], fields::<TeachSkillResponse>(&s));
        let list = spec("srv", "ListSkills");
        assert_eq!(list[0], fields::<ListSkillsRequest>(&s));
        assert_eq!(list[1], fields::<ListSkillsResponse>(&s));
        let del = spec("srv", "DeleteSkill");
        assert_eq!(del[0], fields::<DeleteSkillRequest>(&s));
        assert_eq!(del[1], fields::<DeleteSkillResponse>(&s));
        assert_eq!(spec("msg", "SkillGoal")[0], fields::<SkillGoal>(&s));
        let exec = spec("action", "ExecuteSkill");
        assert_eq!(exec.len(), 3);
        assert_eq!(exec[0], fields::<ExecuteSkillGoal>(&s));
        assert_eq!(exec[1], fields::<ExecuteSkillResult>(&s));
        assert_eq!(exec[2], fields::<ExecuteSkillFeedback>(&s));
    }
}
