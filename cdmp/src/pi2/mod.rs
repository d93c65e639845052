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

mod costs;
mod weighting;

pub use costs::{ball_drop_cost, ball_drop_cost_resampled, BallDropWeights, ViaPointTask};
pub use weighting::{costs_to_weights, project, time_average};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::coupling::{Coupling, NoCoupling};
use crate::dmp::{Primitive, RolloutOptions, Trajectory};
use crate::error::{check_finite, CdmpError, Result};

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

/// What [`Rollout::theta_norm_sq`] reports for an exploratory rollout (the evaluator may charge
/// it, as the `g_N Theta^T Theta` term of Eq. 40 does).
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

/// Noise of one rollout: per update step (index into the strided steps) or constant.
struct Noise {
    shape: Vec<Vec<f64>>, // [stored step][dof * n_basis]
    goal: Vec<f64>,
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
}

/// The rollouts of one update, drawn by [`Pi2::explore`], to be scored and [`Pi2::apply`]-ed.
pub struct Batch {
    noises: Vec<Noise>,
    rollouts: Vec<Rollout>,
    with_evaluation: bool,
    shape_std: f64,
    goal_std: f64,
    update: usize,
}

impl Batch {
    /// The rollouts to score, in order: the noise-free one first when the batch has it.
    pub fn rollouts(&self) -> &[Rollout] {
        &self.rollouts
    }
}

#[cfg(test)]
mod tests;
