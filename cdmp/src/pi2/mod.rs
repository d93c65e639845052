//! PI² — Policy Improvement with Path Integrals (Theodorou et al. 2010, the paper's ref. [19]),
//! per time step, over the shape weights and the goal of every DoF of a (C)DMP, **in DMP space**:
//! for a CDMP that is the exogenous space, so every exploratory trajectory respects the limits.
//!
//! One update (Eq. 32-39):
//!
//! * K rollouts with noisy parameters: `f = g_t^T (Theta + eps_t)` (Eq. 32) and the goal system
//!   relaxing to `g + eps_g` (Eq. 33). Noise per rollout (constant over the rollout, the usual
//!   practical default) or per step (the paper's form).
//! * Cost-to-go of rollout k from step i (Eq. 34): `S_ik = phi_N + sum_{j>=i} r_j + 1/2 sum_{j>i}
//!   (Theta + M_j eps_j)^T R (Theta + M_j eps_j)` with `M_j = R^-1 g_j g_j^T / (g_j^T R^-1 g_j)`.
//! * Probabilities `P_ik = exp(-h (S_ik - min_k S_ik) / (max_k S_ik - min_k S_ik))`, normalised
//!   over k per step (uniform when all costs are equal) — [`costs_to_weights`].
//! * `dTheta_i = sum_k P_ik M_ik eps_ik` (Eq. 35); time average weighted by `(N - i) psi_j,i`
//!   (Eq. 36); `Theta += dTheta` (Eq. 37); `g += sum_k P_0k eps_g,k` (Eq. 38-39).
//! * The exploration noise may decay by a constant factor after each update (1: none).
//! * Units ([`ParameterUnits`]): PI² runs on `w / scale` with `scale` per weight (1 for forcing
//!   units; `a_z b_z / c_j` for state units, times a per-DoF factor), noise, projection,
//!   control cost and norms included, and maps the update back to the forcing weights.
//!
//! The learner is shaped like an argmin solver: a [`RolloutEvaluator`] (the problem: batch cost of
//! K trajectories, so rollouts may run in parallel on several simulators) and [`Pi2::next_iter`].
//!
//! Files: [`Pi2Config`] and its choices in `config.rs`, the evaluator's interface in
//! `evaluator.rs`, the noise and the exploratory rollouts in `explore.rs`, the update in
//! `update.rs`, the ball-drop and via-point costs in `costs.rs`, the probability weighting and
//! the projection in `weighting.rs`.

mod config;
mod costs;
mod evaluator;
mod explore;
mod update;
mod weighting;

pub use config::{NoiseMode, ParameterUnits, Pi2Config, ThetaNorm};
pub use costs::{ball_drop_cost, ball_drop_cost_resampled, BallDropWeights, ViaPointTask};
pub use evaluator::{Rollout, RolloutCost, RolloutEvaluator, UpdateReport};
pub use explore::Batch;
pub use weighting::{costs_to_weights, project, time_average};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::coupling::{Coupling, NoCoupling};
use crate::dmp::{Primitive, RolloutOptions, Trajectory};
use crate::error::{CdmpError, Result};

/// The PI² learner of a primitive's shape and goal.
pub struct Pi2 {
    cfg: Pi2Config,
    policy: Primitive,
    start: Vec<f64>,
    goal: Vec<f64>,
    opts: RolloutOptions,
    rng: ChaCha8Rng,
    update: usize,
    shape_std: f64,
    goal_std: f64,
    /// Forcing units per parameter unit, per weight (`n_dofs * n_basis`).
    scale: Vec<f64>,
    /// Goal noise factor per DoF.
    dof_scale: Vec<f64>,
}

impl Pi2 {
    /// A learner starting from `policy`, rolled out from `start` (joint space) towards its goal in
    /// DMP space `goal` (the learned parameter), with `opts`.
    pub fn new(
        cfg: Pi2Config,
        policy: Primitive,
        start: &[f64],
        goal: &[f64],
        opts: RolloutOptions,
    ) -> Result<Self> {
        cfg.validate()?;
        policy.to_dmp_space("start", start)?;
        let goal_x = policy.to_dmp_space("goal", goal)?;
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let (n, nb) = (policy.n_dofs(), policy.n_basis());
        let dof_scale = if cfg.dof_noise_scale.is_empty() {
            vec![1.0; n]
        } else {
            if cfg.dof_noise_scale.len() != n {
                return Err(CdmpError::SizeMismatch {
                    field: "pi2.dof_noise_scale".into(),
                    actual: cfg.dof_noise_scale.len(),
                    expected: n,
                });
            }
            cfg.dof_noise_scale.clone()
        };
        let per_basis: Vec<f64> = match cfg.parameter_units {
            ParameterUnits::Forcing => vec![1.0; nb],
            ParameterUnits::State => {
                let k = policy.config().alpha_z * policy.config().beta_z;
                policy.basis().centres().iter().map(|c| k / c).collect()
            }
        };
        let scale = (0..n * nb)
            .map(|i| dof_scale[i / nb] * per_basis[i % nb])
            .collect();
        Ok(Self {
            scale,
            dof_scale,
            shape_std: cfg.shape_noise_std,
            goal_std: cfg.goal_noise_std,
            cfg,
            policy,
            start: start.to_vec(),
            goal: goal_x,
            opts,
            rng,
            update: 0,
        })
    }

