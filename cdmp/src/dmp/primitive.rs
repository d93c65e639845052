//! A learned movement primitive (DMP or CDMP): imitation, rollout, and JSON persistence.

use serde::{Deserialize, Serialize};

use crate::bounded::Limits;
use crate::error::{check_finite, check_len, CdmpError, Result};
use crate::feasible::KinematicLimits;

use super::imitation::{fit_weights, Gradient};
use super::phase::PhaseCache;
use super::{
    Basis, Demonstration, DmpConfig, DofScaling, ForcingScaling, ImitationReport, Integrator,
};

/// Where the DMP state lives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Space {
    /// A plain DMP on joint positions: no bound.
    Joint,
    /// A CDMP on the exogenous state `xi` of [`crate::bounded`]: positions stay inside `limits`.
    Bounded {
        /// Per-DoF limits.
        limits: Limits,
    },
}

/// Options of a whole-plan rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RolloutOptions {
    /// Integration step and sample period [s].
    pub dt: f64,
    /// Length of the rollout [s]; `None` = `tau`.
    pub duration: Option<f64>,
    /// Temporal scaling [s]; `None` = the demonstration's duration.
    pub tau: Option<f64>,
}

impl Default for RolloutOptions {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            duration: None,
            tau: None,
        }
    }
}

/// A movement primitive: a DMP or, with limits, a CDMP.
///
/// # Examples
/// ```
/// use cdmp::{DmpConfig, Limits, NoCoupling, Primitive, RolloutOptions};
/// let lim = Limits::new(vec![-1.0], vec![1.0]).unwrap();
/// let p = Primitive::min_jerk(&DmpConfig::with_basis(10), &[0.0], &[0.5], 1.0, Some(lim)).unwrap();
/// let tr = p.rollout(&[0.0], &[0.9], &RolloutOptions::default(), &mut NoCoupling).unwrap();
/// assert!(tr.positions.iter().all(|&y| y > -1.0 && y < 1.0));
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PrimitiveFile", into = "PrimitiveFile")]
pub struct Primitive {
    config: DmpConfig,
    basis: Basis,
    space: Space,
    tau: f64,
    start: Vec<f64>,
    goal: Vec<f64>,
    weights: Vec<f64>,
    scaling: Vec<DofScaling>,
    report: ImitationReport,
    kinematic_limits: Option<KinematicLimits>,
    /// Activations of the last rollout grid (not part of the value; shared by clones).
    phase_cache: PhaseCache,
}

/// On-disk form of a primitive (`{"format": "cdmp.primitive", "version": 1, ...}`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PrimitiveFile {
    format: String,
    version: u32,
    config: DmpConfig,
    space: Space,
    tau: f64,
    start: Vec<f64>,
    goal: Vec<f64>,
    weights: Vec<f64>,
    scaling: Vec<DofScaling>,
    #[serde(default)]
    report: ImitationReport,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    kinematic_limits: Option<KinematicLimits>,
}

const FORMAT: &str = "cdmp.primitive";

impl From<Primitive> for PrimitiveFile {
    fn from(p: Primitive) -> Self {
        Self {
            format: FORMAT.into(),
            version: 1,
            config: p.config,
            space: p.space,
            tau: p.tau,
            start: p.start,
            goal: p.goal,
            weights: p.weights,
            scaling: p.scaling,
            report: p.report,
            kinematic_limits: p.kinematic_limits,
        }
    }
}

