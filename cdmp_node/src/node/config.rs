//! Configuration of the node (`config/node.toml`), validated once at start.
//!
//! Every check names the key and the value it refuses, e.g.
//! `joints.lower[2] (torso_yaw) = 1 must be < joints.upper[2] = 0.5`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _, Result};
use cdmp::{BoundaryPolicy, Limits};
use serde::{Deserialize, Serialize};

/// Execution mode of the node (DESIGN.md section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Integrate the whole CDMP and publish one trajectory per goal.
    #[default]
    Plan,
    /// Integrate in real time and stream short trajectories (coupling from the latest link
    /// distances).
    Online,
}

/// The whole node configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeConfig {
    /// Node name, namespace and mode.
    pub node: NodeSection,
    /// The active joints and their limits.
    #[serde(default)]
    pub joints: JointsSection,
    /// Planning parameters.
    pub plan: PlanSection,
    /// Input checks.
    #[serde(default)]
    pub inputs: InputsSection,
    /// Online mode parameters.
    #[serde(default)]
    pub online: OnlineSection,
    /// What the published trajectories carry.
    #[serde(default)]
    pub output: OutputSection,
    /// The skill library and its executions ([`crate::skills`]).
    #[serde(default)]
    pub skills: crate::skills::SkillsSection,
    /// The kinematic model (IK of Cartesian goals); absent = Cartesian goals are refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kinematics: Option<KinematicsSection>,
}

/// The fields of every published trajectory point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum OutputFields {
    /// Positions, velocities and accelerations (the default).
    #[default]
    PositionsVelocitiesAccelerations,
    /// Positions and velocities only (e.g. a `joint_trajectory_controller` whose
    /// `allow_integration_in_goal_trajectories` or interfaces want no accelerations).
    PositionsVelocities,
}

/// `[output]`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    /// The fields of each point.
    pub fields: OutputFields,
}

/// `[kinematics]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinematicsSection {
    /// The robot config (config/robot.toml: URDF, placement, active joints, end effector);
    /// relative to the directory of the node config.
    pub robot: PathBuf,
    /// Accepted IK residual [m].
    #[serde(default = "default_ik_tolerance")]
    pub ik_tolerance_m: f64,
    /// Factor on the link field strength of `[coupling]` in the robot config (plan mode).
    #[serde(default = "default_factor")]
    pub link_field_factor: f64,
    /// Capsule models of links, for link-obstacle distances in plan mode (from the obstacles of
    /// `/cdmp/obstacles`); none = plan mode without link coupling.
    #[serde(default)]
    pub capsules: Vec<CapsuleSpec>,
}

/// `[[kinematics.capsules]]`: a link modelled as a capsule between the origins of two frames.
pub use cdmp::planning::CapsuleSpec;

fn default_factor() -> f64 {
    1.0
}

fn default_ik_tolerance() -> f64 {
    1e-4
}

/// `[node]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeSection {
    /// ROS node name.
    #[serde(default = "default_name")]
    pub name: String,
    /// ROS namespace of the node: every topic and service name of the node is relative to it
    /// (`goal` is `<namespace>/goal`); `--ros-args -r __ns:=/ns` overrides it.
    #[serde(default = "default_namespace")]
    pub namespace: String,
    /// Remap rules `from:=to`, applied after those of `--ros-args -r` (the first match wins,
    /// so the command line wins), e.g. `"joint_states:=/joint_states"`.
    #[serde(default)]
    pub remaps: Vec<String>,
    /// Plan or online.
    #[serde(default)]
    pub mode: Mode,
}

fn default_name() -> String {
    "cdmp".into()
}
fn default_namespace() -> String {
    "/cdmp".into()
}

/// `[joints]`: the DoFs the node plans for, in trajectory order. With `[kinematics]` the section
/// may be left out (or any field of it): the names are then the robot config's active joints and
/// the limits the URDF's (narrowed by the robot config's `[limits]`), by reference.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointsSection {
    /// Joint names, length `n_dofs`.
    #[serde(default)]
    pub names: Vec<String>,
    /// Hardware (URDF) lower limits [rad]; every `/cdmp/limits` must lie inside them.
    #[serde(default)]
    pub lower: Vec<f64>,
    /// Hardware (URDF) upper limits [rad].
    #[serde(default)]
    pub upper: Vec<f64>,
}

