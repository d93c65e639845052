//! `cdmp.Primitive`, `cdmp.Trajectory` and `cdmp.Integrator`: the core's [`Primitive`]
//! (imitation, rollout, the online integrator, the `cdmp.primitive` JSON of the node's skill
//! files) with numpy arrays in and out.

use cdmp::bounded::BoundaryPolicy;
use cdmp::learning::Skill;
use cdmp::{
    Demonstration, DmpConfig, Integrator, KinematicLimits, Limits, Primitive, RolloutOptions,
    Space, Trajectory,
};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use crate::coupling::Couplings;
use crate::{bad, guard, matrix_rows, type_name, value_error, vector, ArrayPair};

/// A movement primitive: a DMP or, with limits, a CDMP whose positions (and, with velocity and
/// acceleration limits, velocities and accelerations) stay inside the limits whatever the
/// weights, goal, noise or coupling.
#[pyclass(name = "Primitive", module = "cdmp")]
#[derive(Clone)]
pub struct PyPrimitive {
    pub(crate) inner: Primitive,
}

/// `limits = (lower, upper)` (each an array of `n` or a scalar for every DoF) or `None`.
pub(crate) fn parse_limits(obj: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Option<Limits>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    let pair = obj
        .cast::<PyTuple>()
        .cloned()
        .or_else(|_| obj.cast::<PyList>().map(|l| l.to_tuple()));
    let pair = match pair {
        Ok(t) if t.len() == 2 => t,
        _ => {
            return Err(bad(format!(
                "limits: expected a (lower, upper) pair or None, got {}",
                type_name(obj)
            )))
        }
    };
    let lower = vector("limits.lower", &pair.get_item(0)?, Some(n))?;
    let upper = vector("limits.upper", &pair.get_item(1)?, Some(n))?;
    Limits::new(lower, upper).map(Some).map_err(value_error)
}

/// Velocity and acceleration limits, both or neither.
fn parse_kinematic(
    v: Option<&Bound<'_, PyAny>>,
    a: Option<&Bound<'_, PyAny>>,
    n: usize,
) -> PyResult<Option<KinematicLimits>> {
    let v = v.filter(|o| !o.is_none());
    let a = a.filter(|o| !o.is_none());
    match (v, a) {
        (None, None) => Ok(None),
        (Some(v), Some(a)) => KinematicLimits::new(
            vector("velocity_limits", v, Some(n))?,
            vector("acceleration_limits", a, Some(n))?,
        )
        .map(Some)
        .map_err(value_error),
        (Some(_), None) => Err(bad(
            "acceleration_limits is missing: velocity limits need acceleration limits too",
        )),
        (None, Some(_)) => Err(bad(
            "velocity_limits is missing: acceleration limits need velocity limits too",
        )),
    }
}

/// Rows of a `(samples, n_dofs)` array as the core's `Vec<Vec<f64>>`.
fn rows(field: &str, obj: &Bound<'_, PyAny>, samples: usize) -> PyResult<Vec<Vec<f64>>> {
    let (rows, _) = matrix_rows(field, obj)?;
    if rows.len() != samples {
        return Err(bad(format!(
            "{field} has {} samples (rows), times has {samples}",
            rows.len()
        )));
    }
    Ok(rows)
}

fn config(n_basis: usize, boundary_margin: Option<f64>) -> DmpConfig {
    let mut cfg = DmpConfig::with_basis(n_basis);
    if let Some(margin) = boundary_margin {
        cfg.boundary = BoundaryPolicy::PullInside { margin };
    }
    cfg
}

/// An optional joint-space vector of `n`, else `default`.
fn or_default(
    field: &str,
    obj: Option<&Bound<'_, PyAny>>,
    n: usize,
    default: &[f64],
) -> PyResult<Vec<f64>> {
    match obj.filter(|o| !o.is_none()) {
        Some(o) => vector(field, o, Some(n)),
        None => Ok(default.to_vec()),
    }
}

