//! `cdmp.Pi2`: the core's PI² learner ([`cdmp::pi2::Pi2`]) with the costs computed in Python:
//! `explore()` draws the noisy rollouts of the next update (the core's noise, seeded ChaCha8),
//! `apply(costs)` runs the update. Same seed, same settings, same costs: the same bits as the Rust
//! session.

use cdmp::pi2::{Batch, NoiseMode, ParameterUnits, Pi2, Pi2Config, RolloutCost, ThetaNorm};
use cdmp::RolloutOptions;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::coupling::Couplings;
use crate::primitive::{PyPrimitive, PyTrajectory};
use crate::{array, bad, guard, value_error, vector};

/// PI² over the shape weights and the goal of a primitive, in DMP space (exogenous for a CDMP,
/// so every exploratory rollout stays inside the limits).
#[pyclass(name = "Pi2", module = "cdmp")]
pub struct PyPi2 {
    inner: Pi2,
    batch: Option<Batch>,
    coupling: Option<Py<PyAny>>,
    n_dofs: usize,
}

fn enum_arg<T: Copy>(field: &str, value: &str, table: &[(&str, T)]) -> PyResult<T> {
    table
        .iter()
        .find(|(n, _)| *n == value)
        .map(|&(_, v)| v)
        .ok_or_else(|| {
            let names: Vec<&str> = table.iter().map(|(n, _)| *n).collect();
            bad(format!(
                "{field} = '{value}' is invalid: expected one of {names:?}"
            ))
        })
}

impl PyPi2 {
    fn couplings(&self, py: Python<'_>) -> PyResult<Couplings> {
        Couplings::from_py(self.coupling.as_ref().map(|c| c.bind(py)), self.n_dofs)
    }

    /// The costs of `k` rollouts of `n` samples from the Python argument: `(k,)` totals (charged
    /// at the end) or `(k, n)` per-step costs, plus optional terminal costs `(k,)`.
    fn costs(
        costs: &Bound<'_, PyAny>,
        terminal: Option<&Bound<'_, PyAny>>,
        success: Option<Vec<bool>>,
        k: usize,
        n: usize,
    ) -> PyResult<Vec<RolloutCost>> {
        let (c, shape) = array("costs", costs)?;
        let per_step: Vec<Vec<f64>> = match shape.as_slice() {
            [r] if *r == k => c.iter().map(|_| vec![0.0; n]).collect(),
            [r, m] if *r == k && *m == n => c.chunks_exact(n).map(<[f64]>::to_vec).collect(),
            _ => {
                return Err(bad(format!(
                    "costs has shape {shape:?}, expected ({k},) (one total per rollout) or \
                     ({k}, {n}) (per sample)"
                )))
            }
        };
        let mut term = match terminal.filter(|t| !t.is_none()) {
            Some(t) => vector("terminal", t, Some(k))?,
            None => vec![0.0; k],
        };
        if shape.len() == 1 {
            for (t, c) in term.iter_mut().zip(&c) {
                *t += c;
            }
        }
        // checked here, not by the core's apply (which consumes the batch): a refused call keeps
        // the batch pending
        for (i, row) in per_step.iter().enumerate() {
            cdmp::check_finite(&format!("costs[{i}]"), row).map_err(value_error)?;
        }
        if shape.len() == 1 {
            cdmp::check_finite("costs", &c).map_err(value_error)?;
        }
        cdmp::check_finite("terminal", &term).map_err(value_error)?;
        let success = success.unwrap_or_else(|| vec![false; k]);
        if success.len() != k {
            return Err(bad(format!(
                "success has length {}, expected {k}",
                success.len()
            )));
        }
        Ok(per_step
            .into_iter()
            .zip(term)
            .zip(success)
            .map(|((per_step, terminal), success)| RolloutCost {
                per_step,
                terminal,
                success,
            })
            .collect())
    }
}