    /// The current policy (weights updated in place).
    pub fn policy(&self) -> &Primitive {
        &self.policy
    }

    /// The current goal in DMP space.
    pub fn goal_dmp_space(&self) -> &[f64] {
        &self.goal
    }

    /// The current goal in joint space (inside the limits for a CDMP).
    pub fn goal(&self) -> Vec<f64> {
        match self.policy.limits() {
            Some(l) => (0..self.goal.len())
                .map(|i| l.position(i, self.goal[i]))
                .collect(),
            None => self.goal.clone(),
        }
    }

    /// Updates done so far.
    pub fn updates(&self) -> usize {
        self.update
    }

    /// The primitive with the learned goal as its default goal (to save as a skill).
    pub fn learned_primitive(&self) -> Result<Primitive> {
        let mut p = self.policy.clone();
        p.set_goal(&self.goal())?;
        Ok(p)
    }

    /// Noise-free rollout of the current policy.
    pub fn current_trajectory<C: Coupling + ?Sized>(&self, coupling: &mut C) -> Result<Trajectory> {
        let it = self.policy.integrator_dmp_space(
            self.policy.to_dmp_space("start", &self.start)?,
            self.goal.clone(),
            self.opts.tau,
        )?;
        Primitive::run(it, &self.opts, self.policy.tau(), coupling)
    }

    /// `|Theta|^2` of the current policy in [`Pi2Config::parameter_units`].
    pub fn theta_norm_sq(&self) -> f64 {
        self.policy
            .weights()
            .iter()
            .zip(&self.scale)
            .map(|(w, s)| (w / s) * (w / s))
            .sum()
    }

    /// The shape weights of the current policy in [`Pi2Config::parameter_units`].
    pub fn parameters(&self) -> Vec<f64> {
        self.policy
            .weights()
            .iter()
            .zip(&self.scale)
            .map(|(w, s)| w / s)
            .collect()
    }

    fn n_samples(&self) -> usize {
        let tau = self.opts.tau.unwrap_or(self.policy.tau());
        let duration = self.opts.duration.unwrap_or(tau);
        (duration / self.opts.dt).round() as usize + 1
    }

    /// One PI² update with K exploratory rollouts scored by `evaluator`, then a noise-free
    /// evaluation rollout of the updated policy. Returns the update's statistics.
    pub fn next_iter<E: RolloutEvaluator + ?Sized>(
        &mut self,
        evaluator: &mut E,
    ) -> Result<UpdateReport> {
        self.next_iter_coupled(evaluator, &mut NoCoupling)
    }

    /// The noise-free rollout of the current policy scored alone by `evaluator` (also the
    /// evaluation of the last update when evaluations are overlapped).
    ///
    /// # Errors
    /// The evaluator's.
    pub fn evaluate_current<E: RolloutEvaluator + ?Sized, C: Coupling + ?Sized>(
        &self,
        evaluator: &mut E,
        coupling: &mut C,
    ) -> Result<RolloutCost> {
        let eval = Rollout {
            trajectory: self.current_trajectory(coupling)?,
            theta_norm_sq: self.theta_norm_sq(),
            exploratory: false,
        };
        let ec = evaluator.evaluate(std::slice::from_ref(&eval))?;
        ec.into_iter()
            .next()
            .ok_or_else(|| CdmpError::SizeMismatch {
                field: "evaluator costs".into(),
                actual: 0,
                expected: 1,
            })
    }

    /// As [`Pi2::next_iter`] with a coupling term active in every rollout (e.g. an obstacle field).
    pub fn next_iter_coupled<E: RolloutEvaluator + ?Sized, C: Coupling + ?Sized>(
        &mut self,
        evaluator: &mut E,
        coupling: &mut C,
    ) -> Result<UpdateReport> {
        let batch = self.explore(coupling, false)?;
        let costs = evaluator.evaluate(batch.rollouts())?;
        let (mut report, _) = self.apply(batch, costs)?;
        let ec = self.evaluate_current(evaluator, coupling)?;
        report.eval_cost = ec.total();
        report.eval_success = ec.success;
        Ok(report)
    }
}

#[cfg(test)]
mod tests;
