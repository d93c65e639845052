//! The ball-drop task of the paper (Sec. IV-C, Fig. 4c-d, 5, 6) as pure task construction: no
//! simulator, no ROS.
//!
//! * Start posture: `[ball_drop.start]` of `config/scenes.toml`.
//! * The cup is really at `[ball_drop.cup].position` (paper: (0.318, 0.113, 0.670) m) but the
//!   initial policy aims at a **wrong estimate** of it, `cup + cup_estimate_offset`: its goal
//!   posture is the IK solution (inside the limits) for the point `release_height` above the
//!   wrong estimate. The initial policy is, for each joint, the straight line in time from its
//!   start to its goal position, imitated in exogenous space (the paper's).
//! * PI² explores per time step (Eq. 32) with the shape noise in the units of `xi`
//!   ([`crate::pi2::ParameterUnits::State`]) and charges `g_N Theta^T Theta` as the control cost
//!   of Eq. 34 ([`ParameterCost`]). [`PolicyKind::Dmp`] is the control: the same task with an
//!   unbounded plain DMP.
//! * CDMP limits: those of `config/robot.toml` (default: the URDF's) with `torso_pitch` bounded to
//!   `[-0.27, 0.32]` rad (the paper's bound).
//! * The end-effector board coupling of Eq. 30-31 for the board of the scene: lower surface
//!   `z = position.z - size.z / 2`, vertical edge at the board's side facing the cup.
//! * Trajectory of `duration` (2 s) sampled at `dt` (10 ms); 5 rollouts per update; the costs of
//!   Eq. 40-41 with the paper's weights (`crate::pi2::ball_drop_cost_resampled`).
//!
//! [`BallDropTask::cost_from_reply`] turns what the simulator reports into a
//! [`crate::pi2::RolloutCost`]; [`BallDropTask::model_outcome`] is a kinematic stand-in for the
//! simulator (the hand over the cup at the end), used by tests and for tuning without pybullet.

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::RobotConfig;
use crate::coupling::{BoardField, CartesianField, EndEffectorCoupling};
use crate::dmp::{Demonstration, DmpConfig, ForcingScaling, Primitive, RolloutOptions, Trajectory};
use crate::error::{CdmpError, Result};
use crate::kinematics::{solve_position, Chain, IkOptions};
use crate::pi2::{
    ball_drop_cost_resampled, BallDropWeights, ParameterUnits, Pi2, Pi2Config, RolloutCost,
    ThetaNorm,
};
use crate::Limits;

/// `[ball_drop.cup]` of scenes.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CupSpec {
    /// Centre of the floor's top face [m, world].
    pub position: [f64; 3],
    /// Inner radius [m].
    pub radius: f64,
    /// Wall height above the floor [m].
    pub height: f64,
}

/// `[ball_drop.ball]` of scenes.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BallSpec {
    /// Radius [m] (paper: 0.012).
    pub radius: f64,
    /// Held at end effector + offset [m, world].
    pub offset: [f64; 3],
}

/// One `[[ball_drop.obstacles]]` box of scenes.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxSpec {
    /// Obstacle id.
    pub id: String,
    /// `"box"` (others are ignored by the task).
    pub shape: String,
    /// Full extents [m].
    pub size: [f64; 3],
    /// Centre [m, world].
    pub position: [f64; 3],
}

/// The `[ball_drop]` table of scenes.toml (the fields the task needs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BallDropScene {
    /// `x_0` of Eq. 41 [m].
    pub start_ee: [f64; 3],
    /// Start posture: joint -> position [rad].
    pub start: BTreeMap<String, f64>,
    /// The real cup.
    pub cup: CupSpec,
    /// The ball.
    pub ball: BallSpec,
    /// Obstacles; the first box is the board of Eq. 30-31.
    #[serde(default)]
    pub obstacles: Vec<BoxSpec>,
}

impl BallDropScene {
    /// Parses the `[ball_drop]` table of a scenes.toml text; `source_name` names it in errors.
    ///
    /// # Errors
    /// [`CdmpError::InvalidModel`] naming the file and the missing or bad key.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self> {
        #[derive(Deserialize)]
        struct File {
            ball_drop: BallDropScene,
        }
        let f: File = toml::from_str(text).map_err(|e| CdmpError::InvalidModel {
            source_name: source_name.to_string(),
            reason: format!("[ball_drop]: {e}"),
        })?;
        Ok(f.ball_drop)
    }

    /// The board: the first box obstacle.
    pub fn board(&self) -> Option<&BoxSpec> {
        self.obstacles.iter().find(|o| o.shape == "box")
    }
}

