//! Message types of the node: re-exports of the standard ROS 2 messages it uses, and serde
//! structs for the cdmp_msgs interface package (`msgs_spec/cdmp_msgs`).
//!
//! A ROS 2 message is a serde struct with its fields in `.msg` order (CDR serialisation follows the
//! field order). The test at the bottom parses every `.msg` and `.srv` file of msgs_spec and
//! compares it, field by field, with the serde structure of these types, so the two cannot drift.

use ros2_client::MessageTypeName;
use serde::{Deserialize, Serialize};

pub use ros2_interfaces_jazzy_serde::builtin_interfaces::msg::{Duration, Time};
pub use ros2_interfaces_jazzy_serde::diagnostic_msgs::msg::{
    DiagnosticArray, DiagnosticStatus, KeyValue,
};
pub use ros2_interfaces_jazzy_serde::geometry_msgs::msg::{Point, PointStamped, Vector3};
pub use ros2_interfaces_jazzy_serde::sensor_msgs::msg::JointState;
pub use ros2_interfaces_jazzy_serde::std_msgs::msg::Header;
pub use ros2_interfaces_jazzy_serde::trajectory_msgs::msg::{
    JointTrajectory, JointTrajectoryPoint,
};
pub use ros2_interfaces_jazzy_serde::visualization_msgs::msg::{Marker, MarkerArray};

/// `cdmp_msgs/msg/JointLimits`: per-joint position bounds for the CDMP transform.
/// `std_msgs/Empty` as ROS 2 serialises it (one placeholder byte: an IDL struct needs a
/// member).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Empty {
    /// The placeholder (`structure_needs_at_least_one_member`).
    pub structure_needs_at_least_one_member: u8,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointLimits {
    /// Stamp and frame (frame unused).
    pub header: Header,
    /// Joint names, length `n`.
    pub name: Vec<String>,
    /// Lower bounds [rad], length `n`.
    pub lower: Vec<f64>,
    /// Upper bounds [rad], length `n`.
    pub upper: Vec<f64>,
}
impl ros2_client::Message for JointLimits {}

/// `cdmp_msgs/msg/LinkDistance`: closest points between one link and one obstacle.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LinkDistance {
    /// URDF link name.
    pub link_name: String,
    /// `"<marker ns>/<marker id>"` of the obstacle.
    pub obstacle_id: String,
    /// Signed distance [m]; negative = penetration.
    pub distance: f64,
    /// Closest point on the link, world frame [m].
    pub point_on_link: Point,
    /// The same point in the link frame [m].
    pub point_on_link_local: Point,
    /// Closest point on the obstacle, world frame [m].
    pub point_on_obstacle: Point,
    /// Unit vector, world frame, from the obstacle towards the link.
    pub normal: Vector3,
}
impl ros2_client::Message for LinkDistance {}

/// `cdmp_msgs/msg/LinkDistanceArray`: all link-obstacle closest points at one instant.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LinkDistanceArray {
    /// Simulation time and `frame_id = "world"`.
    pub header: Header,
    /// One entry per (link, obstacle) pair.
    pub distances: Vec<LinkDistance>,
}
impl ros2_client::Message for LinkDistanceArray {}

/// `cdmp_msgs/msg/LearningProgress`: per-update cost statistics of PI².
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LearningProgress {
    /// Stamp of the update.
    pub header: Header,
    /// Task name.
    pub task: String,
    /// Seed of the run.
    pub seed: u64,
    /// 1-based index of the update just finished.
    pub update: u32,
    /// Number of updates requested.
    pub updates_total: u32,
    /// Exploratory rollouts executed so far.
    pub rollouts_done: u32,
    /// Mean cost over the rollouts of this update.
    pub cost_mean: f64,
    /// Standard deviation of those costs.
    pub cost_std: f64,
    /// Smallest of those costs.
    pub cost_min: f64,
    /// Cost of the noise-free rollout of the updated policy (NaN if not evaluated).
    pub eval_cost: f64,
    /// Task outcome of that rollout.
    pub eval_success: bool,
    /// Exploration standard deviation used in this update.
    pub noise_std: f64,
}
impl ros2_client::Message for LearningProgress {}

