//! What PI² hands its problem and gets back: [`Rollout`]s to score by a [`RolloutEvaluator`],
//! their [`RolloutCost`]s, and the [`UpdateReport`] of one update.

use serde::{Deserialize, Serialize};

use crate::dmp::Trajectory;
use crate::error::Result;

/// One exploratory (or evaluation) rollout handed to the evaluator.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// The joint-space trajectory (inside the limits for a CDMP).
    pub trajectory: Trajectory,
    /// Squared norm of the shape parameters used (`Theta^T Theta`, for Eq. 40's `g_N` term).
    pub theta_norm_sq: f64,
    /// An exploratory rollout (noisy), or the noise-free evaluation of the policy.
    pub exploratory: bool,
}

/// What the evaluator returns for one rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutCost {
    /// Immediate cost of each sample `r_t` (length = samples of the trajectory).
    pub per_step: Vec<f64>,
    /// Terminal cost `phi_N`.
    pub terminal: f64,
    /// Task outcome (e.g. ball in cup).
    pub success: bool,
}

impl RolloutCost {
    /// Total cost `phi_N + sum r_t`.
    pub fn total(&self) -> f64 {
        self.terminal + self.per_step.iter().sum::<f64>()
    }
}

/// The problem: costs of a batch of rollouts (may run them in parallel, e.g. on several
/// simulators). Must return one cost per rollout, in order.
pub trait RolloutEvaluator {
    /// Executes and scores `rollouts`.
    fn evaluate(&mut self, rollouts: &[Rollout]) -> Result<Vec<RolloutCost>>;
}

impl<F> RolloutEvaluator for F
where
    F: FnMut(&[Rollout]) -> Result<Vec<RolloutCost>>,
{
    fn evaluate(&mut self, rollouts: &[Rollout]) -> Result<Vec<RolloutCost>> {
        self(rollouts)
    }
}

/// Statistics of one update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UpdateReport {
    /// 1-based update index.
    pub update: usize,
    /// Total cost of each exploratory rollout.
    pub rollout_costs: Vec<f64>,
    /// Outcome of each exploratory rollout.
    pub rollout_success: Vec<bool>,
    /// Cost of the noise-free rollout of the updated policy.
    pub eval_cost: f64,
    /// Outcome of that rollout.
    pub eval_success: bool,
    /// Shape noise std used in this update.
    pub shape_noise_std: f64,
    /// Goal noise std used in this update.
    pub goal_noise_std: f64,
}