/// The initial policy of the learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InitialPolicy {
    /// The paper's: for each joint the straight line in time from its start to its goal
    /// position over the movement's duration, imitated (in exogenous space for a CDMP).
    #[default]
    StraightLine,
    /// The straight joint-space line with a minimum-jerk time profile, imitated.
    MinJerk,
    /// Zero shape weights: the DMP's own spring response towards the goal.
    ZeroWeights,
}

/// How the `g_N Theta^T Theta` term of Eq. 40 enters the learning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ParameterCost {
    /// As the control cost of the cost-to-go (Eq. 34) with `R = 2 g_N dt I` on the projected
    /// noise `Theta + M_t eps_t`: per step `g_N |Theta + M_t eps_t|^2 dt`.
    #[default]
    ControlCost,
    /// On the noise-free `Theta` of the update (equal for all its rollouts).
    NoiseFree,
    /// On each rollout's unprojected `Theta + eps` (what the first version did).
    Noisy,
}

/// The policy that is learned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// The CDMP: every rollout inside the limits.
    #[default]
    Cdmp,
    /// The control: a plain DMP in joint space, unbounded (no position, velocity or
    /// acceleration bound), with the same exploration in joint space near the start (the noise of
    /// each DoF scaled by the CDMP's `dq/dxi` at the start posture).
    Dmp,
}

impl std::str::FromStr for PolicyKind {
    type Err = CdmpError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "cdmp" => Ok(Self::Cdmp),
            "dmp" => Ok(Self::Dmp),
            other => Err(CdmpError::UnknownName {
                kind: "policy (use 'cdmp' or 'dmp')".into(),
                name: other.into(),
            }),
        }
    }
}

/// Settings of the task (`[ball_drop]` of config/learn.toml); defaults are the experiment's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BallDropSettings {
    /// Error of the cup estimate the initial policy aims at [m, world] (wrong estimate = real
    /// cup + this).
    pub cup_estimate_offset: [f64; 3],
    /// Height of the end effector above the cup floor at the release [m].
    pub release_height: f64,
    /// `[lower, upper]` of torso_pitch [rad] (paper: [-0.27, 0.32]).
    pub torso_pitch_bounds: [f64; 2],
    /// Duration of the movement [s].
    pub duration: f64,
    /// Sample period of the trajectory and of PI²'s time steps [s].
    pub dt: f64,
    /// Simulated time after the trajectory (the ball falls) [s].
    pub settle_time: f64,
    /// The simulator reports every `sample_stride`-th physics step.
    pub sample_stride: u32,
    /// Basis functions per DoF.
    pub n_basis: usize,
    /// Use the board coupling of Eq. 30-31 in every rollout.
    pub board_coupling: bool,
    /// The initial policy.
    pub initial_policy: InitialPolicy,
    /// Forcing-term scaling of the primitive (`fixed`: the learned shape does not rescale, or
    /// flip, when the learned goal moves).
    pub forcing_scaling: ForcingScaling,
    /// How `g_N Theta^T Theta` enters (with `pi2.parameter_units`: `state` measures Theta in
    /// the units of the DMP state).
    pub parameter_cost: ParameterCost,
    /// CDMP, or the plain-DMP control.
    pub policy: PolicyKind,
    /// Added to the scene's start posture, per joint [rad] (sensitivity studies).
    pub start_offset: BTreeMap<String, f64>,
    /// Weights of Eq. 40-41.
    pub weights: BallDropWeights,
    /// PI² settings (K = `rollouts_per_update`, noise, decay, h, seed).
    pub pi2: Pi2Config,
}

