//! The one integrator of DMPs and CDMPs: a non-allocating `step` for online use, a block
//! rollout (`run_grid`) for plans and PI².
//!
//! Each call of [`Integrator::step`] evaluates the acceleration at the current state (forcing term,
//! coupling, spring-damper), returns the reference at the current time, then advances the state by
//! `dt` with semi-implicit Euler (`z += dt/tau * tau_dz; x += dt/tau * z`) and the phase and goal
//! systems with their exact exponential solutions.
//!
//! Rooms: this file holds the state and the public face; `step.rs` the evaluation and advance of
//! one step (the plain DMP's arithmetic inline, the CDMP's tanh bound through `crate::simd::lanes`),
//! `grid.rs` the block rollout. The per-DoF kernels live in `crate::simd`, which compiles every
//! public entry point here (`step`, `current`, `run_grid`) for the CPU's instruction set.

use crate::bounded::{Limits, XI_MAX};
use crate::coupling::Coupling;
use crate::error::{check_finite, check_len, CdmpError, Result};
use crate::feasible::{BoundActivity, KinematicLimits};
use crate::simd::{self, forcing};

use std::sync::Arc;

use super::phase::{PhaseCache, PhaseTable};
use super::{Basis, DmpConfig, DofScaling};

mod grid;
mod start;
mod step;
#[cfg(test)]
mod tests;

/// The reference at one instant. All slices have length `n_dofs`; joint space.
#[derive(Debug, Clone, Copy)]
pub struct StepOutput<'a> {
    /// Time since the start [s].
    pub t: f64,
    /// Phase `s` of the canonical system.
    pub s: f64,
    /// Positions [rad]; inside the limits for a CDMP.
    pub y: &'a [f64],
    /// Velocities [rad/s].
    pub dy: &'a [f64],
    /// Accelerations [rad/s^2].
    pub ddy: &'a [f64],
}

/// Integrates one DMP or CDMP from a start towards a (possibly moving) goal.
///
/// Built by [`super::Primitive::integrator`]. State lives in the DMP space (`y` or `xi`); inputs and
/// outputs are in joint space.
#[derive(Debug, Clone)]
pub struct Integrator {
    n: usize,
    // length of the per-DoF arrays below (state, goal, scales, limits, scratch and outputs): `n`
    // rounded up to a multiple of four, the DoFs past `n` zeros that stay zeros (every term of
    // theirs is 0), so that `lanes` covers them with whole vectors; outside the integrator only
    // `[..n]` is ever seen
    np: usize,
    alpha_z: f64,
    beta_z: f64,
    alpha_g: f64,
    alpha_s: f64,
    tau: f64,
    basis: Basis,
    n_basis: usize,
    weights: Vec<f64>,
    // the weights as forcing_dots reads them, valid when `weights_t_valid`. A step right after
    // `weights_mut` (a learner writing noisy weights at every step, Eq. 32) uses the row-major
    // weights with the scalar dot product instead (the same bits); the first step after one
    // without a write transposes them again
    weights_t: Vec<f64>,
    weights_t_valid: bool,
    weights_written: bool,
    // forcing scale k = k_fixed + (g - x0) * k_inv_amp (branch-free DofScaling::factor)
    k_fixed: Vec<f64>,
    k_inv_amp: Vec<f64>,
    inv_tau: f64,
    limits: Option<Limits>,
    // of the limits (empty for a DMP): centre o, half range d, the limits padded to `np` with
    // zeros; d (1 - tanh^2 xi) of this step
    centre: Vec<f64>,
    half: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    jac: Vec<f64>,
    boundary: crate::bounded::BoundaryPolicy,
    // state (DMP space)
    t: f64,
    s: f64,
    x: Vec<f64>,
    z: Vec<f64>,
    g: Vec<f64>,
    g0: Vec<f64>,
    x0: Vec<f64>,
    // scratch and outputs
    phi: Vec<f64>,
    acc: Vec<f64>,
    cpl: Vec<f64>,
    th: Vec<f64>,
    window: (usize, usize),
    // (dt, exp(-a_g dt / tau), exp(-a_s dt / tau)) of the last step
    decay: (f64, f64, f64),
    y: Vec<f64>,
    dy: Vec<f64>,
    ddy: Vec<f64>,
    // velocity and acceleration limits (crate::feasible) and how often they acted
    kin: Option<KinematicLimits>,
    activity: BoundActivity,
    // the activations of a fixed grid: used while every step so far had the table's dt
    phase_cache: Option<PhaseCache>,
    table: Option<Arc<PhaseTable>>,
    step_k: usize,
    // th holds tanh(x) of the current state already (advance_limited computed it)
    th_current: bool,
}

