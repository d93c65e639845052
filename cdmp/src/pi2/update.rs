//! One update from the costs of a [`Batch`] (Eq. 34-39): cost-to-go with the control cost,
//! probabilities per step, the projected and time-averaged shape update, the goal update.

use super::explore::{Batch, Noise};
use super::{costs_to_weights, project, time_average, Pi2, RolloutCost, UpdateReport};
use crate::error::{check_finite, CdmpError, Result};

impl Pi2 {
    /// Applies one update from the costs of `batch`'s rollouts (in order). Returns the update's
    /// report (its `eval_cost` is NaN and `eval_success` false: the updated policy is evaluated
    /// later) and the cost of the batch's noise-free rollout, if it had one.
    ///
    /// # Errors
    /// A batch of another update, costs of the wrong number or length, or not finite.
    pub fn apply(
        &mut self,
        batch: Batch,
        mut costs: Vec<RolloutCost>,
    ) -> Result<(UpdateReport, Option<RolloutCost>)> {
        if batch.update != self.update {
            return Err(CdmpError::InvalidModel {
                source_name: "PI² batch".into(),
                reason: format!(
                    "drawn for update {} but the learner is at update {}",
                    batch.update + 1,
                    self.update + 1
                ),
            });
        }
        let k_roll = self.cfg.rollouts_per_update;
        let n_samples = self.n_samples();
        Self::check_costs(&costs, batch.rollouts.len(), n_samples)?;
        let eval = if batch.with_evaluation {
            Some(costs.remove(0))
        } else {
            None
        };
        Self::check_costs(&costs, k_roll, n_samples)?;
        let noises = batch.noises;
        let stride = self.cfg.update_stride;
        let steps: Vec<usize> = (0..n_samples).step_by(stride).collect();
        let psi = self.activations(&steps);
        let s_to_go = self.cost_to_go(&costs, &noises, &psi, &steps, n_samples);
        // probabilities per step (Eq. 35's P), parameter update per step, time average (Eq. 36)
        let probs: Vec<Vec<f64>> = s_to_go
            .iter()
            .map(|s| costs_to_weights(s, self.cfg.h))
            .collect();
        if self.cfg.learn_shape {
            self.update_shape(&noises, &probs, &psi, &steps, n_samples)?;
        }
        if self.cfg.learn_goal {
            self.update_goal(&noises, &probs[0]);
        }
        self.update += 1;
        let report = UpdateReport {
            update: self.update,
            // S_0k of Eq. 34: the evaluator's cost plus the control cost, when charged
            rollout_costs: s_to_go[0].clone(),
            rollout_success: costs.iter().map(|c| c.success).collect(),
            eval_cost: f64::NAN,
            eval_success: false,
            shape_noise_std: batch.shape_std,
            goal_noise_std: batch.goal_std,
        };
        self.shape_std *= self.cfg.noise_decay;
        self.goal_std *= self.cfg.noise_decay;
        Ok((report, eval))
    }

    /// Normalised basis activations at the update steps (the phase does not depend on noise).
    fn activations(&self, steps: &[usize]) -> Vec<Vec<f64>> {
        let tau = self.opts.tau.unwrap_or(self.policy.tau());
        let alpha_s = self.policy.config().alpha_s;
        let basis = self.policy.basis();
        let nb = self.policy.n_basis();
        steps
            .iter()
            .map(|&i| {
                let s = (-alpha_s * i as f64 * self.opts.dt / tau).exp();
                let mut v = vec![0.0; nb];
                basis.normalized(s, &mut v);
                v
            })
            .collect()
    }