impl Default for BallDropSettings {
    fn default() -> Self {
        Self {
            cup_estimate_offset: [0.0, -0.10, 0.0],
            release_height: 0.075,
            torso_pitch_bounds: [-0.27, 0.32],
            duration: 2.0,
            dt: 0.01,
            settle_time: 0.5,
            sample_stride: 10,
            n_basis: 10,
            board_coupling: true,
            initial_policy: InitialPolicy::StraightLine,
            forcing_scaling: ForcingScaling::Fixed,
            parameter_cost: ParameterCost::ControlCost,
            policy: PolicyKind::Cdmp,
            start_offset: BTreeMap::new(),
            weights: BallDropWeights::default(),
            pi2: Pi2Config {
                rollouts_per_update: 5,
                shape_noise_std: 0.05,
                goal_noise_std: 0.1,
                noise_decay: 1.0,
                noise_mode: crate::pi2::NoiseMode::PerStep,
                parameter_units: ParameterUnits::State,
                ..Pi2Config::default()
            },
        }
    }
}

impl BallDropSettings {
    /// Checks every setting; names the first one that is wrong.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, value: f64, reason: &str| {
            Err(CdmpError::InvalidParameter {
                field: format!("ball_drop.{field}"),
                value,
                reason: reason.into(),
            })
        };
        for (i, v) in self.cup_estimate_offset.iter().enumerate() {
            if !v.is_finite() || v.abs() > 0.5 {
                return bad(
                    &format!("cup_estimate_offset[{i}]"),
                    *v,
                    "must be finite, |offset| <= 0.5 m",
                );
            }
        }
        let [lo, hi] = self.torso_pitch_bounds;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return bad(
                "torso_pitch_bounds[0]",
                lo,
                "must be finite and < upper bound",
            );
        }
        for (f, v, min) in [
            ("release_height", self.release_height, 0.0),
            ("duration", self.duration, 0.0),
            ("dt", self.dt, 0.0),
        ] {
            if !(v.is_finite() && v > min) {
                return bad(f, v, "must be finite and > 0");
            }
        }
        if self.dt > self.duration / 10.0 {
            return bad("dt", self.dt, "must be <= duration / 10");
        }
        if !(self.settle_time.is_finite() && (0.0..=60.0).contains(&self.settle_time)) {
            return bad("settle_time", self.settle_time, "must be in [0, 60] s");
        }
        if self.sample_stride == 0 {
            return bad("sample_stride", 0.0, "must be >= 1");
        }
        if !(1..=200).contains(&self.n_basis) {
            return bad("n_basis", self.n_basis as f64, "must be in 1..=200");
        }
        for (j, v) in &self.start_offset {
            if !(v.is_finite() && v.abs() <= 1.0) {
                return bad(
                    &format!("start_offset.{j}"),
                    *v,
                    "must be finite, |offset| <= 1 rad",
                );
            }
        }
        if self.pi2.control_cost != 0.0 {
            return bad(
                "pi2.control_cost",
                self.pi2.control_cost,
                "is set by ball_drop.parameter_cost from weights.gamma_n: leave it 0",
            );
        }
        if !self.pi2.dof_noise_scale.is_empty() {
            return bad(
                "pi2.dof_noise_scale",
                self.pi2.dof_noise_scale.len() as f64,
                "is set by ball_drop.policy: leave it empty",
            );
        }
        self.pi2.validate()
    }
}

/// The constructed task.
#[derive(Debug, Clone)]
pub struct BallDropTask {
    /// Active joints, in order.
    pub joint_names: Vec<String>,
    /// CDMP limits (URDF / robot.toml, torso_pitch bounded).
    pub limits: Limits,
    /// Start posture [rad].
    pub start: Vec<f64>,
    /// Goal posture of the initial policy (IK above the wrong estimate) [rad].
    pub goal: Vec<f64>,
    /// The wrong cup estimate the initial policy aims at [m].
    pub cup_estimate: [f64; 3],
    /// The real cup.
    pub cup: CupSpec,
    /// The ball.
    pub ball: BallSpec,
    /// End-effector position at `goal` [m] (FK).
    pub goal_ee: [f64; 3],
    /// The initial policy ([`BallDropSettings::initial_policy`]): bounded for the CDMP, a plain
    /// DMP for the control.
    pub primitive: Primitive,
    /// The board field of Eq. 30-31 (`None`: coupling disabled or no board in the scene).
    pub board: Option<BoardField>,
    /// Settings used.
    pub settings: BallDropSettings,
    chain: Arc<Chain>,
    end_effector: String,
}

