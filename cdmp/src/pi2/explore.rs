//! Exploration: the noise of one update's K rollouts (ChaCha8, Box-Muller), the noisy rollouts
//! (Eq. 32-33, noise per rollout or per step) and the [`Batch`] they form.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{NoiseMode, Pi2, Rollout, ThetaNorm};
use crate::coupling::Coupling;
use crate::dmp::{Primitive, Trajectory};
use crate::error::Result;

/// Standard normal samples (Box-Muller on the ChaCha8 stream, so runs are reproducible across
/// platforms and crate versions).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    loop {
        let u1: f64 = rng.random();
        let u2: f64 = rng.random();
        if u1 > 1e-300 {
            return (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        }
    }
}

/// Noise of one rollout: per update step (index into the strided steps) or constant.
pub(super) struct Noise {
    pub(super) shape: Vec<Vec<f64>>, // [stored step][dof * n_basis]
    pub(super) goal: Vec<f64>,
}

/// The rollouts of one update, drawn by [`Pi2::explore`], to be scored and [`Pi2::apply`]-ed.
pub struct Batch {
    pub(super) noises: Vec<Noise>,
    pub(super) rollouts: Vec<Rollout>,
    /// The first rollout is the noise-free one of the current policy.
    pub(super) with_evaluation: bool,
    pub(super) shape_std: f64,
    pub(super) goal_std: f64,
    /// The learner's update count when the batch was drawn.
    pub(super) update: usize,
}

impl Batch {
    /// The rollouts to score, in order: the noise-free one first when the batch has it.
    pub fn rollouts(&self) -> &[Rollout] {
        &self.rollouts
    }
}

impl Pi2 {
    /// The rollouts of the next update: K exploratory ones with fresh noise and, when
    /// `with_evaluation`, first the noise-free rollout of the current policy (the evaluation of
    /// the previous update, which does not feed this one). Evaluate [`Batch::rollouts`] in one
    /// call (they may run in parallel), then [`Pi2::apply`] the costs. Draws the same noise as
    /// [`Pi2::next_iter`]: a run with overlapped evaluations learns exactly the same.
    ///
    /// # Errors
    /// A rollout that fails (bad state).
    pub fn explore<C: Coupling + ?Sized>(
        &mut self,
        coupling: &mut C,
        with_evaluation: bool,
    ) -> Result<Batch> {
        let k_roll = self.cfg.rollouts_per_update;
        let n_samples = self.n_samples();
        let stride = self.cfg.update_stride;
        let steps: Vec<usize> = (0..n_samples).step_by(stride).collect();
        // per-step noise is resampled at each update step (held in between when stride > 1)
        let n_noise = match self.cfg.noise_mode {
            NoiseMode::PerRollout => 1,
            NoiseMode::PerStep => steps.len(),
        };
        let shape_std = if self.cfg.learn_shape {
            self.shape_std
        } else {
            0.0
        };
        let goal_std = if self.cfg.learn_goal {
            self.goal_std
        } else {
            0.0
        };
        let noises = self.draw_noises(n_noise, shape_std, goal_std);
        let mut rollouts = Vec::with_capacity(k_roll + 1);
        if with_evaluation {
            rollouts.push(Rollout {
                trajectory: self.current_trajectory(coupling)?,
                theta_norm_sq: self.theta_norm_sq(),
                exploratory: false,
            });
        }
        for noise in &noises {
            let trajectory = self.noisy_rollout(noise, stride, coupling)?;
            let theta = match self.cfg.theta_norm {
                ThetaNorm::Noisy => self
                    .parameters()
                    .iter()
                    .zip(&noise.shape[0])
                    .map(|(w, e)| (w + e) * (w + e))
                    .sum(),
                ThetaNorm::NoiseFree => self.theta_norm_sq(),
                ThetaNorm::Omitted => 0.0,
            };
            rollouts.push(Rollout {
                trajectory,
                theta_norm_sq: theta,
                exploratory: true,
            });
        }
        Ok(Batch {
            noises,
            rollouts,
            with_evaluation,
            shape_std,
            goal_std,
            update: self.update,
        })
    }

    /// The noise of one update's K rollouts (shape per noise step, goal), `std`s as given.
    fn draw_noises(&mut self, n_noise: usize, shape_std: f64, goal_std: f64) -> Vec<Noise> {
        let (k_roll, n, nb) = (
            self.cfg.rollouts_per_update,
            self.policy.n_dofs(),
            self.policy.n_basis(),
        );
        let mut noises = Vec::with_capacity(k_roll);
        for _ in 0..k_roll {
            let shape = (0..n_noise)
                .map(|_| {
                    (0..n * nb)
                        .map(|_| shape_std * gaussian(&mut self.rng))
                        .collect()
                })
                .collect();
            let goal = (0..n)
                .map(|d| goal_std * self.dof_scale[d] * gaussian(&mut self.rng))
                .collect();
            noises.push(Noise { shape, goal });
        }
        noises
    }

    /// Runs one rollout with the given noise; `steps` are the stored steps of per-step noise.
    fn noisy_rollout<C: Coupling + ?Sized>(
        &self,
        noise: &Noise,
        steps_per_noise: usize,
        coupling: &mut C,
    ) -> Result<Trajectory> {
        let goal: Vec<f64> = self
            .goal
            .iter()
            .zip(&noise.goal)
            .map(|(g, e)| g + e)
            .collect();
        let mut it = self.policy.integrator_dmp_space(
            self.policy.to_dmp_space("start", &self.start)?,
            self.goal.clone(),
            self.opts.tau,
        )?;
        // Eq. 33: the goal system relaxes towards the noisy goal
        it.set_goal_dmp_space(&goal)?;
        let base = self.policy.weights().to_vec();
        let scale = &self.scale;
        let set = |it: &mut crate::dmp::Integrator, e: &[f64]| {
            for (((w, b), e), s) in it.weights_mut().iter_mut().zip(&base).zip(e).zip(scale) {
                *w = b + s * e;
            }
        };
        if noise.shape.len() == 1 {
            set(&mut it, &noise.shape[0]);
            return Primitive::run(it, &self.opts, self.policy.tau(), coupling);
        }
        // per-step noise: a new sample every `steps_per_noise` steps
        crate::dmp::Integrator::check_dt(self.opts.dt)?;
        let n_samples = self.n_samples();
        it.prepare_grid(self.opts.dt, n_samples.saturating_sub(1));
        let n = it.n_dofs();
        let mut tr = Trajectory {
            n_dofs: n,
            times: Vec::with_capacity(n_samples),
            positions: Vec::with_capacity(n_samples * n),
            velocities: Vec::with_capacity(n_samples * n),
            accelerations: Vec::with_capacity(n_samples * n),
            bound_activity: Default::default(),
        };
        for k in 0..n_samples {
            let idx = (k / steps_per_noise).min(noise.shape.len() - 1);
            set(&mut it, &noise.shape[idx]);
            let out = if k + 1 < n_samples {
                it.step(self.opts.dt, coupling)
            } else {
                it.current(coupling)
            };
            tr.times.push(k as f64 * self.opts.dt);
            tr.positions.extend_from_slice(out.y);
            tr.velocities.extend_from_slice(out.dy);
            tr.accelerations.extend_from_slice(out.ddy);
        }
        tr.bound_activity = it.bound_activity();
        Ok(tr)
    }
}
