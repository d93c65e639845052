//! Damped pseudoinverses and the null-space projector.
//!
//! With the SVD `A = U S V^T`, the damped pseudoinverse is
//! `A^+ = V diag(s_i / (s_i^2 + lambda_i^2)) U^T`. The damping is singular-value dependent
//! (Maciejewski and Klein; Chiaverini): `lambda_i^2 = lambda^2 (1 - (s_i / threshold)^2)` for
//! `s_i < threshold` and `0` above, so `A^+` is the exact Moore-Penrose inverse away from
//! singularities (and `I - J^+ J` an exact projector there), and stays bounded by
//! `1 / (2 lambda)` near them. Never NaN for finite input.

use nalgebra::{DMatrix, Matrix3, Matrix3xX, MatrixXx3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{CdmpError, Result};

/// Damping of a pseudoinverse (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Damping {
    /// Singular values below this [units of the matrix] are damped; `> 0`.
    pub threshold: f64,
    /// Damping at a singular value of 0 [units of the matrix]; `> 0`.
    pub lambda: f64,
}

impl Default for Damping {
    /// `threshold = 0.02`, `lambda = 0.02` (a 3 x n position Jacobian of the iCub arm has
    /// singular values around 0.1-0.5 m/rad away from singularities).
    fn default() -> Self {
        Self {
            threshold: 0.02,
            lambda: 0.02,
        }
    }
}

impl Damping {
    /// Checks that both numbers are finite and positive.
    ///
    /// # Errors
    /// [`CdmpError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        for (field, value) in [
            ("damping.threshold", self.threshold),
            ("damping.lambda", self.lambda),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(CdmpError::InvalidParameter {
                    field: field.into(),
                    value,
                    reason: "must be finite and > 0".into(),
                });
            }
        }
        Ok(())
    }

    /// The factor `s / (s^2 + lambda(s)^2)` that replaces `1 / s`; never NaN, `0` for `s = 0`.
    #[inline]
    pub fn inverse_singular_value(&self, s: f64) -> f64 {
        let s = s.max(0.0);
        let l2 = if s < self.threshold {
            let r = s / self.threshold;
            self.lambda * self.lambda * (1.0 - r * r)
        } else {
            0.0
        };
        let den = s * s + l2;
        if den > 0.0 && den.is_finite() {
            s / den
        } else {
            0.0
        }
    }
}

/// Damped pseudoinverse of any matrix `a` (m x n -> n x m) by SVD. Allocates.
///
/// # Errors
/// [`CdmpError::NotFinite`] for a non-finite entry of `a` (flat column-major index).
///
/// # Examples
/// ```
/// use nalgebra::DMatrix;
/// let a = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 2.0, 0.0]);
/// let p = cdmp::kinematics::damped_pinv(&a, &cdmp::kinematics::Damping::default()).unwrap();
/// assert!((&a * &p - DMatrix::<f64>::identity(2, 2)).norm() < 1e-12);
/// ```
pub fn damped_pinv(a: &DMatrix<f64>, damping: &Damping) -> Result<DMatrix<f64>> {
    if let Some(index) = a.iter().position(|v| !v.is_finite()) {
        return Err(CdmpError::NotFinite {
            field: "matrix".into(),
            index,
            value: a[index],
        });
    }
    let (m, n) = a.shape();
    if m == 0 || n == 0 {
        return Ok(DMatrix::zeros(n, m));
    }
    let svd = a.clone().svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Ok(DMatrix::zeros(n, m));
    };
    let mut out = DMatrix::zeros(n, m);
    for (i, &s) in svd.singular_values.iter().enumerate() {
        let f = damping.inverse_singular_value(s);
        if f != 0.0 {
            out += v_t.row(i).transpose() * u.column(i).transpose() * f;
        }
    }
    Ok(out)
}

/// Damped pseudoinverse of a 3 x n matrix `j` into `out` (n x 3), without allocation (when
/// `out` already has the right shape).
///
/// Uses the eigen-decomposition of the 3 x 3 `J J^T = U S^2 U^T`:
/// `J^+ = J^T U diag(f(s_i) / s_i) U^T`, which equals the SVD form of the module docs. Returns
/// the smallest singular value of `j`. A non-finite `j` gives `out = 0` and `NaN` is never
/// written.
pub fn damped_pinv_3xn(j: &Matrix3xX<f64>, damping: &Damping, out: &mut MatrixXx3<f64>) -> f64 {
    let n = j.ncols();
    if out.nrows() != n {
        *out = MatrixXx3::zeros(n);
    }
    if j.iter().any(|v| !v.is_finite()) {
        out.fill(0.0);
        return 0.0;
    }
    let jjt: Matrix3<f64> = j * j.transpose();
    let Some(eig) = SymmetricEigen::try_new(jjt, 1e-15, 200) else {
        out.fill(0.0);
        return 0.0;
    };
    let mut w = Vector3::zeros();
    let mut s_min = f64::INFINITY;
    for i in 0..3 {
        let s = eig.eigenvalues[i].max(0.0).sqrt();
        s_min = s_min.min(s);
        // f(s)/s = 1 / (s^2 + lambda^2(s)); with f(0) = 0 handled through the limit
        let den = {
            let l2 = if s < damping.threshold {
                let r = s / damping.threshold;
                damping.lambda * damping.lambda * (1.0 - r * r)
            } else {
                0.0
            };
            s * s + l2
        };
        w[i] = if den > 0.0 && den.is_finite() {
            1.0 / den
        } else {
            0.0
        };
    }
    let u = eig.eigenvectors;
    let m: Matrix3<f64> = u * Matrix3::from_diagonal(&w) * u.transpose();
    j.tr_mul_to(&m, out);
    if out.iter().any(|v| !v.is_finite()) {
        out.fill(0.0);
    }
    s_min
}

/// Null-space projector `N = I - J^+ J` (n x n) into `out`, from `j` (3 x n) and its
/// pseudoinverse `j_pinv` (n x 3). `out` is resized only if it is not n x n.
pub fn null_space_projector(j: &Matrix3xX<f64>, j_pinv: &MatrixXx3<f64>, out: &mut DMatrix<f64>) {
    let n = j.ncols();
    if out.shape() != (n, n) {
        *out = DMatrix::zeros(n, n);
    }
    j_pinv.mul_to(j, out);
    out.neg_mut();
    for i in 0..n {
        out[(i, i)] += 1.0;
    }
}