impl TryFrom<PrimitiveFile> for Primitive {
    type Error = CdmpError;
    fn try_from(f: PrimitiveFile) -> Result<Self> {
        let bad = |reason: String| CdmpError::InvalidModel {
            source_name: "primitive".into(),
            reason,
        };
        if f.format != FORMAT || f.version != 1 {
            return Err(bad(format!(
                "format '{}' version {} (expected '{FORMAT}' version 1)",
                f.format, f.version
            )));
        }
        f.config.validate()?;
        let n = f.start.len();
        if n == 0 {
            return Err(bad("no degrees of freedom".into()));
        }
        check_len("primitive.goal", f.goal.len(), n)?;
        check_len("primitive.scaling", f.scaling.len(), n)?;
        check_len("primitive.weights", f.weights.len(), n * f.config.n_basis)?;
        check_finite("primitive.start", &f.start)?;
        check_finite("primitive.goal", &f.goal)?;
        check_finite("primitive.weights", &f.weights)?;
        if !(f.tau.is_finite() && f.tau > 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: "primitive.tau".into(),
                value: f.tau,
                reason: "must be finite and > 0".into(),
            });
        }
        for (i, s) in f.scaling.iter().enumerate() {
            if let DofScaling::Amplitude { amplitude } = s {
                if !(amplitude.is_finite() && *amplitude != 0.0) {
                    return Err(CdmpError::InvalidParameter {
                        field: format!("primitive.scaling[{i}].amplitude"),
                        value: *amplitude,
                        reason: "must be finite and non-zero".into(),
                    });
                }
            }
        }
        if let Space::Bounded { limits } = &f.space {
            // re-validate (serde bypasses the checked constructor)
            let limits = Limits::new(limits.lower().to_vec(), limits.upper().to_vec())?;
            check_len("primitive.space.limits", limits.n_dofs(), n)?;
        }
        if let Some(k) = &f.kinematic_limits {
            // re-validate (serde bypasses the checked constructor)
            let k = KinematicLimits::new(k.v_max().to_vec(), k.a_max().to_vec())?;
            check_len("primitive.kinematic_limits", k.n_dofs(), n)?;
            if !matches!(f.space, Space::Bounded { .. }) {
                return Err(bad("kinematic limits need position limits (a CDMP)".into()));
            }
        }
        let basis = Basis::new(f.config.n_basis, f.config.alpha_s, f.config.width_factor);
        Ok(Self {
            config: f.config,
            basis,
            space: f.space,
            tau: f.tau,
            start: f.start,
            goal: f.goal,
            weights: f.weights,
            scaling: f.scaling,
            report: f.report,
            kinematic_limits: f.kinematic_limits,
            phase_cache: PhaseCache::default(),
        })
    }
}