/// Request of `cdmp_msgs/srv/LearnPI2`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LearnPI2Request {
    /// Task name from the node's config.
    pub task: String,
    /// Number of PI² updates.
    pub updates: u32,
    /// Rollouts per update (K).
    pub rollouts_per_update: u32,
    /// Initial exploration std in exogenous space (0 = config default).
    pub noise_std: f64,
    /// Multiplicative decay per update in (0, 1] (0 = config default).
    pub noise_decay: f64,
    /// `"per_rollout"` (default) or `"per_step"`.
    pub noise_mode: String,
    /// Seed of the run.
    pub seed: u64,
    /// A library skill as the initial policy (empty: the task's own).
    pub from_skill: String,
    /// The learned skill's library name (empty: `<task>_seed<S>[_from_<from_skill>]`).
    pub skill_name: String,
}
impl ros2_client::Message for LearnPI2Request {}

/// Response of `cdmp_msgs/srv/LearnPI2`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LearnPI2Response {
    /// False when the request was rejected or learning failed.
    pub success: bool,
    /// Reason on failure.
    pub message: String,
    /// Total cost of every exploratory rollout, in order.
    pub rollout_costs: Vec<f64>,
    /// Noise-free cost after each update.
    pub eval_costs: Vec<f64>,
    /// 1-based index of the first successful rollout, -1 if none.
    pub first_success_rollout: i32,
    /// The learned, bounded trajectory.
    pub trajectory: JointTrajectory,
    /// Where the learned primitive was saved.
    pub skill_file: String,
    /// The library skill it was stored as (empty if not).
    pub library_skill: String,
}
impl ros2_client::Message for LearnPI2Response {}

/// Request of `cdmp_msgs/srv/ExecuteRollout` (served by the bridge).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ExecuteRolloutRequest {
    /// Scene name from the bridge's config.
    pub scene: String,
    /// The trajectory to execute; point 0 is the start state.
    pub trajectory: JointTrajectory,
    /// Time to keep simulating after the last point [s].
    pub settle_time: f64,
    /// Report every k-th physics step (0 or 1 = every step).
    pub sample_stride: u32,
    /// Release the held ball at the end of the trajectory.
    pub release_ball: bool,
}
impl ros2_client::Message for ExecuteRolloutRequest {}

/// Response of `cdmp_msgs/srv/ExecuteRollout`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ExecuteRolloutResponse {
    /// False: the request was rejected (see `message`).
    pub success: bool,
    /// Reason on failure.
    pub message: String,
    /// Period of the per-sample arrays [s].
    pub dt: f64,
    /// Names of the active joints.
    pub joint_names: Vec<String>,
    /// Per sample: `tau^T tau` of the active joints.
    pub torque_sq: Vec<f64>,
    /// Per sample: `qdd^T qdd` of the active joints.
    pub qdd_sq: Vec<f64>,
    /// Per sample, row-major `[sample][joint]`: measured positions [rad].
    pub positions: Vec<f64>,
    /// Per sample: end-effector position, world frame [m].
    pub ee_path: Vec<Point>,
    /// Smallest link-obstacle distance over the run [m].
    pub min_link_distance: f64,
    /// Task outcome.
    pub task_success: bool,
    /// Final ball position.
    pub ball_final: Point,
    /// Samples where a measured position left the CDMP limits.
    pub limit_violations: u32,
    /// Largest limit violation [rad].
    pub max_limit_violation: f64,
    /// Tracking RMSE [rad].
    pub tracking_rmse: f64,
    /// Simulated time [s].
    pub sim_time: f64,
    /// Elapsed wall time [s].
    pub wall_time: f64,
}
impl ros2_client::Message for ExecuteRolloutResponse {}

/// ROS type names of the topics of the node.
pub mod type_names {
    use super::MessageTypeName;