pub use cdmp::planning::PlannerKind;

/// `[plan]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanSection {
    /// The planner.
    #[serde(default)]
    pub planner: PlannerKind,
    /// Duration of a planned motion [s].
    pub duration_s: f64,
    /// Period of the published trajectory points [s].
    pub dt_s: f64,
    /// Number of basis functions of the primitive.
    #[serde(default = "default_n_basis")]
    pub n_basis: usize,
    /// Goals on or beyond a limit: rejected, or pulled inside by a margin.
    #[serde(default)]
    pub goal_policy: BoundaryPolicy,
    /// Measured start states on or beyond a limit (tracking error): rejected or pulled inside.
    #[serde(default = "default_start_policy")]
    pub start_policy: BoundaryPolicy,
    /// Most plans per second; goals arriving faster are coalesced (latest wins). 0 = no limit.
    #[serde(default = "default_rate")]
    pub max_plan_rate_hz: f64,
    /// Largest number of points of one trajectory.
    #[serde(default = "default_max_points")]
    pub max_points: usize,
    /// What a plan or online motion starts from while the last published trajectory is still
    /// running: `auto` continues it (its state at the handover point, velocity included), `rest`
    /// starts every motion from the measured position at rest (the contrast case: a velocity
    /// step at every preemption).
    #[serde(default)]
    pub start_velocity: StartVelocity,
    /// How far ahead of the planning instant a continuing motion starts [s]: the time it has
    /// to reach the controller (the handover point is the reference's first point at or after
    /// this lead).
    #[serde(default = "default_lead")]
    pub lead_s: f64,
    /// Longest lead [s]: the lead grows from `lead_s` with the delivery delays measured on
    /// `/joint_states` (twice the recent peak), up to this (`lead_s` or less: a fixed lead).
    #[serde(default = "default_lead_max")]
    pub lead_max_s: f64,
    /// Largest distance from the goal at a plan's end for it to count as reaching the goal
    /// [rad]; a plan ending further away (the limits or the coupling held it back) is published
    /// with a warning that says so (`reached = false`), never as a plain success.
    #[serde(default = "default_goal_tolerance")]
    pub goal_tolerance_rad: f64,
    /// Largest distance between the measured position and the reference for a motion to
    /// continue the reference [rad]; beyond it (a refused or late segment, a blocked arm) the
    /// node plans from the measured position at rest and says so.
    #[serde(default = "default_departure")]
    pub departure_tolerance_rad: f64,
}

/// `plan.start_velocity`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StartVelocity {
    /// Continue the running reference (position and velocity).
    #[default]
    Auto,
    /// Start from the measured position at rest.
    Rest,
}

fn default_lead() -> f64 {
    0.03
}
fn default_lead_max() -> f64 {
    0.15
}
fn default_goal_tolerance() -> f64 {
    0.01
}
fn default_departure() -> f64 {
    0.05
}

fn default_n_basis() -> usize {
    20
}
fn default_start_policy() -> BoundaryPolicy {
    BoundaryPolicy::PullInside { margin: 1e-3 }
}
fn default_rate() -> f64 {
    200.0
}
fn default_max_points() -> usize {
    20_000
}

/// `[inputs]`: bounds on what the node accepts.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputsSection {
    /// Frames accepted for points and markers (empty frame_id is taken as the first).
    pub frames: Vec<String>,
    /// A `/joint_states` older than this makes goals wait for a fresh one (rejected) [s]; 0 = any age.
    pub joint_state_timeout_s: f64,
    /// Link distances older than this switch the link coupling off [s].
    pub link_distance_timeout_s: f64,
    /// Largest `|coordinate|` of a point, marker or distance [m].
    pub max_coordinate_m: f64,
    /// Largest marker size along any axis [m].
    pub max_obstacle_size_m: f64,
    /// Largest number of obstacles held at once.
    pub max_obstacles: usize,
}

