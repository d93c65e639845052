//! `config/robot.toml`: robot model, world placement, active joints, home posture, limits and
//! coupling strengths. Shared with the Python bridge (which reads it with `tomllib`).
//!
//! ```toml
//! [robot]
//! model = "iCubGazeboV2_5"
//! urdf = "build/icub/model_clean.urdf"
//! base_position = [0.0, 0.0, 0.6]
//! base_yaw = 3.141592653589793
//! active_joints = ["torso_pitch", "torso_roll", "torso_yaw", "l_shoulder_pitch",
//!                  "l_shoulder_roll", "l_shoulder_yaw", "l_elbow"]
//! end_effector = "l_hand_dh_frame"
//! monitored_links = ["l_upper_arm", "l_forearm", "l_hand"]
//! [home]          # joint = value [rad]; unlisted joints at 0
//! [limits]        # joint = [lower, upper] [rad]
//! [coupling]      # optional, see CouplingConfig
//! ```

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::bounded::Limits;
use crate::coupling::{BoardField, DistancePotential, SphereRepulsor};
use crate::error::{CdmpError, Result};
use crate::feasible::KinematicLimits;
use crate::kinematics::{Chain, ChainSpec, RobotModel};

/// The `[robot]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// icub-models model name (e.g. `iCubGazeboV2_5`).
    pub model: String,
    /// URDF path, relative to the repository root or absolute.
    pub urdf: PathBuf,
    /// The link placed at `base_position`, `base_yaw` (default `root_link`, the iCub's; e.g.
    /// `panda_link0` for the Franka Panda).
    #[serde(default = "default_base_link")]
    pub base_link: String,
    /// World position of `base_link` [m].
    pub base_position: [f64; 3],
    /// Rotation of `base_link` about the world z axis [rad].
    pub base_yaw: f64,
    /// Active joints, in the order of the joint vector.
    pub active_joints: Vec<String>,
    /// End-effector frame (a URDF link).
    pub end_effector: String,
    /// Links whose distances to obstacles are monitored.
    #[serde(default)]
    pub monitored_links: Vec<String>,
}

fn default_base_link() -> String {
    "root_link".into()
}

/// Strengths of the coupling terms (the optional `[coupling]` table).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CouplingConfig {
    /// Constant field of the reaching task: acceleration along the normal [m/s^2].
    pub link_strength: f64,
    /// Distance below which the link field acts [m].
    pub link_influence_m: f64,
    /// Factor of the "very strong field" run of the reaching check.
    pub strong_factor: f64,
    /// Board field, horizontal constant `beta_y` of Eq. 30 [m/s^2].
    pub board_beta_y: f64,
    /// Board field, vertical constant `beta_z` of Eq. 30 [m^2/s^2].
    pub board_beta_z: f64,
    /// Board field, constant `alpha` of Eq. 31 [m^0.5/s^2].
    pub board_alpha: f64,
    /// Spherical repulsor strength [m^2/s^2].
    pub sphere_strength: f64,
    /// Spherical repulsor influence distance from the surface [m].
    pub sphere_influence_m: f64,
}

impl Default for CouplingConfig {
    fn default() -> Self {
        Self {
            link_strength: 3.0,
            link_influence_m: 0.01,
            strong_factor: 1000.0,
            board_beta_y: 0.5,
            board_beta_z: 0.05,
            board_alpha: 1.0,
            sphere_strength: 0.05,
            sphere_influence_m: 0.1,
        }
    }
}

impl CouplingConfig {
    /// The constant link field of the reaching task (`link_strength` within
    /// `link_influence_m`), scaled by `factor` (1 for the normal run, `strong_factor` for the
    /// "very strong field" one).
    pub fn link_potential(&self, factor: f64) -> DistancePotential {
        DistancePotential::Constant {
            strength: self.link_strength * factor,
            influence: self.link_influence_m,
        }
    }

    /// The board field of Eq. 30-31 with the configured constants for a board whose lower
    /// surface is at `surface_z` [m], with its vertical edge at `edge_y` [m] and covering the
    /// side `side` (+1: towards +y) of it, and a goal at height `goal_z` [m]. `dz` is floored
    /// at 1 mm and the acceleration capped at 100 m/s^2.
    pub fn board_field(&self, surface_z: f64, edge_y: f64, side: f64, goal_z: f64) -> BoardField {
        BoardField {
            surface_z,
            edge_y,
            side,
            goal_z,
            beta_y: self.board_beta_y,
            beta_z: self.board_beta_z,
            alpha: self.board_alpha,
            min_gap: 1e-3,
            max_acceleration: 100.0,
        }
    }

    /// A spherical repulsor with the configured strength and influence at `centre` [m] with
    /// `radius` [m].
    pub fn sphere(&self, centre: [f64; 3], radius: f64) -> SphereRepulsor {
        SphereRepulsor {
            centre,
            radius,
            influence: self.sphere_influence_m,
            strength: self.sphere_strength,
            min_gap: 1e-3,
        }
    }
}

/// The whole of `config/robot.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotConfig {
    /// `[robot]`.
    pub robot: RobotSection,
    /// `[home]`: joint -> position [rad].
    #[serde(default)]
    pub home: BTreeMap<String, f64>,
    /// `[limits]`: joint -> `[lower, upper]` [rad].
    #[serde(default)]
    pub limits: BTreeMap<String, [f64; 2]>,
    /// `[coupling]` (defaults when absent).
    #[serde(default)]
    pub coupling: CouplingConfig,
    /// `[kinematic_limits]`: velocity and acceleration limits (absent: positions only).
    #[serde(default)]
    pub kinematic_limits: Option<KinematicSection>,
}