    /// Cost-to-go `S_ik` (Eq. 34) at the update steps: reverse cumulative sums of `r` plus
    /// `phi_N`, plus the control cost of the projected noise when `control_cost > 0`.
    fn cost_to_go(
        &self,
        costs: &[RolloutCost],
        noises: &[Noise],
        psi: &[Vec<f64>],
        steps: &[usize],
        n_samples: usize,
    ) -> Vec<Vec<f64>> {
        let (n, nb) = (self.policy.n_dofs(), self.policy.n_basis());
        let mut s_to_go = vec![vec![0.0; costs.len()]; steps.len()];
        for (k, c) in costs.iter().enumerate() {
            let mut acc = c.terminal;
            let mut tail = vec![0.0; n_samples + 1];
            for j in (0..n_samples).rev() {
                acc += c.per_step[j];
                tail[j] = acc;
            }
            for (si, &i) in steps.iter().enumerate() {
                s_to_go[si][k] = tail[i];
            }
        }
        if self.cfg.control_cost > 0.0 {
            let theta = self.parameters();
            let mut m_eps = vec![0.0; nb];
            let mut g = vec![0.0; nb];
            for (k, noise) in noises.iter().enumerate() {
                // control cost per stored step, accumulated backwards
                let mut acc = 0.0;
                for si in (0..steps.len()).rev() {
                    s_to_go[si][k] += acc;
                    let e = &noise.shape[si.min(noise.shape.len() - 1)];
                    let mut c = 0.0;
                    for d in 0..n {
                        self.basis_in_units(&psi[si], d, &mut g);
                        project(&g, &e[d * nb..(d + 1) * nb], &mut m_eps);
                        for j in 0..nb {
                            let v = theta[d * nb + j] + m_eps[j];
                            c += v * v;
                        }
                    }
                    acc += 0.5 * self.cfg.control_cost * c * self.cfg.update_stride as f64;
                }
            }
        }
        s_to_go
    }

    /// The basis vector `g_t` of DoF `d` in parameter units (`f = g^T w = (g * scale)^T (w /
    /// scale)`), so that the projection `M_t` of Eq. 34 acts on the parameters PI² explores.
    fn basis_in_units(&self, psi: &[f64], d: usize, out: &mut [f64]) {
        let nb = out.len();
        for (j, o) in out.iter_mut().enumerate() {
            *o = psi[j] * self.scale[d * nb + j];
        }
    }

    /// The shape update: per-step probability-weighted projected noise, time-averaged (Eq. 36).
    fn update_shape(
        &mut self,
        noises: &[Noise],
        probs: &[Vec<f64>],
        psi: &[Vec<f64>],
        steps: &[usize],
        n_samples: usize,
    ) -> Result<()> {
        let (n, nb) = (self.policy.n_dofs(), self.policy.n_basis());
        let mut new_w = self.policy.weights().to_vec();
        let mut m_eps = vec![0.0; nb];
        let mut g = vec![0.0; nb];
        for d in 0..n {
            let mut per_step = Vec::with_capacity(steps.len());
            for si in 0..steps.len() {
                let mut dtheta = vec![0.0; nb];
                self.basis_in_units(&psi[si], d, &mut g);
                for (k, noise) in noises.iter().enumerate() {
                    let e = &noise.shape[si.min(noise.shape.len() - 1)];
                    project(&g, &e[d * nb..(d + 1) * nb], &mut m_eps);
                    for j in 0..nb {
                        dtheta[j] += probs[si][k] * m_eps[j];
                    }
                }
                per_step.push(dtheta);
            }
            let avg = time_average(&per_step, psi, steps, n_samples);
            for j in 0..nb {
                new_w[d * nb + j] += self.scale[d * nb + j] * avg[j];
            }
        }
        self.policy.set_weights(&new_w)
    }

    /// The goal update of Eq. 38 from the probabilities at t = 0 (`probs0`), kept inside the
    /// capped exogenous range of a CDMP.
    fn update_goal(&mut self, noises: &[Noise], probs0: &[f64]) {
        for d in 0..self.policy.n_dofs() {
            let dg: f64 = noises
                .iter()
                .zip(probs0)
                .map(|(nz, p)| p * nz.goal[d])
                .sum();
            self.goal[d] += dg;
        }
        if self.policy.limits().is_some() {
            for g in &mut self.goal {
                *g = g.clamp(-crate::bounded::XI_MAX, crate::bounded::XI_MAX);
            }
        }
    }

    /// Checks the evaluator's answer for `k_roll` rollouts of `n_samples` samples.
    fn check_costs(costs: &[RolloutCost], k_roll: usize, n_samples: usize) -> Result<()> {
        if costs.len() != k_roll {
            return Err(CdmpError::SizeMismatch {
                field: "evaluator costs".into(),
                actual: costs.len(),
                expected: k_roll,
            });
        }
        for (k, c) in costs.iter().enumerate() {
            if c.per_step.len() != n_samples {
                return Err(CdmpError::SizeMismatch {
                    field: format!("evaluator costs[{k}].per_step"),
                    actual: c.per_step.len(),
                    expected: n_samples,
                });
            }
            check_finite(&format!("evaluator costs[{k}].per_step"), &c.per_step)?;
            check_finite(&format!("evaluator costs[{k}].terminal"), &[c.terminal])?;
        }
        Ok(())
    }
}