/// The initial policy from `start` to `goal` over the settings' duration: a CDMP within `limits`,
/// or for the control a plain DMP (same demonstration, joint space).
fn initial_policy(
    settings: &BallDropSettings,
    start: &[f64],
    goal: &[f64],
    limits: &Limits,
) -> Result<Primitive> {
    let cfg = DmpConfig {
        scaling: settings.forcing_scaling,
        ..DmpConfig::with_basis(settings.n_basis)
    };
    let bound = match settings.policy {
        PolicyKind::Cdmp => Some(limits.clone()),
        PolicyKind::Dmp => None,
    };
    let mut p = match settings.initial_policy {
        InitialPolicy::MinJerk | InitialPolicy::ZeroWeights => {
            Primitive::min_jerk(&cfg, start, goal, settings.duration, bound)?
        }
        InitialPolicy::StraightLine => {
            // the line sampled at the policy's period, imitated (in xi for the CDMP)
            let n = (settings.duration / settings.dt).round() as usize;
            let times: Vec<f64> = (0..=n)
                .map(|k| settings.duration * k as f64 / n as f64)
                .collect();
            let positions = times
                .iter()
                .map(|t| {
                    let u = t / settings.duration;
                    start
                        .iter()
                        .zip(goal)
                        .map(|(a, b)| a + (b - a) * u)
                        .collect()
                })
                .collect();
            Primitive::imitate(&cfg, &Demonstration::new(times, positions), bound)?
        }
    };
    if settings.initial_policy == InitialPolicy::ZeroWeights {
        p.set_weights(&vec![0.0; p.weights().len()])?;
    }
    Ok(p)
}

/// Index of `name` in `names`, or an error naming it.
fn joint_index(names: &[String], name: &str) -> Result<usize> {
    names
        .iter()
        .position(|n| n == name)
        .ok_or_else(|| CdmpError::UnknownName {
            kind: "joint".into(),
            name: name.into(),
        })
}

impl BallDropTask {
    /// Builds the task for `robot` (its kinematic `chain`), `scene` and `settings`.
    ///
    /// # Errors
    /// Invalid settings (named), a start posture missing a joint or outside the limits, a wrong
    /// estimate the IK cannot reach inside the limits.
    pub fn build(
        robot: &RobotConfig,
        chain: Arc<Chain>,
        scene: &BallDropScene,
        settings: &BallDropSettings,
    ) -> Result<Self> {
        settings.validate()?;
        let names = robot.robot.active_joints.clone();
        let base = robot.active_limits(&chain)?;
        let (mut lower, mut upper) = (base.lower().to_vec(), base.upper().to_vec());
        let tp = joint_index(&names, "torso_pitch")?;
        lower[tp] = settings.torso_pitch_bounds[0];
        upper[tp] = settings.torso_pitch_bounds[1];
        let limits = Limits::new(lower, upper)?;
        for j in settings.start_offset.keys() {
            joint_index(&names, j)?;
        }
        let mut start = Vec::with_capacity(names.len());
        for (i, n) in names.iter().enumerate() {
            let q = *scene.start.get(n).ok_or_else(|| CdmpError::InvalidModel {
                source_name: "scenes.toml".into(),
                reason: format!("[ball_drop.start] has no entry for joint '{n}'"),
            })? + settings.start_offset.get(n).copied().unwrap_or(0.0);
            if !limits.contains(i, q) {
                return Err(CdmpError::OutsideLimits {
                    field: "ball_drop.start".into(),
                    dof: i,
                    name: n.clone(),
                    value: q,
                    lower: limits.lower()[i],
                    upper: limits.upper()[i],
                });
            }
            start.push(q);
        }
        let cup = scene.cup.clone();
        let cup_estimate = [
            cup.position[0] + settings.cup_estimate_offset[0],
            cup.position[1] + settings.cup_estimate_offset[1],
            cup.position[2] + settings.cup_estimate_offset[2],
        ];
        let target = Point3::new(
            cup_estimate[0],
            cup_estimate[1],
            cup_estimate[2] + settings.release_height,
        );
        let ee = chain.link(&robot.robot.end_effector)?;
        let sol = solve_position(
            &chain,
            &limits,
            ee,
            &Point3::origin(),
            &target,
            &start,
            &IkOptions::default(),
        )?;
        if sol.residual_m > 2e-3 {
            return Err(CdmpError::Unreachable {
                target: target.coords.into(),
                residual_m: sol.residual_m,
            });
        }
        let goal = sol.q;
        let primitive = initial_policy(settings, &start, &goal, &limits)?;
        // every rollout of the CDMP (exploratory ones included) inside the robot's velocity and
        // acceleration limits too, when the robot config has them; the control has no bound
        let primitive = match settings.policy {
            PolicyKind::Cdmp => {
                primitive.with_kinematic_limits(robot.active_kinematic_limits(&chain)?)?
            }
            PolicyKind::Dmp => primitive,
        };
        let board = match (settings.board_coupling, scene.board()) {
            (true, Some(b)) => {
                let surface_z = b.position[2] - b.size[2] / 2.0;
                // the vertical edge is the board's side towards the cup
                let (edge_y, side) = if cup.position[1] < b.position[1] {
                    (b.position[1] - b.size[1] / 2.0, 1.0)
                } else {
                    (b.position[1] + b.size[1] / 2.0, -1.0)
                };
                Some(
                    robot
                        .coupling
                        .board_field(surface_z, edge_y, side, target.z),
                )
            }
            _ => None,
        };
        Ok(Self {
            joint_names: names,
            limits,
            start,
            goal,
            cup_estimate,
            cup,
            ball: scene.ball.clone(),
            goal_ee: sol.position,
            primitive,
            board,
            settings: settings.clone(),
            end_effector: robot.robot.end_effector.clone(),
            chain,
        })
    }

