//! Whole plans from a [`Primitive`]: rollouts sampled on a grid, from rest or from a start in
//! motion, integrated in substeps.

use crate::coupling::Coupling;
use crate::error::{CdmpError, Result};

use super::{Integrator, Primitive, RolloutOptions, Trajectory};

impl Primitive {
    /// Integrates a whole plan from `start` to `goal` (joint space) and samples it every
    /// `opts.dt`, including both ends: `round(duration / dt) + 1` samples.
    pub fn rollout<C: Coupling + ?Sized>(
        &self,
        start: &[f64],
        goal: &[f64],
        opts: &RolloutOptions,
        coupling: &mut C,
    ) -> Result<Trajectory> {
        let it = self.integrator(start, goal, opts.tau)?;
        Self::run(it, opts, self.tau(), coupling)
    }

    /// As [`Primitive::rollout`], integrating with `substeps` steps of `opts.dt / substeps` per
    /// output sample (samples still every `opts.dt`). Stiff coupling fields need a small
    /// integration step whatever the sample period of the plan.
    pub fn rollout_substeps<C: Coupling + ?Sized>(
        &self,
        start: &[f64],
        goal: &[f64],
        opts: &RolloutOptions,
        substeps: usize,
        coupling: &mut C,
    ) -> Result<Trajectory> {
        let it = self.integrator(start, goal, opts.tau)?;
        Self::run_substeps(it, opts, self.tau(), substeps, coupling)
    }

    /// [`Primitive::rollout_substeps`] from a start in motion ([`Primitive::integrator_from`]):
    /// the first sample is `(start, start_velocity)`.
    pub fn rollout_from<C: Coupling + ?Sized>(
        &self,
        start: &[f64],
        start_velocity: Option<&[f64]>,
        goal: &[f64],
        opts: &RolloutOptions,
        substeps: usize,
        coupling: &mut C,
    ) -> Result<Trajectory> {
        let it = self.integrator_from(start, start_velocity, goal, opts.tau)?;
        Self::run_substeps(it, opts, self.tau(), substeps, coupling)
    }

    /// Runs an integrator for a whole plan (see [`Primitive::rollout`]).
    pub fn run<C: Coupling + ?Sized>(
        it: Integrator,
        opts: &RolloutOptions,
        default_tau: f64,
        coupling: &mut C,
    ) -> Result<Trajectory> {
        Self::run_substeps(it, opts, default_tau, 1, coupling)
    }

    /// Runs an integrator for a whole plan with `substeps >= 1` integration steps per sample.
    pub fn run_substeps<C: Coupling + ?Sized>(
        mut it: Integrator,
        opts: &RolloutOptions,
        default_tau: f64,
        substeps: usize,
        coupling: &mut C,
    ) -> Result<Trajectory> {
        Integrator::check_dt(opts.dt)?;
        if substeps == 0 || substeps > 100_000 {
            return Err(CdmpError::InvalidParameter {
                field: "substeps".into(),
                value: substeps as f64,
                reason: "must be in 1..=100000".into(),
            });
        }
        let h = opts.dt / substeps as f64;
        let duration = opts.duration.unwrap_or(opts.tau.unwrap_or(default_tau));
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: "duration".into(),
                value: duration,
                reason: "must be finite and >= 0".into(),
            });
        }
        let steps = (duration / opts.dt).round() as usize;
        if steps > 10_000_000 {
            return Err(CdmpError::InvalidParameter {
                field: "duration / dt".into(),
                value: steps as f64,
                reason: "more than 1e7 samples".into(),
            });
        }
        // every rollout on this grid reads the activations from one table
        it.prepare_grid(h, steps * substeps);
        let n = it.n_dofs();
        let mut tr = Trajectory {
            n_dofs: n,
            times: Vec::with_capacity(steps + 1),
            positions: Vec::with_capacity((steps + 1) * n),
            velocities: Vec::with_capacity((steps + 1) * n),
            accelerations: Vec::with_capacity((steps + 1) * n),
            bound_activity: Default::default(),
        };
        // the references of `step(h)` and, at the end, `current()`, one sample per `substeps`
        it.run_grid(h, steps, substeps, opts.dt, coupling, &mut tr);
        Ok(tr)
    }
}