impl Primitive {
    /// Learns a primitive from a demonstration. With `limits` it is a CDMP: every demonstration
    /// sample must lie strictly inside them (or is pulled inside by `cfg.boundary`, which the
    /// report lists); the fit happens in exogenous space.
    pub fn imitate(cfg: &DmpConfig, demo: &Demonstration, limits: Option<Limits>) -> Result<Self> {
        cfg.validate()?;
        demo.validate()?;
        let n = demo.n_dofs();
        if let Some(l) = &limits {
            check_len("limits", l.n_dofs(), n)?;
        }
        let ns = demo.len();
        let t0 = demo.times[0];
        let times: Vec<f64> = demo.times.iter().map(|t| t - t0).collect();
        let tau = times[ns - 1];
        let mut report = ImitationReport::default();
        // DMP-space positions per DoF
        let mut x = vec![vec![0.0; ns]; n];
        for (k, row) in demo.positions.iter().enumerate() {
            for i in 0..n {
                x[i][k] = match &limits {
                    Some(l) => {
                        let (xi, adj) = l
                            .to_exogenous("demonstration.positions", i, row[i], cfg.boundary)
                            .map_err(|e| match e {
                                CdmpError::OutsideLimits {
                                    field,
                                    dof,
                                    name,
                                    value,
                                    lower,
                                    upper,
                                } => CdmpError::OutsideLimits {
                                    field: format!("{field}[{k}]"),
                                    dof,
                                    name,
                                    value,
                                    lower,
                                    upper,
                                },
                                other => other,
                            })?;
                        if let Some(a) = adj {
                            report.adjusted_samples.push((k, i, row[i], a));
                        }
                        xi
                    }
                    None => row[i],
                };
            }
        }
        // derivatives in DMP space
        let mut dx = vec![vec![0.0; ns]; n];
        let mut ddx = vec![vec![0.0; ns]; n];
        let grad = Gradient::new(&times);
        for i in 0..n {
            match (&demo.velocities, &limits) {
                (Some(v), Some(l)) => {
                    let d = l.half_range(i);
                    for k in 0..ns {
                        let th = x[i][k].tanh();
                        dx[i][k] = v[k][i] / (d * (1.0 - th * th));
                    }
                }
                (Some(v), None) => {
                    for k in 0..ns {
                        dx[i][k] = v[k][i];
                    }
                }
                (None, _) => dx[i] = grad.apply(&x[i]),
            }
            match (&demo.accelerations, &limits) {
                (Some(a), Some(l)) if demo.velocities.is_some() => {
                    let d = l.half_range(i);
                    for k in 0..ns {
                        let th = x[i][k].tanh();
                        let j = d * (1.0 - th * th);
                        ddx[i][k] =
                            (a[k][i] + 2.0 * d * th * (1.0 - th * th) * dx[i][k].powi(2)) / j;
                    }
                }
                (Some(a), None) => {
                    for k in 0..ns {
                        ddx[i][k] = a[k][i];
                    }
                }
                _ => ddx[i] = grad.apply(&dx[i]),
            }
        }
        let s: Vec<f64> = times
            .iter()
            .map(|t| (-cfg.alpha_s * t / tau).exp())
            .collect();
        let mut scaling = Vec::with_capacity(n);
        let mut f = vec![vec![0.0; ns]; n];
        for i in 0..n {
            let g = x[i][ns - 1];
            let amp = g - x[i][0];
            let sc = match cfg.scaling {
                ForcingScaling::GoalMinusStart if amp.abs() >= cfg.min_amplitude.max(1e-300) => {
                    DofScaling::Amplitude { amplitude: amp }
                }
                ForcingScaling::GoalMinusStart => {
                    report.fixed_scaling_dofs.push(i);
                    DofScaling::Fixed
                }
                ForcingScaling::Fixed => DofScaling::Fixed,
            };
            scaling.push(sc);
            for k in 0..ns {
                f[i][k] = tau * tau * ddx[i][k]
                    - cfg.alpha_z * (cfg.beta_z * (g - x[i][k]) - tau * dx[i][k]);
            }
        }
        let basis = Basis::new(cfg.n_basis, cfg.alpha_s, cfg.width_factor);
        let (weights, rmse) = fit_weights(&basis, cfg.regression, &s, &f)?;
        check_finite("weights", &weights)?;
        report.forcing_rmse = rmse;
        let space = match limits {
            Some(limits) => Space::Bounded { limits },
            None => Space::Joint,
        };
        Ok(Self {
            config: cfg.clone(),
            basis,
            space,
            tau,
            start: demo.positions[0].clone(),
            goal: demo.positions[ns - 1].clone(),
            weights,
            scaling,
            report,
            kinematic_limits: None,
            phase_cache: PhaseCache::default(),
        })
    }