fn optional_vector(
    field: &str,
    obj: Option<&Bound<'_, PyAny>>,
    n: usize,
) -> PyResult<Option<Vec<f64>>> {
    obj.filter(|o| !o.is_none())
        .map(|o| vector(field, o, Some(n)))
        .transpose()
}

fn array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// Parses a `cdmp.primitive` document, or the primitive of a `cdmp.skill` document (a skill file
/// of the node's learning runs).
pub(crate) fn primitive_from_json(text: &str, source: &str) -> PyResult<Primitive> {
    let format = serde_json::from_str::<serde_json::Value>(text)
        .ok()
        .and_then(|v| v.get("format").and_then(|f| f.as_str()).map(String::from));
    if format.as_deref() == Some(cdmp::learning::FORMAT) {
        return Skill::from_json(text, source)
            .map(|s| s.primitive)
            .map_err(value_error);
    }
    Primitive::from_json(text).map_err(value_error)
}

#[pymethods]
impl PyPrimitive {
    /// Learns a primitive from a demonstration: `times` `(n,)` [s] strictly increasing,
    /// `positions` `(n, dofs)` [rad] (or `(n,)` for one DoF). With `limits = (lower, upper)` it
    /// is a CDMP (every sample strictly inside; `boundary_margin` in (0, 1) pulls samples on or
    /// beyond a limit inside by that fraction of the half range instead of refusing them); with
    /// `velocity_limits` and `acceleration_limits` too, its rollouts respect those as well.
    /// `limits=None` gives a plain DMP.
    #[staticmethod]
    #[pyo3(signature = (times, positions, limits=None, n_basis=50, velocity_limits=None,
        acceleration_limits=None, *, velocities=None, accelerations=None, boundary_margin=None))]
    #[allow(clippy::too_many_arguments)]
    fn imitate(
        py: Python<'_>,
        times: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
        limits: Option<&Bound<'_, PyAny>>,
        n_basis: usize,
        velocity_limits: Option<&Bound<'_, PyAny>>,
        acceleration_limits: Option<&Bound<'_, PyAny>>,
        velocities: Option<&Bound<'_, PyAny>>,
        accelerations: Option<&Bound<'_, PyAny>>,
        boundary_margin: Option<f64>,
    ) -> PyResult<Self> {
        guard(|| {
            let times = vector("times", times, None)?;
            let ns = times.len();
            let positions = rows("positions", positions, ns)?;
            let n = positions.first().map_or(0, Vec::len);
            let mut demo = Demonstration::new(times, positions);
            if let Some(v) = velocities.filter(|o| !o.is_none()) {
                demo.velocities = Some(rows("velocities", v, ns)?);
            }
            if let Some(a) = accelerations.filter(|o| !o.is_none()) {
                demo.accelerations = Some(rows("accelerations", a, ns)?);
            }
            let limits = parse_limits(limits, n)?;
            let kin = parse_kinematic(velocity_limits, acceleration_limits, n)?;
            let cfg = config(n_basis, boundary_margin);
            let p = py
                .detach(|| Primitive::imitate(&cfg, &demo, limits))
                .map_err(value_error)?;
            let p = p.with_kinematic_limits(kin).map_err(value_error)?;
            Ok(Self { inner: p })
        })
    }

    /// A primitive of the straight line from `start` to `goal` with a minimum-jerk time profile
    /// over `duration` [s] (no demonstration needed).
    #[staticmethod]
    #[pyo3(signature = (start, goal, duration, limits=None, n_basis=50))]
    fn min_jerk(
        start: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyAny>,
        duration: f64,
        limits: Option<&Bound<'_, PyAny>>,
        n_basis: usize,
    ) -> PyResult<Self> {
        guard(|| {
            let start = vector("start", start, None)?;
            let goal = vector("goal", goal, Some(start.len()))?;
            let limits = parse_limits(limits, start.len())?;
            let cfg = config(n_basis, None);
            let p =
                Primitive::min_jerk(&cfg, &start, &goal, duration, limits).map_err(value_error)?;
            Ok(Self { inner: p })
        })
    }

    /// Integrates a whole plan from `start` to `goal` (joint space; default: the demonstrated
    /// ones) sampled every `dt` [s] over `duration` [s] (default `tau`), with temporal scaling
    /// `tau` [s] (default: the demonstration's duration), from rest or from `start_velocity`
    /// [rad/s], under `coupling` (see `cdmp.Coupling`), integrating `substeps` steps per sample.
    #[pyo3(signature = (start=None, goal=None, dt=1e-3, duration=None, tau=None,
        start_velocity=None, coupling=None, substeps=1))]
    #[allow(clippy::too_many_arguments)]
    fn rollout(
        &self,
        py: Python<'_>,
        start: Option<&Bound<'_, PyAny>>,
        goal: Option<&Bound<'_, PyAny>>,
        dt: f64,
        duration: Option<f64>,
        tau: Option<f64>,
        start_velocity: Option<&Bound<'_, PyAny>>,
        coupling: Option<&Bound<'_, PyAny>>,
        substeps: usize,
    ) -> PyResult<PyTrajectory> {
        guard(|| {
            let p = &self.inner;
            let n = p.n_dofs();
            let start = or_default("start", start, n, p.start())?;
            let goal = or_default("goal", goal, n, p.goal())?;
            let v0 = optional_vector("start_velocity", start_velocity, n)?;
            let mut cpl = Couplings::from_py(coupling, n)?;
            let opts = RolloutOptions { dt, duration, tau };
            let run = |cpl: &mut Couplings| {
                p.rollout_from(&start, v0.as_deref(), &goal, &opts, substeps, cpl)
            };
            let tr = if cpl.needs_python() {
                run(&mut cpl)
            } else {
                py.detach(|| run(&mut cpl))
            }
            .map_err(value_error)?;
            cpl.check()?;
            PyTrajectory::from_core(py, tr)
        })
    }

    /// The online integrator from `start` to `goal` (default: the demonstrated ones), from rest
    /// or from `start_velocity` [rad/s], with temporal scaling `tau` [s].
    #[pyo3(signature = (start=None, goal=None, tau=None, start_velocity=None))]
    fn integrator(
        &self,
        start: Option<&Bound<'_, PyAny>>,
        goal: Option<&Bound<'_, PyAny>>,
        tau: Option<f64>,
        start_velocity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyIntegrator> {
        guard(|| {
            let p = &self.inner;
            let n = p.n_dofs();
            let start = or_default("start", start, n, p.start())?;
            let goal = or_default("goal", goal, n, p.goal())?;
            let v0 = optional_vector("start_velocity", start_velocity, n)?;
            let it = p
                .integrator_from(&start, v0.as_deref(), &goal, tau)
                .map_err(value_error)?;
            Ok(PyIntegrator { inner: it })
        })
    }

    /// The `cdmp.primitive` JSON document (the node's skill format).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Parses and checks a `cdmp.primitive` document; a `cdmp.skill` document (a skill file of
    /// the node's learning runs) gives its learned primitive.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        guard(|| {
            Ok(Self {
                inner: primitive_from_json(text, "skill JSON")?,
            })
        })
    }

    /// Reads a `cdmp.primitive` or `cdmp.skill` file.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        guard(|| {
            let text = std::fs::read_to_string(&path)
                .map_err(|e| bad(format!("cannot read '{}': {e}", path.display())))?;
            let source = format!("skill file {}", path.display());
            Ok(Self {
                inner: primitive_from_json(&text, &source)?,
            })
        })
    }

    /// Writes the `cdmp.primitive` document to `path`.
    fn save(&self, path: std::path::PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.inner.to_json())
            .map_err(|e| bad(format!("cannot write '{}': {e}", path.display())))
    }

    /// The plain DMP with the same weights (no position, velocity or acceleration limits): the
    /// contrast of every experiment.
    fn plain(&self) -> PyResult<Self> {
        guard(|| {
            let p = self
                .inner
                .with_space(Space::Joint)
                .and_then(|p| p.with_kinematic_limits(None))
                .map_err(value_error)?;
            Ok(Self { inner: p })
        })
    }

    /// The same weights as a CDMP inside `limits = (lower, upper)` (velocity and acceleration
    /// limits kept).
    fn with_limits(&self, limits: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let l = parse_limits(Some(limits), self.inner.n_dofs())?
                .ok_or_else(|| bad("limits: expected a (lower, upper) pair, got None"))?;
            let p = self
                .inner
                .with_space(Space::Bounded { limits: l })
                .map_err(value_error)?;
            Ok(Self { inner: p })
        })
    }

    /// This CDMP with velocity [rad/s] and acceleration [rad/s^2] limits (both `None`: none).
    #[pyo3(signature = (velocity_limits, acceleration_limits))]
    fn with_kinematic_limits(
        &self,
        velocity_limits: Option<&Bound<'_, PyAny>>,
        acceleration_limits: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let k = parse_kinematic(velocity_limits, acceleration_limits, self.inner.n_dofs())?;
            let p = self
                .inner
                .clone()
                .with_kinematic_limits(k)
                .map_err(value_error)?;
            Ok(Self { inner: p })
        })
    }

    /// Number of degrees of freedom.
    #[getter]
    fn n_dofs(&self) -> usize {
        self.inner.n_dofs()
    }

    /// Number of basis functions per DoF.
    #[getter]
    fn n_basis(&self) -> usize {
        self.inner.n_basis()
    }

    /// Duration of the demonstration = default `tau` [s].
    #[getter]
    fn tau(&self) -> f64 {
        self.inner.tau()
    }

    /// Demonstrated start [rad], `(n_dofs,)`.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.inner.start())
    }

    /// Default goal [rad], `(n_dofs,)`.
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.inner.goal())
    }

    /// Forcing weights in DMP space (exogenous for a CDMP), `(n_dofs, n_basis)` (a copy).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (n, nb) = (self.inner.n_dofs(), self.inner.n_basis());
        let a = Array2::from_shape_vec((n, nb), self.inner.weights().to_vec())
            .map_err(|e| bad(format!("weights: {e}")))?;
        Ok(a.into_pyarray(py))
    }

    /// Replaces the weights: `(n_dofs, n_basis)` or flat, finite.
    fn set_weights(&mut self, weights: &Bound<'_, PyAny>) -> PyResult<()> {
        let (w, _) = crate::array("weights", weights)?;
        self.inner.set_weights(&w).map_err(value_error)
    }

    /// `(lower, upper)` [rad] of a CDMP, `None` for a plain DMP.
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> Option<ArrayPair<'py>> {
        self.inner
            .limits()
            .map(|l| (array1(py, l.lower()), array1(py, l.upper())))
    }

    /// Velocity limits [rad/s], `None` when unset.
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.kinematic_limits().map(|k| array1(py, k.v_max()))
    }

    /// Acceleration limits [rad/s^2], `None` when unset.
    #[getter]
    fn acceleration_limits<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.kinematic_limits().map(|k| array1(py, k.a_max()))
    }

    /// True for a CDMP (position limits), False for a plain DMP.
    #[getter]
    fn is_bounded(&self) -> bool {
        self.inner.limits().is_some()
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        let kind = if self.inner.limits().is_some() {
            "CDMP"
        } else {
            "DMP"
        };
        format!(
            "Primitive({kind}, n_dofs={}, n_basis={}, tau={})",
            self.inner.n_dofs(),
            self.inner.n_basis(),
            self.inner.tau()
        )
    }

    /// Pickling through the JSON document.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let f = slf.get_type().getattr("from_json")?;
        Ok((f, (slf.borrow().inner.to_json(),)))
    }
}

