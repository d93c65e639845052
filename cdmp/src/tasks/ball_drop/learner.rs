//! The learner's side of the task: the initial policy (a CDMP, or the plain-DMP control) and
//! the PI² learner with what the task decides of its settings.

use super::{BallDropSettings, BallDropTask, InitialPolicy, ParameterCost, PolicyKind};
use crate::dmp::{Demonstration, DmpConfig, Primitive};
use crate::error::{CdmpError, Result};
use crate::pi2::{Pi2, Pi2Config, ThetaNorm};
use crate::Limits;

/// The initial policy from `start` to `goal` over the settings' duration: a CDMP within `limits`,
/// or for the control a plain DMP (same demonstration, joint space).
pub(super) fn initial_policy(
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

impl BallDropTask {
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
}
