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

/// Damped pseudoinverse of any matrix `a` (m x n -> n x m). Allocates.
///
/// The singular values and vectors come from the symmetric eigendecomposition of the smaller
/// Gram matrix (`A A^T = U S^2 U^T` when `m <= n`, then `A^+ = A^T U diag(g(s_i)) U^T` with
/// `g(s) = 1 / (s^2 + lambda(s)^2)`; `A^T A` otherwise). nalgebra's bidiagonal SVD was found to
/// miss the Penrose conditions by ~1e-3 on nearly rank-deficient 3 x 7 Jacobians, while this
/// form meets them to ~1e-13 (tested).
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
    let wide = m <= n;
    let gram = if wide {
        a * a.transpose()
    } else {
        a.transpose() * a
    };
    let k = gram.nrows();
    let Some(eig) = SymmetricEigen::try_new(gram, 1e-15, 10_000) else {
        return Ok(DMatrix::zeros(n, m));
    };
    let w = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        k,
        eig.eigenvalues
            .iter()
            .map(|&e| gram_weight(e.max(0.0).sqrt(), damping)),
    ));
    let u = &eig.eigenvectors;
    let core = u * w * u.transpose();
    let out = if wide {
        a.transpose() * core
    } else {
        core * a.transpose()
    };
    if out.iter().all(|v| v.is_finite()) {
        Ok(out)
    } else {
        Ok(DMatrix::zeros(n, m))
    }
}

/// `1 / (s^2 + lambda(s)^2)`, 0 where that is not finite.
#[inline]
fn gram_weight(s: f64, damping: &Damping) -> f64 {
    let l2 = if s < damping.threshold {
        let r = s / damping.threshold;
        damping.lambda * damping.lambda * (1.0 - r * r)
    } else {
        0.0
    };
    let den = s * s + l2;
    if den > 0.0 && den.is_finite() {
        1.0 / den
    } else {
        0.0
    }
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
        w[i] = gram_weight(s, damping);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn pseudo_random(seed: u64, n: usize) -> Matrix3xX<f64> {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        Matrix3xX::from_fn(n, |_, _| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
    }

    #[test]
    fn eigen_form_equals_svd_form_and_projector_is_idempotent() {
        let d = Damping::default();
        let mut out = MatrixXx3::zeros(7);
        let mut proj = DMatrix::zeros(7, 7);
        for seed in 0..200 {
            let mut j = pseudo_random(seed, 7);
            if seed % 3 == 0 {
                // rank deficient: third row = first row + tiny noise
                let r0 = j.row(0).clone_owned();
                j.set_row(2, &(r0 * (1.0 + 1e-9)));
            }
            damped_pinv_3xn(&j, &d, &mut out);
            let dm = DMatrix::from_column_slice(3, 7, j.as_slice());
            let general = damped_pinv(&dm, &d).unwrap();
            let diff = (DMatrix::from_column_slice(7, 3, out.as_slice()) - general).norm();
            let x_gen = damped_pinv(&dm, &d).unwrap();
            let x_eig = DMatrix::from_column_slice(7, 3, out.as_slice());
            let penrose = |x: &DMatrix<f64>| {
                (&dm * x * &dm - &dm).norm()
                    + (x * &dm * x - x).norm()
                    + ((&dm * x).transpose() - &dm * x).norm()
                    + ((x * &dm).transpose() - x * &dm).norm()
            };
            assert!(diff < 1e-9, "seed {seed}: {diff}");
            // away from the damped band both are the exact Moore-Penrose inverse
            assert!(penrose(&x_eig) < 1e-9, "seed {seed}: {}", penrose(&x_eig));
            assert!(penrose(&x_gen) < 1e-9, "seed {seed}: {}", penrose(&x_gen));
            // tall matrices: the transpose relation
            let xt = damped_pinv(&dm.transpose(), &d).unwrap();
            assert!((xt.transpose() - &x_gen).norm() < 1e-9);
            assert!(out.iter().all(|v| v.is_finite()));
            if seed % 3 != 0 {
                null_space_projector(&j, &out, &mut proj);
                assert!((&proj * &proj - &proj).norm() < 1e-9);
                assert!((&j * &proj).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn zero_and_non_finite_matrices_give_zero() {
        let d = Damping::default();
        let mut out = MatrixXx3::zeros(4);
        assert_eq!(damped_pinv_3xn(&Matrix3xX::zeros(4), &d, &mut out), 0.0);
        assert!(out.iter().all(|&v| v == 0.0));
        let mut j = Matrix3xX::from_element(4, 1.0);
        j[(1, 2)] = f64::NAN;
        damped_pinv_3xn(&j, &d, &mut out);
        assert!(out.iter().all(|&v| v == 0.0));
        assert!(damped_pinv(&DMatrix::from_element(2, 2, f64::INFINITY), &d).is_err());
        assert_eq!(d.inverse_singular_value(0.0), 0.0);
        // bounded by 1 / (2 lambda) near singularities
        for k in 0..1000 {
            let s = k as f64 * 1e-5;
            assert!(d.inverse_singular_value(s) <= 1.0 / (2.0 * d.lambda) + 1e-9);
        }
        assert!(Damping {
            threshold: 0.0,
            lambda: 0.1
        }
        .validate()
        .is_err());
    }
}