    /// The rollout options: `dt`, duration and tau = `duration`.
    pub fn rollout_options(&self) -> RolloutOptions {
        RolloutOptions {
            dt: self.settings.dt,
            duration: Some(self.settings.duration),
            tau: Some(self.settings.duration),
        }
    }

    /// Samples of every rollout (`duration / dt + 1`).
    pub fn n_samples(&self) -> usize {
        (self.settings.duration / self.settings.dt).round() as usize + 1
    }

    /// The end-effector coupling of every rollout (the board field, or no field).
    ///
    /// # Errors
    /// An unknown end-effector link.
    pub fn coupling(&self) -> Result<EndEffectorCoupling> {
        EndEffectorCoupling::new(
            self.chain.clone(),
            &self.end_effector,
            self.board.map(CartesianField::Board).into_iter().collect(),
        )
    }

    /// A PI² learner of shape and goal from the initial policy, with `cfg` (`seed`, K, noise).
    ///
    /// # Errors
    /// Invalid `cfg` (named).
    pub fn learner(&self, cfg: Pi2Config) -> Result<Pi2> {
        Pi2::new(
            self.pi2_config(cfg),
            self.primitive.clone(),
            &self.start,
            &self.goal,
            self.rollout_options(),
        )
    }

    /// A learner that continues from a saved `policy` (learned primitive; its goal is the
    /// learned goal).
    ///
    /// # Errors
    /// A policy with another number of DoFs, or a goal outside the limits.
    pub fn learner_from(&self, cfg: Pi2Config, policy: Primitive) -> Result<Pi2> {
        if policy.n_dofs() != self.start.len() {
            return Err(CdmpError::SizeMismatch {
                field: "skill primitive DoFs".into(),
                actual: policy.n_dofs(),
                expected: self.start.len(),
            });
        }
        let goal = policy.goal().to_vec();
        Pi2::new(
            self.pi2_config(cfg),
            policy,
            &self.start,
            &goal,
            self.rollout_options(),
        )
    }

    /// `cfg` with what the task decides: the parameter cost (`control_cost`, `theta_norm`) from
    /// `parameter_cost` and `g_N`, and for the plain-DMP control the noise of each DoF scaled by
    /// the CDMP's `dq/dxi` at the start, so that both explore alike in joint space there.
    pub fn pi2_config(&self, mut cfg: Pi2Config) -> Pi2Config {
        let g_n = self.settings.weights.gamma_n;
        (cfg.control_cost, cfg.theta_norm) = match self.settings.parameter_cost {
            ParameterCost::ControlCost => (2.0 * g_n * self.settings.dt, ThetaNorm::Omitted),
            ParameterCost::NoiseFree => (0.0, ThetaNorm::NoiseFree),
            ParameterCost::Noisy => (0.0, ThetaNorm::Noisy),
        };
        cfg.dof_noise_scale = match self.settings.policy {
            PolicyKind::Cdmp => Vec::new(),
            PolicyKind::Dmp => (0..self.start.len())
                .map(|i| {
                    let (c, h) = (self.limits.centre(i), self.limits.half_range(i));
                    let u = (self.start[i] - c) / h;
                    h * (1.0 - u * u)
                })
                .collect(),
        };
        cfg
    }

