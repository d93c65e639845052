//! `cdmp` for Python: the bounded movement primitives of the `cdmp` core behind PyO3, numpy in
//! and out.
//!
//! The Python package is `cdmp` (`cdmp_py/python/cdmp`), this library its native module
//! `cdmp._cdmp`. The nouns are the core's: [`primitive::PyPrimitive`] (`cdmp.Primitive`),
//! its [`primitive::PyTrajectory`] and [`primitive::PyIntegrator`], the coupling terms of
//! [`coupling`] and the PI² learner of [`pi2`]. The bindings only convert: every number comes
//! from the core, every refusal is the core's [`cdmp::CdmpError`] raised as `ValueError` with the
//! core's message, and a Rust panic is caught at the boundary and raised as `RuntimeError`
//! (see [`guard`]) instead of crossing it.

use std::panic::{catch_unwind, AssertUnwindSafe};

use numpy::{AllowTypeChange, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

pub mod coupling;
pub mod pi2;
pub mod primitive;

/// Two arrays, e.g. `(lower, upper)` limits.
pub type ArrayPair<'py> = (
    Bound<'py, numpy::PyArray1<f64>>,
    Bound<'py, numpy::PyArray1<f64>>,
);

/// The core's error as a Python `ValueError` carrying the core's message.
pub fn value_error(e: cdmp::CdmpError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A `ValueError` with `msg`.
pub fn bad(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// Runs `f`, turning a Rust panic into a Python `RuntimeError` (the message says it is a bug of
/// cdmp, not of the input) so that no panic crosses into Python.
pub fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "cdmp internal error (a bug, please report it): {msg}"
            )))
        }
    }
}

/// An array-like of numbers as a flat `Vec` and its shape (numpy's conversion: lists, tuples,
/// integer arrays and any float array). `field` names the input in the error.
pub fn array(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e| {
        bad(format!(
            "{field}: expected an array of numbers, got {}: {e}",
            type_name(obj)
        ))
    })?;
    let shape = a.shape().to_vec();
    // as_slice also accepts Fortran order (its memory order): only C order is copied as a slice
    let data = match a.as_slice() {
        Ok(s) if a.is_c_contiguous() => s.to_vec(),
        _ => a.as_array().iter().copied().collect(),
    };
    Ok((data, shape))
}

/// A 1-D array-like of length `n` (`None`: any length). A scalar counts as `n` copies of itself
/// when `n` is given.
pub fn vector(field: &str, obj: &Bound<'_, PyAny>, n: Option<usize>) -> PyResult<Vec<f64>> {
    let (data, shape) = array(field, obj)?;
    match (shape.len(), n) {
        (0, Some(n)) => Ok(vec![data[0]; n]),
        (1, Some(n)) if shape[0] != n => Err(bad(format!(
            "{field} has length {}, expected {n}",
            shape[0]
        ))),
        (1, _) => Ok(data),
        _ => Err(bad(format!(
            "{field} must be 1-D (one value per DoF), got shape {shape:?}"
        ))),
    }
}

/// A 2-D array-like `(rows, cols)` as its rows (a 1-D one counts as one column), copied once.
pub fn matrix_rows(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<(Vec<Vec<f64>>, usize)> {
    let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e| {
        bad(format!(
            "{field}: expected an array of numbers, got {}: {e}",
            type_name(obj)
        ))
    })?;
    let shape = a.shape().to_vec();
    let cols = match shape.len() {
        1 => 1,
        2 if shape[1] > 0 => shape[1],
        2 => return Err(bad(format!("{field} has no DoFs: shape {shape:?}"))),
        _ => {
            return Err(bad(format!(
                "{field} must be 2-D (samples x DoFs), got shape {shape:?}"
            )))
        }
    };
    let rows = match a.as_slice() {
        Ok(s) if a.is_c_contiguous() => s.chunks_exact(cols).map(<[f64]>::to_vec).collect(),
        _ => {
            let flat: Vec<f64> = a.as_array().iter().copied().collect();
            flat.chunks_exact(cols).map(<[f64]>::to_vec).collect()
        }
    };
    Ok((rows, cols))
}

/// The Python type name of `obj` (for error messages).
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// The native module `cdmp._cdmp` (re-exported by the package `cdmp`).
#[pymodule]
fn _cdmp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<primitive::PyPrimitive>()?;
    m.add_class::<primitive::PyTrajectory>()?;
    m.add_class::<primitive::PyIntegrator>()?;
    m.add_class::<coupling::PyChain>()?;
    m.add_class::<coupling::PyConstantCoupling>()?;
    m.add_class::<coupling::PySphereField>()?;
    m.add_class::<coupling::PyBoxField>()?;
    m.add_class::<pi2::PyPi2>()?;
    Ok(())
}