    /// `std_msgs/Empty`.
    pub fn empty() -> MessageTypeName {
        MessageTypeName::new("std_msgs", "Empty")
    }
    /// `sensor_msgs/JointState`.
    pub fn joint_state() -> MessageTypeName {
        MessageTypeName::new("sensor_msgs", "JointState")
    }
    /// `geometry_msgs/PointStamped`.
    pub fn point_stamped() -> MessageTypeName {
        MessageTypeName::new("geometry_msgs", "PointStamped")
    }
    /// `visualization_msgs/MarkerArray`.
    pub fn marker_array() -> MessageTypeName {
        MessageTypeName::new("visualization_msgs", "MarkerArray")
    }
    /// `cdmp_msgs/JointLimits`.
    pub fn joint_limits() -> MessageTypeName {
        MessageTypeName::new("cdmp_msgs", "JointLimits")
    }
    /// `cdmp_msgs/LinkDistanceArray`.
    pub fn link_distance_array() -> MessageTypeName {
        MessageTypeName::new("cdmp_msgs", "LinkDistanceArray")
    }
    /// `trajectory_msgs/JointTrajectory`.
    pub fn joint_trajectory() -> MessageTypeName {
        MessageTypeName::new("trajectory_msgs", "JointTrajectory")
    }
    /// `diagnostic_msgs/DiagnosticArray`.
    pub fn diagnostic_array() -> MessageTypeName {
        MessageTypeName::new("diagnostic_msgs", "DiagnosticArray")
    }
}

#[cfg(test)]
mod tests {
    //! Parity of the serde structs with msgs_spec/cdmp_msgs, traced with serde-reflection.
    use super::*;
    use serde_reflection::{
        ContainerFormat, Format, Named, Registry, Samples, Tracer, TracerConfig,
    };
    use std::path::PathBuf;