    /// A primitive that imitates the straight joint-space line from `start` to `goal` with a
    /// minimum-jerk time profile over `duration` [s] (`20 n_basis` samples, at least 200, with
    /// exact velocities and accelerations). The initial policy of the
    /// ball-drop task ("a straight line with respective starting and final positions").
    pub fn min_jerk(
        cfg: &DmpConfig,
        start: &[f64],
        goal: &[f64],
        duration: f64,
        limits: Option<Limits>,
    ) -> Result<Self> {
        check_len("goal", goal.len(), start.len())?;
        check_finite("start", start)?;
        check_finite("goal", goal)?;
        if let Some(l) = &limits {
            check_len("limits", l.n_dofs(), start.len())?;
            // start and goal themselves, not only the demonstration's rounded samples
            for i in 0..start.len() {
                l.to_exogenous("start", i, start[i], cfg.boundary)?;
                l.to_exogenous("goal", i, goal[i], cfg.boundary)?;
            }
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: "duration".into(),
                value: duration,
                reason: "must be finite and > 0".into(),
            });
        }
        let ns = (20 * cfg.n_basis).clamp(200, 20_000) + 1;
        let mut times = Vec::with_capacity(ns);
        let mut pos = Vec::with_capacity(ns);
        let mut vel = Vec::with_capacity(ns);
        let mut acc = Vec::with_capacity(ns);
        for k in 0..ns {
            let t = duration * k as f64 / (ns - 1) as f64;
            let u = t / duration;
            let p = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
            let v = (30.0 * u.powi(2) - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / duration;
            let a = (60.0 * u - 180.0 * u.powi(2) + 120.0 * u.powi(3)) / (duration * duration);
            times.push(t);
            pos.push(
                start
                    .iter()
                    .zip(goal)
                    .map(|(s, g)| s + (g - s) * p)
                    .collect(),
            );
            vel.push(start.iter().zip(goal).map(|(s, g)| (g - s) * v).collect());
            acc.push(start.iter().zip(goal).map(|(s, g)| (g - s) * a).collect());
        }
        let demo = Demonstration {
            times,
            positions: pos,
            velocities: Some(vel),
            accelerations: Some(acc),
        };
        Self::imitate(cfg, &demo, limits)
    }

    /// Same primitive shape with other limits (or none): the weights are kept in DMP space, so
    /// this is the "same parameters, other transform" used to compare a DMP and a CDMP.
    pub fn with_space(&self, space: Space) -> Result<Self> {
        if let Space::Bounded { limits } = &space {
            check_len("limits", limits.n_dofs(), self.n_dofs())?;
        }
        let mut p = self.clone();
        p.space = space;
        Ok(p)
    }

    /// Number of degrees of freedom.
    pub fn n_dofs(&self) -> usize {
        self.start.len()
    }

    /// Number of basis functions per DoF.
    pub fn n_basis(&self) -> usize {
        self.basis.len()
    }

    /// The parameters.
    pub fn config(&self) -> &DmpConfig {
        &self.config
    }

    /// The basis functions.
    pub fn basis(&self) -> &Basis {
        &self.basis
    }

    /// Joint or bounded space.
    pub fn space(&self) -> &Space {
        &self.space
    }

    /// The limits of a CDMP (`None` for a plain DMP).
    pub fn limits(&self) -> Option<&Limits> {
        match &self.space {
            Space::Bounded { limits } => Some(limits),
            Space::Joint => None,
        }
    }

    /// The velocity and acceleration limits every rollout of this CDMP respects (see
    /// [`crate::feasible`]), if set.
    pub fn kinematic_limits(&self) -> Option<&KinematicLimits> {
        self.kinematic_limits.as_ref()
    }

    /// This CDMP with velocity and acceleration limits (`None`: positions only). Every
    /// integrator, rollout and PI² exploration of it then stays inside them.
    ///
    /// # Errors
    /// [`CdmpError::SizeMismatch`] for limits of another length; [`CdmpError::InvalidModel`] for a
    /// plain DMP (the construction needs position limits).
    pub fn with_kinematic_limits(mut self, limits: Option<KinematicLimits>) -> Result<Self> {
        if let Some(k) = &limits {
            check_len("kinematic_limits", k.n_dofs(), self.n_dofs())?;
            if self.limits().is_none() {
                return Err(CdmpError::InvalidModel {
                    source_name: "primitive".into(),
                    reason: "kinematic limits need position limits (a CDMP)".into(),
                });
            }
        }
        self.kinematic_limits = limits;
        Ok(self)
    }

    /// Duration of the demonstration = default `tau` [s].
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// Demonstrated start (joint space, length `n_dofs`).
    pub fn start(&self) -> &[f64] {
        &self.start
    }

    /// Demonstrated goal (joint space, length `n_dofs`).
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// Weights, row-major `n_dofs x n_basis`, in DMP space (exogenous for a CDMP).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Replaces the weights (e.g. after a learning update); length `n_dofs * n_basis`, finite.
    pub fn set_weights(&mut self, weights: &[f64]) -> Result<()> {
        check_len("weights", weights.len(), self.weights.len())?;
        check_finite("weights", weights)?;
        self.weights.copy_from_slice(weights);
        Ok(())
    }

    /// Replaces the default goal (joint space; inside the limits for a CDMP, as for rollouts).
    pub fn set_goal(&mut self, goal: &[f64]) -> Result<()> {
        self.to_dmp_space("goal", goal)?;
        self.goal = goal.to_vec();
        Ok(())
    }

    /// Per-DoF forcing scaling in use.
    pub fn scaling(&self) -> &[DofScaling] {
        &self.scaling
    }

    /// What imitation reported.
    pub fn imitation_report(&self) -> &ImitationReport {
        &self.report
    }

    /// Maps joint positions to the DMP space (identity, or `atanh` inside the limits), validating
    /// length, finiteness and limits; `field` names the input in errors.
    pub fn to_dmp_space(&self, field: &str, y: &[f64]) -> Result<Vec<f64>> {
        check_len(field, y.len(), self.n_dofs())?;
        check_finite(field, y)?;
        match &self.space {
            Space::Joint => Ok(y.to_vec()),
            Space::Bounded { limits } => (0..y.len())
                .map(|i| {
                    limits
                        .to_exogenous(field, i, y[i], self.config.boundary)
                        .map(|(xi, _)| xi)
                })
                .collect(),
        }
    }

    fn check_tau(tau: f64) -> Result<()> {
        if tau.is_finite() && tau > 0.0 {
            Ok(())
        } else {
            Err(CdmpError::InvalidParameter {
                field: "tau".into(),
                value: tau,
                reason: "must be finite and > 0".into(),
            })
        }
    }

    /// An integrator from `start` to `goal` (joint space, length `n_dofs`) with temporal scaling
    /// `tau` [s] (`None` = the demonstration's duration).
    pub fn integrator(&self, start: &[f64], goal: &[f64], tau: Option<f64>) -> Result<Integrator> {
        let xs = self.to_dmp_space("start", start)?;
        let xg = self.to_dmp_space("goal", goal)?;
        self.integrator_dmp_space(xs, xg, tau)
    }

    /// [`Primitive::integrator`] from a start in motion: `start_velocity` [rad/s] (`None`: at
    /// rest) through [`Integrator::set_start_velocity`], whose errors it returns too.
    pub fn integrator_from(
        &self,
        start: &[f64],
        start_velocity: Option<&[f64]>,
        goal: &[f64],
        tau: Option<f64>,
    ) -> Result<Integrator> {
        let mut it = self.integrator(start, goal, tau)?;
        if let Some(v) = start_velocity {
            it.set_start_velocity(v)?;
        }
        Ok(it)
    }

    /// An integrator with start and goal given in DMP space (exogenous for a CDMP; finite).
    pub fn integrator_dmp_space(
        &self,
        x_start: Vec<f64>,
        x_goal: Vec<f64>,
        tau: Option<f64>,
    ) -> Result<Integrator> {
        check_len("start", x_start.len(), self.n_dofs())?;
        check_len("goal", x_goal.len(), self.n_dofs())?;
        check_finite("start", &x_start)?;
        check_finite("goal", &x_goal)?;
        let tau = tau.unwrap_or(self.tau);
        Self::check_tau(tau)?;
        let (x_start, x_goal) = match &self.space {
            Space::Bounded { .. } => {
                let cap = |v: Vec<f64>| -> Vec<f64> {
                    v.into_iter()
                        .map(|x| x.clamp(-crate::bounded::XI_MAX, crate::bounded::XI_MAX))
                        .collect()
                };
                (cap(x_start), cap(x_goal))
            }
            Space::Joint => (x_start, x_goal),
        };
        let mut it = Integrator::new(
            &self.config,
            self.basis.clone(),
            self.weights.clone(),
            self.scaling.clone(),
            self.limits().cloned(),
            x_start,
            x_goal,
            tau,
        );
        it.set_kinematic_limits(self.kinematic_limits.clone())?;
        it.set_phase_cache(self.phase_cache.clone());
        Ok(it)
    }

    /// Serialises to JSON (`{"format": "cdmp.primitive", "version": 1, ...}`).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Parses and validates a primitive saved by [`Primitive::to_json`].
    pub fn from_json(text: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| CdmpError::InvalidModel {
            source_name: "primitive JSON".into(),
            reason: e.to_string(),
        })
    }
}
