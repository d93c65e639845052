//! PI²'s settings ([`Pi2Config`], checked by [`Pi2Config::validate`]) and the three choices they
//! make: the parameter units, what a rollout reports as its parameter norm, how noise is drawn.

use serde::{Deserialize, Serialize};

use crate::error::{CdmpError, Result};

/// The units of the shape parameters in which noise is drawn, norms are taken and the control cost
/// is charged. PI² runs in these units and maps its update back to the forcing weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ParameterUnits {
    /// The forcing-term weights as they are.
    #[default]
    Forcing,
    /// DMP-state units: weight `w_j` counts as `w_j c_j / (a_z b_z)`, the displacement of the
    /// DMP state (`xi` for a CDMP, rad for a plain DMP) that the weight causes, held, where its
    /// basis is active (`c_j` its centre in phase). A held noise of std 0.1 then moves the
    /// trajectory by the order of 0.1 (about 0.03-0.05 with independent noise on overlapping
    /// bases) early and late alike; equal forcing noise acts through the phase `s` and leaves the
    /// end of the movement unexplored.
    State,
}

/// What [`Rollout::theta_norm_sq`](super::Rollout::theta_norm_sq) reports for an exploratory
/// rollout (the evaluator may charge it, as the `g_N Theta^T Theta` term of Eq. 40 does).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ThetaNorm {
    /// `|Theta + eps|^2` of the rollout's (first) noisy parameters.
    #[default]
    Noisy,
    /// `|Theta|^2` of the noise-free policy: equal for all K rollouts of an update.
    NoiseFree,
    /// 0: the parameter cost is charged as the control cost of Eq. 34 instead.
    Omitted,
}

/// How exploration noise is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum NoiseMode {
    /// One sample per rollout, held for its whole duration (the usual default).
    #[default]
    PerRollout,
    /// A new sample at every time step (Eq. 32 as written).
    PerStep,
}

/// PI² settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Pi2Config {
    /// Rollouts per update (K).
    pub rollouts_per_update: usize,
    /// Initial standard deviation of the shape-weight noise (DMP-space forcing units).
    pub shape_noise_std: f64,
    /// Initial standard deviation of the goal noise (DMP space: `xi` for a CDMP).
    pub goal_noise_std: f64,
    /// Factor applied to both noise levels after every update, in (0, 1].
    pub noise_decay: f64,
    /// Per-rollout or per-step noise.
    pub noise_mode: NoiseMode,
    /// Sensitivity `h` of the cost-to-probability map (~10).
    pub h: f64,
    /// `R = control_cost * I` of Eq. 34 (0 disables the control cost).
    pub control_cost: f64,
    /// Use every k-th time step in the update (1 = all; the cost-to-go still sums all steps).
    pub update_stride: usize,
    /// Units of the shape noise, of the norms and of the control cost.
    pub parameter_units: ParameterUnits,
    /// What the rollouts report as `theta_norm_sq`.
    pub theta_norm: ThetaNorm,
    /// Per-DoF factor on the shape and goal noise (empty: 1 for every DoF). The units of that
    /// DoF's parameters scale with it.
    pub dof_noise_scale: Vec<f64>,
    /// Learn the shape weights.
    pub learn_shape: bool,
    /// Learn the goal.
    pub learn_goal: bool,
    /// Seed of the noise generator (ChaCha8): equal seeds give equal learning runs.
    pub seed: u64,
}

impl Default for Pi2Config {
    fn default() -> Self {
        Self {
            rollouts_per_update: 5,
            shape_noise_std: 20.0,
            goal_noise_std: 0.05,
            noise_decay: 0.98,
            noise_mode: NoiseMode::PerRollout,
            h: 10.0,
            control_cost: 0.0,
            update_stride: 1,
            parameter_units: ParameterUnits::Forcing,
            theta_norm: ThetaNorm::Noisy,
            dof_noise_scale: Vec::new(),
            learn_shape: true,
            learn_goal: true,
            seed: 1,
        }
    }
}

impl Pi2Config {
    /// Checks every setting; names the first one that is wrong.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, value: f64, reason: &str| {
            Err(CdmpError::InvalidParameter {
                field: format!("pi2.{field}"),
                value,
                reason: reason.into(),
            })
        };
        if !(2..=10_000).contains(&self.rollouts_per_update) {
            return bad(
                "rollouts_per_update",
                self.rollouts_per_update as f64,
                "must be in 2..=10000",
            );
        }
        for (f, v) in [
            ("shape_noise_std", self.shape_noise_std),
            ("goal_noise_std", self.goal_noise_std),
            ("control_cost", self.control_cost),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(f, v, "must be finite and >= 0");
            }
        }
        if !(self.noise_decay > 0.0 && self.noise_decay <= 1.0) {
            return bad("noise_decay", self.noise_decay, "must be in (0, 1]");
        }
        if !(self.h.is_finite() && self.h > 0.0) {
            return bad("h", self.h, "must be finite and > 0");
        }
        if self.update_stride == 0 {
            return bad("update_stride", 0.0, "must be >= 1");
        }
        for (d, &v) in self.dof_noise_scale.iter().enumerate() {
            if !(v.is_finite() && v > 0.0 && v <= 1e6) {
                return bad(
                    &format!("dof_noise_scale[{d}]"),
                    v,
                    "must be finite, > 0 and <= 1e6",
                );
            }
        }
        Ok(())
    }
}