impl Integrator {
    /// Internal constructor: start and goal already in DMP space and validated.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        cfg: &DmpConfig,
        basis: Basis,
        weights: Vec<f64>,
        scaling: Vec<DofScaling>,
        limits: Option<Limits>,
        x_start: Vec<f64>,
        x_goal: Vec<f64>,
        tau: f64,
    ) -> Self {
        let n = x_start.len();
        let np = n.next_multiple_of(4);
        let pad = |mut v: Vec<f64>| {
            v.resize(np, 0.0);
            v
        };
        let n_basis = basis.len();
        let (k_fixed, k_inv_amp): (Vec<f64>, Vec<f64>) = scaling
            .iter()
            .map(|s| match *s {
                DofScaling::Amplitude { amplitude } => (0.0, 1.0 / amplitude),
                DofScaling::Fixed => (1.0, 0.0),
            })
            .unzip();
        let (centre, half, lower, upper, jac) = match &limits {
            Some(l) => {
                let (c, h): (Vec<f64>, Vec<f64>) =
                    (0..n).map(|i| (l.centre(i), l.half_range(i))).unzip();
                let (lo, hi) = (l.lower().to_vec(), l.upper().to_vec());
                (pad(c), pad(h), pad(lo), pad(hi), vec![0.0; np])
            }
            None => Default::default(),
        };
        Self {
            k_fixed: pad(k_fixed),
            k_inv_amp: pad(k_inv_amp),
            inv_tau: 1.0 / tau,
            centre,
            half,
            lower,
            upper,
            jac,
            n,
            np,
            alpha_z: cfg.alpha_z,
            beta_z: cfg.beta_z,
            alpha_g: cfg.alpha_g,
            alpha_s: cfg.alpha_s,
            tau,
            basis,
            n_basis,
            weights_t: {
                let mut wt = Vec::new();
                forcing::transpose_weights(&weights, n, n_basis, &mut wt);
                wt
            },
            weights_t_valid: true,
            weights_written: false,
            weights,
            limits,
            boundary: cfg.boundary,
            t: 0.0,
            s: 1.0,
            z: vec![0.0; np],
            g: pad(x_goal.clone()),
            g0: pad(x_goal),
            x0: pad(x_start.clone()),
            x: pad(x_start),
            phi: vec![0.0; n_basis],
            acc: vec![0.0; np],
            cpl: vec![0.0; np],
            th: vec![0.0; np],
            window: (0, 0),
            decay: (f64::NAN, 1.0, 1.0),
            y: vec![0.0; np],
            dy: vec![0.0; np],
            ddy: vec![0.0; np],
            kin: None,
            activity: BoundActivity::default(),
            phase_cache: None,
            table: None,
            step_k: 0,
            th_current: false,
        }
    }

    /// The primitive's activation cache (set by the primitive that builds this integrator).
    pub(crate) fn set_phase_cache(&mut self, cache: PhaseCache) {
        self.phase_cache = Some(cache);
    }

    /// Declares that the next `n_steps` steps all take `dt`: from the start of the integration,
    /// the basis activations are then read from the primitive's [`PhaseTable`] of this grid
    /// (built on first use and shared by every later rollout on it) instead of being evaluated;
    /// the values are the same bit for bit. Has no effect after the first step, for grids above
    /// [`super::MAX_TABLE_STEPS`] steps, or for an integrator not made by a primitive. A step
    /// with another `dt` ends the use of the table.
    pub fn prepare_grid(&mut self, dt: f64, n_steps: usize) {
        if self.step_k != 0 || self.t != 0.0 {
            return;
        }
        if let Some(c) = &self.phase_cache {
            self.table = c.get(&self.basis, self.alpha_s, self.tau, dt, n_steps);
        }
    }

    /// Uses `table` for the activations from the start. A table of other kernels, `a_s` or
    /// `tau` is ignored (returns false), as is any table after the first step.
    pub fn set_phase_table(&mut self, table: Arc<PhaseTable>) -> bool {
        let ok = self.step_k == 0
            && self.t == 0.0
            && table.serves(&self.basis, self.alpha_s, self.tau, table.dt(), 0);
        if ok {
            self.table = Some(table);
        }
        ok
    }

    /// Sets (or clears) the velocity and acceleration limits of this CDMP's steps
    /// ([`crate::feasible`]).
    ///
    /// # Errors
    /// [`CdmpError::SizeMismatch`] for another length, [`CdmpError::InvalidModel`] for a plain
    /// DMP.
    pub fn set_kinematic_limits(&mut self, kin: Option<KinematicLimits>) -> Result<()> {
        if let Some(k) = &kin {
            check_len("kinematic_limits", k.n_dofs(), self.n)?;
            if self.limits.is_none() {
                return Err(CdmpError::InvalidModel {
                    source_name: "integrator".into(),
                    reason: "kinematic limits need position limits (a CDMP)".into(),
                });
            }
        }
        self.kin = kin;
        Ok(())
    }

    /// The velocity and acceleration limits, if set.
    pub fn kinematic_limits(&self) -> Option<&KinematicLimits> {
        self.kin.as_ref()
    }

    /// How often the kinematic limits changed a step so far.
    pub fn bound_activity(&self) -> BoundActivity {
        self.activity
    }

    /// Number of degrees of freedom.
    pub fn n_dofs(&self) -> usize {
        self.n
    }

    /// Time since the start [s].
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Current phase `s`.
    pub fn phase(&self) -> f64 {
        self.s
    }

    /// Temporal scaling `tau` [s].
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// The limits of a CDMP (`None` for a plain DMP).
    pub fn limits(&self) -> Option<&Limits> {
        self.limits.as_ref()
    }

    /// Forcing weights, row-major `n_dofs x n_basis`, in DMP space. Writable so that a learner can
    /// add per-step exploration noise (Eq. 32) between steps.
    pub fn weights_mut(&mut self) -> &mut [f64] {
        self.weights_written = true;
        &mut self.weights
    }

    /// Forcing weights, row-major `n_dofs x n_basis`.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Normalised basis activations of the last evaluated step (length `n_basis`); the basis
    /// vector `g_t` of Eq. 24 is these times `s * k`.
    pub fn last_activations(&self) -> &[f64] {
        &self.phi
    }

    /// The DMP-space state `(x, tau*dx, g)` (length `n_dofs` each): `x` is `xi` for a CDMP.
    pub fn dmp_state(&self) -> (&[f64], &[f64], &[f64]) {
        let n = self.n;
        (&self.x[..n], &self.z[..n], &self.g[..n])
    }

    /// Sets a new goal (joint space, length `n_dofs`) while moving; the goal state relaxes to it
    /// through the goal system (Eq. 14). For a CDMP the goal must lie inside the limits (or is
    /// pulled inside by the configured boundary policy; the adjusted goal is returned).
    pub fn set_goal(&mut self, goal: &[f64]) -> Result<Vec<Option<f64>>> {
        check_len("goal", goal.len(), self.n)?;
        check_finite("goal", goal)?;
        let mut mapped = vec![0.0; self.n];
        let mut adjusted = vec![None; self.n];
        for i in 0..self.n {
            match &self.limits {
                Some(l) => {
                    let (xi, adj) = l.to_exogenous("goal", i, goal[i], self.boundary)?;
                    mapped[i] = xi;
                    adjusted[i] = adj;
                }
                None => mapped[i] = goal[i],
            }
        }
        self.g0[..self.n].copy_from_slice(&mapped);
        Ok(adjusted)
    }

    /// Sets the goal target directly in DMP space (length `n_dofs`, finite; `|xi| <= XI_MAX` is
    /// enforced by capping). Used by learners that explore the goal in exogenous space (Eq. 33).
    pub fn set_goal_dmp_space(&mut self, goal: &[f64]) -> Result<()> {
        check_len("goal", goal.len(), self.n)?;
        check_finite("goal", goal)?;
        for (g0, &v) in self.g0.iter_mut().zip(goal) {
            *g0 = if self.limits.is_some() {
                v.clamp(-XI_MAX, XI_MAX)
            } else {
                v
            };
        }
        Ok(())
    }

    /// The reference at the current time (evaluating the coupling), without advancing.
    pub fn current<C: Coupling + ?Sized>(&mut self, coupling: &mut C) -> StepOutput<'_> {
        simd::dispatch(Current {
            it: &mut *self,
            coupling,
        });
        if let Some(k) = &self.kin {
            // no step follows: the reported acceleration is only kept inside its bound
            for (a, &m) in self.ddy.iter_mut().zip(k.a_max()) {
                *a = a.clamp(-m, m);
            }
        }
        let n = self.n;
        StepOutput {
            t: self.t,
            s: self.s,
            y: &self.y[..n],
            dy: &self.dy[..n],
            ddy: &self.ddy[..n],
        }
    }

    /// Returns the reference at the current time, then advances the state by `dt` [s].
    ///
    /// Non-allocating. A non-finite or non-positive `dt` does not advance the state.
    pub fn step<C: Coupling + ?Sized>(&mut self, dt: f64, coupling: &mut C) -> StepOutput<'_> {
        simd::dispatch(Step {
            it: &mut *self,
            dt,
            coupling,
        });
        StepOutput {
            t: self.t - if dt.is_finite() && dt > 0.0 { dt } else { 0.0 },
            s: self.s,
            y: &self.y[..self.n],
            dy: &self.dy[..self.n],
            ddy: &self.ddy[..self.n],
        }
    }

    /// Checks that a dt is usable; names the field otherwise.
    pub fn check_dt(dt: f64) -> Result<()> {
        if dt.is_finite() && dt > 0.0 {
            Ok(())
        } else {
            Err(CdmpError::InvalidParameter {
                field: "dt".into(),
                value: dt,
                reason: "must be finite and > 0".into(),
            })
        }
    }
}

/// [`Integrator::step`]'s evaluation and advance, as a kernel of [`simd::dispatch`].
struct Step<'a, C: ?Sized> {
    it: &'a mut Integrator,
    dt: f64,
    coupling: &'a mut C,
}

impl<C: Coupling + ?Sized> simd::Kernel for Step<'_, C> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.it.step_state(self.dt, self.coupling)
    }
}

/// [`Integrator::current`]'s evaluation, as a kernel of [`simd::dispatch`].
struct Current<'a, C: ?Sized> {
    it: &'a mut Integrator,
    coupling: &'a mut C,
}

impl<C: Coupling + ?Sized> simd::Kernel for Current<'_, C> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.it.evaluate(self.coupling)
    }
}