/// A sampled joint-space trajectory: `times` `(n,)` [s], `positions`, `velocities`,
/// `accelerations` `(n, n_dofs)` [rad, rad/s, rad/s^2].
#[pyclass(name = "Trajectory", module = "cdmp", frozen)]
pub struct PyTrajectory {
    times: Py<PyArray1<f64>>,
    positions: Py<PyArray2<f64>>,
    velocities: Py<PyArray2<f64>>,
    accelerations: Py<PyArray2<f64>>,
    n_dofs: usize,
    len: usize,
}

impl PyTrajectory {
    /// The core's trajectory as numpy arrays (moved, not copied).
    pub(crate) fn from_core(py: Python<'_>, tr: Trajectory) -> PyResult<Self> {
        let (n, d) = (tr.len(), tr.n_dofs);
        let shape = |v: Vec<f64>| -> PyResult<Py<PyArray2<f64>>> {
            Array2::from_shape_vec((n, d), v)
                .map(|a| a.into_pyarray(py).unbind())
                .map_err(|e| bad(format!("trajectory: {e}")))
        };
        Ok(Self {
            positions: shape(tr.positions)?,
            velocities: shape(tr.velocities)?,
            accelerations: shape(tr.accelerations)?,
            times: PyArray1::from_vec(py, tr.times).unbind(),
            n_dofs: d,
            len: n,
        })
    }
}