impl Default for InputsSection {
    fn default() -> Self {
        Self {
            frames: vec!["world".into()],
            joint_state_timeout_s: 0.0,
            link_distance_timeout_s: 0.2,
            max_coordinate_m: 100.0,
            max_obstacle_size_m: 10.0,
            max_obstacles: 64,
        }
    }
}

/// `[online]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OnlineSection {
    /// Period of the online loop [s]: the longest interval between two streamed segments.
    pub period_s: f64,
    /// Length of each streamed trajectory [s].
    pub horizon_s: f64,
    /// Stream a segment at once when a fresh `link_distances` sample arrives (the loop then
    /// runs at the measurement rate), not only on the period.
    pub react_to_distances: bool,
    /// Carry measured link distances from the measured configuration to the integrated one
    /// (first order, `cdmp::coupling::PredictedLinkDistances`): the latency compensation of
    /// the loop. `false` couples to the distances as measured (the contrast case: the loop's
    /// latency then makes the constant link field chatter).
    pub latency_compensation: bool,
    /// Stamp each segment with the instant of its first point (system clock), so that the
    /// controller samples it in time whatever the transport delay (`joint_trajectory_controller`
    /// semantics: a stamp in the past skips what is past); `false`: zero stamps (start each
    /// segment on receipt, a delay then shifts it).
    pub stamp_segments: bool,
    /// Damping of the link point's velocity along the obstacle normal while the link is within
    /// the influence distance plus `link_damping_margin_m` [1/s]
    /// (`cdmp::coupling::LinkCoupling::normal_damping`; 0 = the paper's field).
    pub link_damping: f64,
    /// How far beyond the influence distance the damping acts [m].
    pub link_damping_margin_m: f64,
    /// Re-plan the running motion from the measured position at rest when the arm leaves its
    /// reference by more than `plan.departure_tolerance_rad` (a blocked arm, refused or late
    /// segments). Off by default: a driver that publishes a joint state the arm does not follow
    /// (a test harness, a simulator paused) would re-plan forever.
    pub replan_on_departure: bool,
}

impl Default for OnlineSection {
    fn default() -> Self {
        Self {
            period_s: 0.02,
            horizon_s: 0.1,
            react_to_distances: true,
            latency_compensation: true,
            stamp_segments: true,
            link_damping: 10.0,
            link_damping_margin_m: 0.01,
            replan_on_departure: false,
        }
    }
}

fn positive(key: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        bail!("{key} = {v} must be finite and > 0");
    }
    Ok(())
}

fn non_negative(key: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        bail!("{key} = {v} must be finite and >= 0");
    }
    Ok(())
}