#[pymethods]
impl PyPi2 {
    /// A learner of `primitive` rolled out from `start` towards `goal` (default: the primitive's
    /// own) with `dt`, `duration`, `tau` as in `Primitive.rollout`; `rollouts` per update, noise
    /// of `shape_std` (DMP-space forcing units, or state units with `parameter_units="state"`)
    /// and `goal_std` (DMP space), decaying by `noise_decay` per update; `seed` seeds the noise.
    /// `coupling` acts in every rollout.
    #[new]
    #[pyo3(signature = (primitive, shape_std=20.0, goal_std=0.05, rollouts=5, seed=1, *,
        start=None, goal=None, dt=1e-3, duration=None, tau=None, noise_decay=0.98, h=10.0,
        control_cost=0.0, noise_mode="per_rollout", parameter_units="forcing",
        theta_norm="noisy", learn_shape=true, learn_goal=true, update_stride=1,
        dof_noise_scale=None, coupling=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        primitive: &PyPrimitive,
        shape_std: f64,
        goal_std: f64,
        rollouts: usize,
        seed: u64,
        start: Option<&Bound<'_, PyAny>>,
        goal: Option<&Bound<'_, PyAny>>,
        dt: f64,
        duration: Option<f64>,
        tau: Option<f64>,
        noise_decay: f64,
        h: f64,
        control_cost: f64,
        noise_mode: &str,
        parameter_units: &str,
        theta_norm: &str,
        learn_shape: bool,
        learn_goal: bool,
        update_stride: usize,
        dof_noise_scale: Option<&Bound<'_, PyAny>>,
        coupling: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let p = primitive.inner.clone();
            let n = p.n_dofs();
            let start = match start.filter(|o| !o.is_none()) {
                Some(s) => vector("start", s, Some(n))?,
                None => p.start().to_vec(),
            };
            let goal = match goal.filter(|o| !o.is_none()) {
                Some(g) => vector("goal", g, Some(n))?,
                None => p.goal().to_vec(),
            };
            let cfg = Pi2Config {
                rollouts_per_update: rollouts,
                shape_noise_std: shape_std,
                goal_noise_std: goal_std,
                noise_decay,
                noise_mode: enum_arg(
                    "noise_mode",
                    noise_mode,
                    &[
                        ("per_rollout", NoiseMode::PerRollout),
                        ("per_step", NoiseMode::PerStep),
                    ],
                )?,
                h,
                control_cost,
                update_stride,
                parameter_units: enum_arg(
                    "parameter_units",
                    parameter_units,
                    &[
                        ("forcing", ParameterUnits::Forcing),
                        ("state", ParameterUnits::State),
                    ],
                )?,
                theta_norm: enum_arg(
                    "theta_norm",
                    theta_norm,
                    &[
                        ("noisy", ThetaNorm::Noisy),
                        ("noise_free", ThetaNorm::NoiseFree),
                        ("omitted", ThetaNorm::Omitted),
                    ],
                )?,
                dof_noise_scale: match dof_noise_scale.filter(|o| !o.is_none()) {
                    Some(d) => vector("dof_noise_scale", d, Some(n))?,
                    None => Vec::new(),
                },
                learn_shape,
                learn_goal,
                seed,
            };
            // a coupling of the wrong kind is refused now, not at the first explore()
            Couplings::from_py(coupling, n)?;
            let opts = RolloutOptions { dt, duration, tau };
            let inner = Pi2::new(cfg, p, &start, &goal, opts).map_err(value_error)?;
            Ok(Self {
                inner,
                batch: None,
                coupling: coupling
                    .filter(|c| !c.is_none())
                    .map(|c| c.clone().unbind()),
                n_dofs: n,
            })
        })
    }

    /// The rollouts of the next update (`rollouts` noisy ones; with `with_evaluation`, first the
    /// noise-free rollout of the current policy) as trajectories to score. A new call draws a new
    /// batch (the previous one is dropped unapplied).
    #[pyo3(signature = (with_evaluation=false))]
    fn explore(&mut self, py: Python<'_>, with_evaluation: bool) -> PyResult<Vec<PyTrajectory>> {
        guard(|| {
            let mut cpl = self.couplings(py)?;
            let batch = if cpl.needs_python() {
                self.inner.explore(&mut cpl, with_evaluation)
            } else {
                let inner = &mut self.inner;
                py.detach(|| inner.explore(&mut cpl, with_evaluation))
            }
            .map_err(value_error)?;
            cpl.check()?;
            let out = batch
                .rollouts()
                .iter()
                .map(|r| PyTrajectory::from_core(py, r.trajectory.clone()))
                .collect::<PyResult<Vec<_>>>()?;
            self.batch = Some(batch);
            Ok(out)
        })
    }

    /// `Theta^T Theta` of each rollout of the pending batch (the `g_N` term of Eq. 40).
    #[getter]
    fn theta_norms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let b = self
            .batch
            .as_ref()
            .ok_or_else(|| bad("no pending batch: call explore() first"))?;
        let v: Vec<f64> = b.rollouts().iter().map(|r| r.theta_norm_sq).collect();
        Ok(PyArray1::from_vec(py, v))
    }

    /// Applies the update from the costs of the pending batch, in its order: `costs` `(K,)`
    /// (one total per rollout) or `(K, samples)` (per sample), optional `terminal` `(K,)` and
    /// `success` flags. Returns the update's report as a dict.
    #[pyo3(signature = (costs, terminal=None, success=None))]
    fn apply<'py>(
        &mut self,
        py: Python<'py>,
        costs: &Bound<'py, PyAny>,
        terminal: Option<&Bound<'py, PyAny>>,
        success: Option<Vec<bool>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let batch = self
                .batch
                .take()
                .ok_or_else(|| bad("no pending batch: call explore() before apply(costs)"))?;
            let k = batch.rollouts().len();
            let n = batch.rollouts().first().map_or(0, |r| r.trajectory.len());
            let costs = match Self::costs(costs, terminal, success, k, n) {
                Ok(c) => c,
                Err(e) => {
                    self.batch = Some(batch);
                    return Err(e);
                }
            };
            let (report, eval) = self.inner.apply(batch, costs).map_err(value_error)?;
            let d = PyDict::new(py);
            d.set_item("update", report.update)?;
            d.set_item(
                "rollout_costs",
                PyArray1::from_vec(py, report.rollout_costs),
            )?;
            d.set_item("rollout_success", report.rollout_success)?;
            d.set_item("shape_noise_std", report.shape_noise_std)?;
            d.set_item("goal_noise_std", report.goal_noise_std)?;
            d.set_item("eval_cost", eval.map(|c| c.total()))?;
            Ok(d)
        })
    }

    /// The noise-free rollout of the current policy.
    fn current_trajectory(&self, py: Python<'_>) -> PyResult<PyTrajectory> {
        guard(|| {
            let mut cpl = self.couplings(py)?;
            let tr = self
                .inner
                .current_trajectory(&mut cpl)
                .map_err(value_error)?;
            cpl.check()?;
            PyTrajectory::from_core(py, tr)
        })
    }

    /// The current policy with the learned goal as its goal (to save as a skill).
    fn learned_primitive(&self) -> PyResult<PyPrimitive> {
        guard(|| {
            Ok(PyPrimitive {
                inner: self.inner.learned_primitive().map_err(value_error)?,
            })
        })
    }

    /// The current policy (its default goal is the original one; see `goal`).
    #[getter]
    fn primitive(&self) -> PyPrimitive {
        PyPrimitive {
            inner: self.inner.policy().clone(),
        }
    }

    /// The current goal [rad] (joint space, inside the limits for a CDMP).
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.goal())
    }

    /// The current goal in DMP space (`xi` for a CDMP).
    #[getter]
    fn goal_dmp_space<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.goal_dmp_space())
    }

    /// The shape parameters in the learner's units, flat `(n_dofs * n_basis,)`.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.parameters())
    }

    /// Updates applied so far.
    #[getter]
    fn updates(&self) -> usize {
        self.inner.updates()
    }
}