    /// Samples (of `tr`) outside the task's limits; 0 for every CDMP rollout.
    pub fn limit_violations(&self, tr: &Trajectory) -> usize {
        tr.limit_violations(&self.limits)
    }

    /// The largest excess [rad] of any sample of `positions` (row-major, one row per sample, the
    /// task's joints) beyond the task's limits; 0 inside.
    pub fn max_excess(&self, positions: &[f64]) -> f64 {
        let n = self.limits.n_dofs();
        positions
            .chunks(n)
            .flat_map(|row| {
                row.iter().enumerate().map(|(i, &q)| {
                    (self.limits.lower()[i] - q)
                        .max(q - self.limits.upper()[i])
                        .max(0.0)
                })
            })
            .fold(0.0, f64::max)
    }

    /// Samples of `positions` (row-major, the task's joints) with a joint outside the task's
    /// limits.
    pub fn samples_outside(&self, positions: &[f64]) -> usize {
        let n = self.limits.n_dofs();
        positions
            .chunks(n)
            .filter(|row| {
                row.iter()
                    .enumerate()
                    .any(|(i, &q)| !self.limits.contains(i, q))
            })
            .count()
    }

    /// Samples of `tr` beyond the task's velocity and acceleration limits (0 without any).
    pub fn kinematic_violations(&self, tr: &Trajectory) -> usize {
        self.primitive
            .kinematic_limits()
            .map_or(0, |k| tr.kinematic_violations(k))
    }

    /// The cost of Eq. 40-41 from a simulator's report: squared torque and acceleration norms at
    /// `sample_dt`, the final end-effector position, the outcome.
    #[allow(clippy::too_many_arguments)]
    pub fn cost_from_reply(
        &self,
        sample_dt: f64,
        torque_sq: &[f64],
        qdd_sq: &[f64],
        theta_norm_sq: f64,
        x_final: [f64; 3],
        success: bool,
    ) -> RolloutCost {
        ball_drop_cost_resampled(
            &self.settings.weights,
            sample_dt,
            torque_sq,
            qdd_sq,
            theta_norm_sq,
            self.n_samples(),
            self.settings.dt,
            x_final,
            success,
        )
    }

    /// End-effector position [m] at posture `q` (FK).
    ///
    /// # Errors
    /// `q` of the wrong length.
    pub fn end_effector(&self, q: &[f64]) -> Result<[f64; 3]> {
        let frames = self.chain.forward(q)?;
        let ee = self.chain.link(&self.end_effector)?;
        Ok(self.chain.link_pose(&frames, ee).translation.vector.into())
    }

    /// Kinematic stand-in for the simulator: `(x_final, success)` where success means the held
    /// ball (end effector + `ball.offset`) ends horizontally within `cup.radius - ball.radius` of
    /// the cup's axis and above the cup's floor.
    ///
    /// # Errors
    /// An empty trajectory.
    pub fn model_outcome(&self, tr: &Trajectory) -> Result<([f64; 3], bool)> {
        if tr.is_empty() {
            return Err(CdmpError::SizeMismatch {
                field: "trajectory".into(),
                actual: 0,
                expected: 1,
            });
        }
        let x = self.end_effector(tr.position(tr.len() - 1))?;
        let ball = Vector3::from(x) + Vector3::from(self.ball.offset);
        let c = Vector3::from(self.cup.position);
        let horizontal = ((ball.x - c.x).powi(2) + (ball.y - c.y).powi(2)).sqrt();
        // released above the floor (the held ball may already be below the rim)
        let above = ball.z - self.ball.radius > c.z;
        Ok((x, above && horizontal < self.cup.radius - self.ball.radius))
    }

    /// Horizontal distance [m] of the end effector at `q` from the real cup's axis.
    ///
    /// # Errors
    /// `q` of the wrong length.
    pub fn miss_distance(&self, q: &[f64]) -> Result<f64> {
        let x = self.end_effector(q)?;
        let ball = Vector3::from(x) + Vector3::from(self.ball.offset);
        Ok(
            ((ball.x - self.cup.position[0]).powi(2) + (ball.y - self.cup.position[1]).powi(2))
                .sqrt(),
        )
    }
}