#[pymethods]
impl PyTrajectory {
    /// Sample times [s], `(n,)`, starting at 0.
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.times.bind(py).clone()
    }

    /// Positions [rad], `(n, n_dofs)`.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.positions.bind(py).clone()
    }

    /// Velocities [rad/s], `(n, n_dofs)`.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.velocities.bind(py).clone()
    }

    /// Accelerations [rad/s^2], `(n, n_dofs)`.
    #[getter]
    fn accelerations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.accelerations.bind(py).clone()
    }

    /// Number of degrees of freedom.
    #[getter]
    fn n_dofs(&self) -> usize {
        self.n_dofs
    }

    fn __len__(&self) -> usize {
        self.len
    }

    fn __repr__(&self) -> String {
        format!("Trajectory(samples={}, n_dofs={})", self.len, self.n_dofs)
    }
}

/// The online integrator: `step(dt)` returns the reference at the current time, then advances.
#[pyclass(name = "Integrator", module = "cdmp")]
pub struct PyIntegrator {
    inner: Integrator,
}

type Step<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

#[pymethods]
impl PyIntegrator {
    /// Returns `(y, dy, ddy)` at the current time (each `(n_dofs,)`), then advances by `dt` [s]
    /// under `coupling`.
    #[pyo3(signature = (dt, coupling=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        dt: f64,
        coupling: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Step<'py>> {
        guard(|| {
            Integrator::check_dt(dt).map_err(value_error)?;
            let mut cpl = Couplings::from_py(coupling, self.inner.n_dofs())?;
            let out = self.inner.step(dt, &mut cpl);
            let r = (array1(py, out.y), array1(py, out.dy), array1(py, out.ddy));
            cpl.check()?;
            Ok(r)
        })
    }

    /// `(y, dy, ddy)` at the current time without advancing.
    #[pyo3(signature = (coupling=None))]
    fn current<'py>(
        &mut self,
        py: Python<'py>,
        coupling: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Step<'py>> {
        guard(|| {
            let mut cpl = Couplings::from_py(coupling, self.inner.n_dofs())?;
            let out = self.inner.current(&mut cpl);
            let r = (array1(py, out.y), array1(py, out.dy), array1(py, out.ddy));
            cpl.check()?;
            Ok(r)
        })
    }

    /// Moves the goal [rad] while running (the goal system relaxes to it); inside the limits
    /// for a CDMP.
    fn set_goal(&mut self, goal: &Bound<'_, PyAny>) -> PyResult<()> {
        let g = vector("goal", goal, Some(self.inner.n_dofs()))?;
        self.inner.set_goal(&g).map(|_| ()).map_err(value_error)
    }

    /// Time since the start [s].
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// Phase `s` of the canonical system, in (0, 1].
    #[getter]
    fn phase(&self) -> f64 {
        self.inner.phase()
    }

    /// Temporal scaling `tau` [s].
    #[getter]
    fn tau(&self) -> f64 {
        self.inner.tau()
    }

    /// Number of degrees of freedom.
    #[getter]
    fn n_dofs(&self) -> usize {
        self.inner.n_dofs()
    }
}