impl NodeConfig {
    /// Reads and validates a node config file; `[joints]` left out are taken from the robot
    /// config of `[kinematics]` (names, and limits of the URDF narrowed by its `[limits]`).
    #[cfg(test)]
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_with(path, &[])
    }

    /// As [`Self::load`], with ROS parameter `overrides` applied to the file's values (and
    /// defaults) before the checks: see [`super::params`] for which wins.
    /// Every error is one line (the chain of contexts joined): the node prints it and stops.
    pub fn load_with(path: &Path, overrides: &[super::params::Override]) -> Result<Self> {
        Self::load_checked(path, overrides).map_err(|e| anyhow::anyhow!("{e:#}"))
    }

    fn load_checked(path: &Path, overrides: &[super::params::Override]) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read node config {}", path.display()))?;
        let cfg: NodeConfig = toml::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "invalid node config {}: {}",
                path.display(),
                crate::paths::toml_error_line(&text, &e)
            )
        })?;
        let mut cfg = super::params::apply(&cfg, overrides)
            .with_context(|| format!("node config {} with ROS parameters", path.display()))?;
        if let Some(k) = &mut cfg.kinematics {
            if k.robot.is_relative() {
                k.robot = path.parent().unwrap_or(Path::new(".")).join(&k.robot);
            }
        }
        cfg.joints_from_robot()
            .with_context(|| format!("invalid node config {}", path.display()))?;
        cfg.validate()
            .with_context(|| format!("invalid node config {}", path.display()))?;
        Ok(cfg)
    }

    /// Checks the robot config of `[kinematics]` against its URDF (every mistake named by its
    /// key, [`crate::paths::load_chain`]) and fills what `[joints]` leaves out from it.
    fn joints_from_robot(&mut self) -> Result<()> {
        let j = &self.joints;
        let complete = !(j.names.is_empty() || j.lower.is_empty() || j.upper.is_empty());
        let Some(k) = &self.kinematics else {
            if complete {
                return Ok(());
            }
            bail!("joints.names, joints.lower and joints.upper are required without [kinematics]");
        };
        let robot = crate::paths::load_robot_config(&k.robot)
            .with_context(|| format!("kinematics.robot = {}", k.robot.display()))?;
        let (_, chain) = crate::paths::load_chain(&robot, &crate::paths::repo_root_of(&k.robot))
            .with_context(|| format!("kinematics.robot = {}", k.robot.display()))?;
        let limits = robot
            .active_limits(&chain)
            .with_context(|| format!("kinematics.robot = {}", k.robot.display()))?;
        let j = &mut self.joints;
        if j.names.is_empty() {
            j.names = robot.robot.active_joints.clone();
        } else if j.names != robot.robot.active_joints {
            bail!(
                "joints.names {:?} differ from robot.active_joints {:?} of kinematics.robot = {}",
                j.names,
                robot.robot.active_joints,
                k.robot.display()
            );
        }
        if j.lower.is_empty() {
            j.lower = limits.lower().to_vec();
        }
        if j.upper.is_empty() {
            j.upper = limits.upper().to_vec();
        }
        Ok(())
    }

    /// Parses and validates a node config from TOML text.
    #[cfg(test)]
    pub fn parse(text: &str) -> Result<Self> {
        let cfg: NodeConfig = toml::from_str(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every value; the error names the key and the value.
    pub fn validate(&self) -> Result<()> {
        if self.node.name.is_empty() {
            bail!("node.name must not be empty");
        }
        let j = &self.joints;
        let n = j.names.len();
        if n == 0 {
            bail!("joints.names must name at least one joint");
        }
        for (key, len) in [
            ("joints.lower", j.lower.len()),
            ("joints.upper", j.upper.len()),
        ] {
            if len != n {
                bail!("{key} has length {len}, expected {n} (the length of joints.names)");
            }
        }
        for (i, name) in j.names.iter().enumerate() {
            if name.is_empty() {
                bail!("joints.names[{i}] is empty");
            }
            if j.names[..i].contains(name) {
                bail!("joints.names[{i}] = '{name}' appears twice");
            }
        }
        Limits::new(j.lower.clone(), j.upper.clone())
            .map_err(|e| anyhow::anyhow!("joints: {e} (joint order: {})", j.names.join(", ")))?;
        let p = &self.plan;
        positive("plan.duration_s", p.duration_s)?;
        positive("plan.dt_s", p.dt_s)?;
        if p.dt_s > p.duration_s {
            bail!(
                "plan.dt_s = {} must not exceed plan.duration_s = {}",
                p.dt_s,
                p.duration_s
            );
        }
        if p.n_basis == 0 {
            bail!("plan.n_basis = 0 must be >= 1");
        }
        p.goal_policy
            .validate()
            .map_err(|e| anyhow::anyhow!("plan.goal_policy: {e}"))?;
        p.start_policy
            .validate()
            .map_err(|e| anyhow::anyhow!("plan.start_policy: {e}"))?;
        non_negative("plan.max_plan_rate_hz", p.max_plan_rate_hz)?;
        non_negative("plan.lead_s", p.lead_s)?;
        if p.lead_s > 1.0 {
            bail!(
                "plan.lead_s = {} must be <= 1 s",
                super::validate::F(p.lead_s)
            );
        }
        non_negative("plan.lead_max_s", p.lead_max_s)?;
        positive("plan.goal_tolerance_rad", p.goal_tolerance_rad)?;
        if p.lead_max_s > 1.0 {
            bail!(
                "plan.lead_max_s = {} must be <= 1 s",
                super::validate::F(p.lead_max_s)
            );
        }
        positive("plan.departure_tolerance_rad", p.departure_tolerance_rad)?;
        let points = (p.duration_s / p.dt_s).ceil() + 1.0;
        if points > p.max_points as f64 {
            bail!(
                "plan.duration_s / plan.dt_s gives {points} points, more than plan.max_points = {}",
                p.max_points
            );
        }
        let i = &self.inputs;
        if i.frames.is_empty() {
            bail!("inputs.frames must list at least one frame");
        }
        non_negative("inputs.joint_state_timeout_s", i.joint_state_timeout_s)?;
        positive("inputs.link_distance_timeout_s", i.link_distance_timeout_s)?;
        positive("inputs.max_coordinate_m", i.max_coordinate_m)?;
        positive("inputs.max_obstacle_size_m", i.max_obstacle_size_m)?;
        if i.max_obstacles == 0 {
            bail!("inputs.max_obstacles = 0 must be >= 1");
        }
        if self.node.mode == Mode::Online && p.planner == PlannerKind::MinJerk {
            bail!("node.mode = \"online\" needs plan.planner = \"cdmp\" or \"cdmp_cached\" (an integrator to step)");
        }
        if let Some(k) = &self.kinematics {
            positive("kinematics.ik_tolerance_m", k.ik_tolerance_m)?;
            non_negative("kinematics.link_field_factor", k.link_field_factor)?;
            for (i, c) in k.capsules.iter().enumerate() {
                positive(&format!("kinematics.capsules[{i}].radius_m"), c.radius_m)?;
            }
        }
        let o = &self.online;
        positive("online.period_s", o.period_s)?;
        positive("online.horizon_s", o.horizon_s)?;
        non_negative("online.link_damping", o.link_damping)?;
        non_negative("online.link_damping_margin_m", o.link_damping_margin_m)?;
        if o.period_s < p.dt_s {
            bail!(
                "online.period_s = {} must be >= plan.dt_s = {}",
                o.period_s,
                p.dt_s
            );
        }
        if o.horizon_s < o.period_s {
            bail!(
                "online.horizon_s = {} must be >= online.period_s = {}",
                o.horizon_s,
                o.period_s
            );
        }
        Ok(())
    }

    /// Hardware limits of the active joints.
    pub fn hard_limits(&self) -> Limits {
        self.hard_limits_unchecked()
    }

    /// Clips the `[joints]` limits to the URDF's `urdf` (same joints, same order): the config
    /// may only narrow them. Returns one note per joint the config narrows (by more than 1e-9);
    /// a joint whose configured limits are wider than the URDF's is clipped to them with a
    /// warning in the log naming the joint and both values.
    pub fn clip_to_urdf(&mut self, urdf: &Limits) -> Vec<String> {
        let mut notes = Vec::new();
        let j = &mut self.joints;
        for i in 0..j.names.len().min(urdf.n_dofs()) {
            let (ul, uu) = (urdf.lower()[i], urdf.upper()[i]);
            let (cl, cu) = (j.lower[i], j.upper[i]);
            let (l, u) = (cl.max(ul), cu.min(uu));
            if cl < ul || cu > uu {
                log::warn!(
                    "joints.lower/upper [{cl}, {cu}] of {} are wider than the URDF limits [{ul}, {uu}]: \
                     clipped to [{l}, {u}]",
                    j.names[i]
                );
            }
            if l - ul > 1e-9 || uu - u > 1e-9 {
                notes.push(format!(
                    "joints.lower/upper narrow the URDF limits of {} [{ul}, {uu}] to [{l}, {u}]",
                    j.names[i]
                ));
            }
            j.lower[i] = l;
            j.upper[i] = u;
        }
        notes
    }

    fn hard_limits_unchecked(&self) -> Limits {
        // validated in `validate`
        Limits::new(self.joints.lower.clone(), self.joints.upper.clone())
            .unwrap_or_else(|_| unreachable!("joints validated at load"))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A valid 2-DoF config for tests.
    pub(crate) const SMALL: &str = r#"
[node]
name = "cdmp_test"
[joints]
names = ["a", "b"]
lower = [-1.0, 0.0]
upper = [1.0, 2.0]
[plan]
duration_s = 1.0
dt_s = 0.01
"#;

    #[test]
    fn shipped_config_is_valid() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/node.toml");
        let cfg = NodeConfig::load(&path).expect("config/node.toml loads");
        assert_eq!(cfg.joints.names.len(), 7);
    }

    #[test]
    fn a_robot_config_mistake_is_one_line_naming_its_key() {
        let dir = tempfile::tempdir().expect("tempdir");
        let urdf = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/data/arm3_transmission_mimic.urdf")
            .canonicalize()
            .expect("test URDF");
        let robot = format!(
            "[robot]\nmodel = 'arm3'\nurdf = '{}'\nbase_link = 'base'\nbase_position = [0.0, 0.0, 0.0]\n\
             base_yaw = 0.0\nactive_joints = ['j1', 'j2', 'j7']\nend_effector = 'tool'\n",
            urdf.display()
        );
        std::fs::write(dir.path().join("arm3.toml"), robot).expect("write");
        let node = dir.path().join("node.toml");
        std::fs::write(
            &node,
            "[node]\nname = 'n'\n[plan]\nduration_s = 1.0\ndt_s = 0.01\n[kinematics]\nrobot = 'arm3.toml'\n",
        )
        .expect("write");
        let err = NodeConfig::load(&node).expect_err("unknown joint");
        assert_eq!(err.chain().count(), 1, "no causes: main prints one line");
        let e = err.to_string();
        assert!(e.contains("kinematics.robot = "), "{e}");
        assert!(
            e.contains("robot.active_joints[2] = 'j7': no such joint in "),
            "{e}"
        );
        assert!(!e.contains('\n'), "one line: {e}");
        std::fs::write(
            &node,
            "[node]\nname = 'n'\n[plan]\nduration_s = 1.0\nbogus = 2\n",
        )
        .expect("write");
        let e = NodeConfig::load(&node)
            .expect_err("unknown key")
            .to_string();
        assert!(
            e.contains("line 5: unknown field `bogus`") && !e.contains('\n'),
            "{e}"
        );
    }

    #[test]
    fn small_config_is_valid() {
        let cfg = NodeConfig::parse(SMALL).expect("valid");
        assert_eq!(cfg.node.mode, Mode::Plan);
        assert_eq!(cfg.plan.goal_policy, BoundaryPolicy::Reject);
    }

    fn err(text: &str) -> String {
        format!("{:#}", NodeConfig::parse(text).expect_err("invalid"))
    }

    #[test]
    fn errors_name_key_and_value() {
        let e = err(&SMALL.replace("upper = [1.0, 2.0]", "upper = [1.0, 0.0]"));
        assert!(
            e.contains("DoF 1") && e.contains("lower 0 must be < upper 0"),
            "{e}"
        );
        let e = err(&SMALL.replace("dt_s = 0.01", "dt_s = -0.01"));
        assert!(e.contains("plan.dt_s = -0.01"), "{e}");
        let e = err(&SMALL.replace("lower = [-1.0, 0.0]", "lower = [-1.0]"));
        assert!(e.contains("joints.lower has length 1, expected 2"), "{e}");
        let e = err(&SMALL.replace("names = [\"a\", \"b\"]", "names = [\"a\", \"a\"]"));
        assert!(e.contains("joints.names[1] = 'a' appears twice"), "{e}");
        let e = err(&SMALL.replace("dt_s = 0.01", "dt_s = 0.01\nbogus = 1"));
        assert!(e.contains("bogus"), "{e}");
        let e = err(&SMALL.replace("dt_s = 0.01", "dt_s = 0.000001"));
        assert!(e.contains("plan.max_points"), "{e}");
        let e = err(&format!(
            "{SMALL}goal_policy = {{ kind = \"pull_inside\", margin = 2.0 }}\n"
        ));
        assert!(
            e.contains("plan.goal_policy") && e.contains("margin = 2"),
            "{e}"
        );
    }
}