    fn spec_dir() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../msgs_spec/cdmp_msgs")
    }

    /// `(name, type)` of every field of a `.msg` text (or one half of a `.srv`), comments,
    /// constants and blank lines skipped.
    fn parse_fields(text: &str) -> Vec<(String, String)> {
        text.lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .filter(|l| !l.is_empty() && !l.contains('='))
            .map(|l| {
                let mut it = l.split_whitespace();
                let ty = it.next().unwrap_or_default().to_string();
                let name = it.next().unwrap_or_default().to_string();
                (name, ty)
            })
            .collect()
    }

    /// The ROS type of a traced serde format, as written in a `.msg` (packages dropped).
    fn ros_type(f: &Format) -> String {
        match f {
            Format::Bool => "bool".into(),
            Format::I8 => "int8".into(),
            Format::I16 => "int16".into(),
            Format::I32 => "int32".into(),
            Format::I64 => "int64".into(),
            Format::U8 => "uint8".into(),
            Format::U16 => "uint16".into(),
            Format::U32 => "uint32".into(),
            Format::U64 => "uint64".into(),
            Format::F32 => "float32".into(),
            Format::F64 => "float64".into(),
            Format::Str => "string".into(),
            Format::Seq(inner) => format!("{}[]", ros_type(inner)),
            Format::TypeName(n) => n.clone(),
            other => format!("unsupported {other:?}"),
        }
    }

    /// Drops the package of `pkg/Type` (and of `pkg/Type[]`).
    fn strip_pkg(ty: &str) -> String {
        ty.rsplit('/').next().unwrap_or(ty).to_string()
    }

    /// Name under which `T` is registered by `tracer`.
    fn trace<'de, T: Deserialize<'de>>(tracer: &mut Tracer, samples: &'de Samples) -> String {
        match tracer.trace_type::<T>(samples) {
            Ok((Format::TypeName(n), _)) => n,
            Ok((other, _)) => panic!("not a named struct: {other:?}"),
            Err(e) => panic!("tracing failed: {e}"),
        }
    }

    /// `(field, ROS type)` of the struct `name` in `registry`.
    fn fields_of(registry: &Registry, name: &str) -> Vec<(String, String)> {
        match &registry[name] {
            ContainerFormat::Struct(fields) => fields
                .iter()
                .map(|Named { name, value }| (name.clone(), ros_type(value)))
                .collect(),
            other => panic!("{name} is not a struct: {other:?}"),
        }
    }

    fn compare(what: &str, spec: Vec<(String, String)>, rust: Vec<(String, String)>) {
        let spec: Vec<(String, String)> =
            spec.into_iter().map(|(n, t)| (n, strip_pkg(&t))).collect();
        assert_eq!(
            spec, rust,
            "{what}: fields of msgs_spec (left) and of the Rust struct (right) differ"
        );
    }

    fn msg_file(name: &str) -> String {
        std::fs::read_to_string(spec_dir().join("msg").join(format!("{name}.msg")))
            .expect("msg file readable")
    }

    fn srv_file(name: &str) -> (String, String) {
        let text = std::fs::read_to_string(spec_dir().join("srv").join(format!("{name}.srv")))
            .expect("srv file readable");
        let mut parts = text.splitn(2, "\n---");
        let req = parts.next().unwrap_or_default().to_string();
        let resp = parts.next().expect("srv has a --- separator").to_string();
        (req, resp)
    }

    #[test]
    fn cdmp_msgs_match_msgs_spec() {
        let samples = Samples::new();
        let mut tracer = Tracer::new(TracerConfig::default());
        let traced = [
            trace::<JointLimits>(&mut tracer, &samples),
            trace::<LinkDistance>(&mut tracer, &samples),
            trace::<LinkDistanceArray>(&mut tracer, &samples),
            trace::<LearningProgress>(&mut tracer, &samples),
            trace::<LearnPI2Request>(&mut tracer, &samples),
            trace::<LearnPI2Response>(&mut tracer, &samples),
            trace::<ExecuteRolloutRequest>(&mut tracer, &samples),
            trace::<ExecuteRolloutResponse>(&mut tracer, &samples),
        ];
        let registry = tracer.registry().expect("complete registry");
        let (learn_req, learn_resp) = srv_file("LearnPI2");
        let (exec_req, exec_resp) = srv_file("ExecuteRollout");
        let spec = [
            msg_file("JointLimits"),
            msg_file("LinkDistance"),
            msg_file("LinkDistanceArray"),
            msg_file("LearningProgress"),
            learn_req,
            learn_resp,
            exec_req,
            exec_resp,
        ];
        for (name, text) in traced.iter().zip(&spec) {
            compare(name, parse_fields(text), fields_of(&registry, name));
        }
    }

    #[test]
    fn the_learn_action_matches_msgs_spec() {
        use crate::learn::action::{LearnPI2Feedback, LearnPI2Goal, LearnPI2Result};
        let samples = Samples::new();
        let mut tracer = Tracer::new(TracerConfig::default());
        let traced = [
            trace::<LearnPI2Goal>(&mut tracer, &samples),
            trace::<LearnPI2Result>(&mut tracer, &samples),
            trace::<LearnPI2Feedback>(&mut tracer, &samples),
        ];
        let registry = tracer.registry().expect("complete registry");
        let text = std::fs::read_to_string(spec_dir().join("action/LearnPI2.action"))
            .expect("action file readable");
        let parts: Vec<&str> = text.split("\n---").collect();
        assert_eq!(parts.len(), 3, "goal, result, feedback");
        for (name, part) in traced.iter().zip(parts) {
            compare(name, parse_fields(part), fields_of(&registry, name));
        }
    }

    #[test]
    fn every_spec_file_is_covered() {
        let mut names: Vec<String> = ["msg", "srv", "action"]
            .iter()
            .flat_map(|d| std::fs::read_dir(spec_dir().join(d)).expect("spec dir"))
            .map(|e| {
                e.expect("dir entry")
                    .file_name()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        names.sort();
        assert_eq!(
            names,
            [
                "DeleteSkill.srv",
                "ExecuteRollout.srv",
                "ExecuteSkill.action",
                "JointLimits.msg",
                "LearnPI2.action",
                "LearnPI2.srv",
                "LearningProgress.msg",
                "LinkDistance.msg",
                "LinkDistanceArray.msg",
                "ListSkills.srv",
                "SkillGoal.msg",
                "TeachSkill.srv",
            ],
            "a cdmp_msgs file was added or removed: add its Rust struct and parity check (skill interfaces: skills/msgs.rs)"
        );
    }

    #[test]
    fn parser_reads_fields_and_skips_comments() {
        let f = parse_fields("# c\nstd_msgs/Header header\nfloat64[] lower   # x\nint32 A=1\n\n");
        assert_eq!(
            f,
            vec![
                ("header".to_string(), "std_msgs/Header".to_string()),
                ("lower".to_string(), "float64[]".to_string())
            ]
        );
    }
}