/// `[kinematic_limits]` of `config/robot.toml`: the velocity and acceleration limits of the
/// active joints ([`crate::feasible`]).
///
/// Velocity: `velocity.<joint>` if given, else the URDF's `<limit velocity>` when it is below
/// `urdf_velocity_placeholder` (URDFs often carry placeholders such as the iCub's 50000), else
/// `default_velocity`. Acceleration: `acceleration.<joint>`, else `default_acceleration`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinematicSection {
    /// Velocity limit of joints without a usable URDF value [rad/s].
    pub default_velocity: f64,
    /// Acceleration limit of joints without their own [rad/s^2].
    pub default_acceleration: f64,
    /// URDF velocity limits at or above this are placeholders, not limits [rad/s].
    #[serde(default = "default_placeholder")]
    pub urdf_velocity_placeholder: f64,
    /// Per-joint velocity limits [rad/s] (override the URDF).
    #[serde(default)]
    pub velocity: BTreeMap<String, f64>,
    /// Per-joint acceleration limits [rad/s^2].
    #[serde(default)]
    pub acceleration: BTreeMap<String, f64>,
    /// Position margin [rad] the braking keeps from the limits (room for tracking error).
    #[serde(default)]
    pub position_margin: f64,
}

fn default_placeholder() -> f64 {
    1000.0
}

impl RobotConfig {
    /// Parses TOML text; `source_name` names it in errors.
    ///
    /// # Errors
    /// [`CdmpError::InvalidModel`] when the text does not parse or misses a key.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| CdmpError::InvalidModel {
            source_name: source_name.to_string(),
            reason: e.to_string(),
        })
    }

    /// The chain spec of the configured active joints, home and placement.
    pub fn chain_spec(&self) -> ChainSpec {
        let home: HashMap<String, f64> = self.home.iter().map(|(k, v)| (k.clone(), *v)).collect();
        ChainSpec::new(
            self.robot.active_joints.clone(),
            home,
            self.robot.base_position,
            self.robot.base_yaw,
        )
        .with_base_link(&self.robot.base_link)
    }

    /// The model of the URDF text `urdf` (`source_name` names it in errors) and the chain of
    /// the configured active joints, home and placement on it. Reading the file (and finding
    /// it) is the caller's.
    ///
    /// # Errors
    /// As [`RobotModel::from_urdf_str`] and [`Chain::new`].
    pub fn chain_from_urdf_str(
        &self,
        urdf: &str,
        source_name: &str,
    ) -> Result<(RobotModel, Chain)> {
        let model = RobotModel::from_urdf_str(urdf, source_name)?;
        let chain = Chain::new(&model, &self.chain_spec())?;
        Ok((model, chain))
    }

    /// Limits of the active joints: from `[limits]`, or from the URDF (`chain`) for joints not
    /// listed there.
    ///
    /// # Errors
    /// [`CdmpError::InvalidLimits`] naming the joint (lower >= upper, or not finite).
    pub fn active_limits(&self, chain: &Chain) -> Result<Limits> {
        let urdf = chain.urdf_limits().ok();
        let n = self.robot.active_joints.len();
        let (mut lower, mut upper) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for (i, name) in self.robot.active_joints.iter().enumerate() {
            // the config may only narrow the URDF's limits: a copy rounded outward is clipped
            let (l, u) = match (self.limits.get(name), &urdf) {
                (Some(&[l, u]), Some(lim)) if i < lim.n_dofs() => {
                    (l.max(lim.lower()[i]), u.min(lim.upper()[i]))
                }
                (Some(&[l, u]), _) => (l, u),
                (None, Some(lim)) if i < lim.n_dofs() => (lim.lower()[i], lim.upper()[i]),
                _ => (f64::NAN, f64::NAN),
            };
            if !(l.is_finite() && u.is_finite() && l < u) {
                return Err(CdmpError::InvalidLimits {
                    dof: i,
                    name: name.clone(),
                    lower: l,
                    upper: u,
                });
            }
            lower.push(l);
            upper.push(u);
        }
        Limits::new(lower, upper)
    }

    /// The velocity and acceleration limits of the active joints of `chain` (see
    /// [`KinematicSection`]); `None` when the config has no `[kinematic_limits]`.
    ///
    /// # Errors
    /// Non-positive or non-finite values, named by joint.
    pub fn active_kinematic_limits(&self, chain: &Chain) -> Result<Option<KinematicLimits>> {
        let Some(k) = &self.kinematic_limits else {
            return Ok(None);
        };
        let urdf = chain.urdf_velocity_limits();
        let mut v = Vec::with_capacity(self.robot.active_joints.len());
        let mut a = Vec::with_capacity(self.robot.active_joints.len());
        for (i, name) in self.robot.active_joints.iter().enumerate() {
            let from_urdf = urdf
                .get(i)
                .copied()
                .filter(|&u| u < k.urdf_velocity_placeholder);
            v.push(
                k.velocity
                    .get(name)
                    .copied()
                    .or(from_urdf)
                    .unwrap_or(k.default_velocity),
            );
            a.push(
                k.acceleration
                    .get(name)
                    .copied()
                    .unwrap_or(k.default_acceleration),
            );
        }
        KinematicLimits::new(v, a)?
            .with_position_margin(k.position_margin)
            .map(Some)
    }

    /// Home posture of the active joints [rad] (0 where `[home]` has no entry), length
    /// `n_dofs`.
    pub fn active_home(&self) -> Vec<f64> {
        self.robot
            .active_joints
            .iter()
            .map(|n| self.home.get(n).copied().unwrap_or(0.0))
            .collect()
    }
}
