//! The ball-drop task of the paper (Sec. IV-C, Fig. 4c-d, 5, 6) as pure task construction: no
//! simulator, no ROS.
//!
//! * Start posture: `[ball_drop.start]` of `config/scenes.toml`, or with
//!   [`BallDropSettings::start_torso_pitch`] the IK posture that puts the hand at the scene's
//!   `start_ee` (x0) with the torso pitch held at that value.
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
//!
//! Files: the scene in `scene.rs`, the settings in `settings.rs`, the initial policy and the
//! learner in `learner.rs`, the checks and the cost of a rollout in `outcome.rs`; the task's
//! construction here.

mod learner;
mod outcome;
mod scene;
mod settings;

pub use scene::{BallDropScene, BallSpec, BoxSpec, CupSpec};
pub use settings::{BallDropSettings, InitialPolicy, ParameterCost, PolicyKind};

use std::sync::Arc;

use nalgebra::Point3;

use crate::config::RobotConfig;
use crate::coupling::{BoardField, CartesianField, EndEffectorCoupling};
use crate::dmp::{Primitive, RolloutOptions};
use crate::error::{CdmpError, Result};
use crate::kinematics::{solve_position, Chain, IkOptions};
use crate::Limits;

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

/// Half width of the band the torso pitch is held in by [`held_torso_start`] [rad].
const HELD_BAND: f64 = 1e-4;

/// The start posture with the torso pitch (index `tp`) held at `pitch` and the end effector at
/// the scene's `start_ee` (x0 of Eq. 41): IK from `home` (the scene's start posture, its torso
/// pitch replaced by `pitch`) within `limits`, the torso pitch narrowed to
/// `pitch +- HELD_BAND`.
fn held_torso_start(
    chain: &Chain,
    robot: &RobotConfig,
    limits: &Limits,
    scene: &BallDropScene,
    tp: usize,
    pitch: f64,
    mut home: Vec<f64>,
) -> Result<Vec<f64>> {
    let (mut lower, mut upper) = (limits.lower().to_vec(), limits.upper().to_vec());
    lower[tp] = pitch - HELD_BAND;
    upper[tp] = pitch + HELD_BAND;
    let held = Limits::new(lower, upper)?;
    home[tp] = pitch;
    let ee = chain.link(&robot.robot.end_effector)?;
    let [x, y, z] = scene.start_ee;
    let target = Point3::new(x, y, z);
    let sol = solve_position(
        chain,
        &held,
        ee,
        &Point3::origin(),
        &target,
        &home,
        &IkOptions::default(),
    )?;
    if sol.residual_m > 1e-4 {
        return Err(CdmpError::Unreachable {
            target: target.coords.into(),
            residual_m: sol.residual_m,
        });
    }
    Ok(sol.q)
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
        let mut posture = Vec::with_capacity(names.len());
        for n in &names {
            posture.push(*scene.start.get(n).ok_or_else(|| CdmpError::InvalidModel {
                source_name: "scenes.toml".into(),
                reason: format!("[ball_drop.start] has no entry for joint '{n}'"),
            })?);
        }
        if let Some(p) = settings.start_torso_pitch {
            posture = held_torso_start(&chain, robot, &limits, scene, tp, p, posture)?;
        }
        let mut start = Vec::with_capacity(names.len());
        for (i, n) in names.iter().enumerate() {
            let q = posture[i] + settings.start_offset.get(n).copied().unwrap_or(0.0);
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
        let primitive = learner::initial_policy(settings, &start, &goal, &limits)?;
        // every rollout of the CDMP (exploratory ones included) inside the robot's velocity and
        // acceleration limits too, when the robot config has them and `kinematic_limits` is on;
        // the control has no bound
        let primitive = match settings.policy {
            PolicyKind::Cdmp if settings.kinematic_limits => {
                primitive.with_kinematic_limits(robot.active_kinematic_limits(&chain)?)?
            }
            PolicyKind::Cdmp | PolicyKind::Dmp => primitive,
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
}
