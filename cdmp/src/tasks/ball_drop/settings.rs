//! The task's settings (`[ball_drop]` of `config/learn.toml`, [`BallDropSettings`]) with the
//! experiment's defaults and their validation, and the choices they make: the initial policy, how
//! the parameter cost enters, CDMP or the plain-DMP control.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::dmp::ForcingScaling;
use crate::error::{parse_name, CdmpError, Result};
use crate::pi2::{BallDropWeights, ParameterUnits, Pi2Config};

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
        let table = [("cdmp", Self::Cdmp), ("dmp", Self::Dmp)];
        parse_name(s, &table, |_| "policy (use 'cdmp' or 'dmp')".into())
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
    /// Every CDMP rollout (exploratory ones too) also within the robot's velocity and
    /// acceleration limits (`cdmp::feasible`, when the robot config gives them); `false`: the
    /// tanh bound alone, as the paper explores (a deviation study).
    pub kinematic_limits: bool,
    /// Added to the scene's start posture, per joint [rad] (sensitivity studies).
    pub start_offset: BTreeMap<String, f64>,
    /// Torso pitch of the start posture [rad] (`None`: the scene's `[ball_drop.start]`). When
    /// set, the start is the IK solution for the scene's `start_ee` (x0 of Eq. 41) from
    /// `[ball_drop.start]` with the torso pitch held at this value: the hand starts at x0
    /// exactly, with another torso posture (the start-posture study; `start_offset` is added
    /// after it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_torso_pitch: Option<f64>,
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
            kinematic_limits: true,
            start_offset: BTreeMap::new(),
            start_torso_pitch: None,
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
        if let Some(p) = self.start_torso_pitch {
            if !(p.is_finite() && lo < p && p < hi) {
                return bad(
                    "start_torso_pitch",
                    p,
                    "must be finite and strictly inside torso_pitch_bounds",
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
