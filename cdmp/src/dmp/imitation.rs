//! Imitation of a demonstration: the forcing target and its regression onto the basis.
//!
//! For a demonstration `x(t)` of duration `tau` (in DMP space: `y`, or `xi = atanh((y - o)/d)` for
//! a CDMP), the forcing target is `f(t) = tau^2 ddx - a_z (b_z (g - x) - tau dx)` with
//! `g = x(t_N)`, and the weights solve `f(t_i) ~ s_i sum_j phi_j(s_i) w_j` (phi normalised).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_len, CdmpError, Result};

use super::Basis;
use crate::simd::{self, fit::Rows};

/// A demonstration sampled at arbitrary, strictly increasing times.
///
/// `positions[k]` is the sample at `times[k]` (length `n_dofs` each). Velocities and accelerations
/// are optional; when absent they are derived by second-order finite differences.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Demonstration {
    /// Sample times [s], strictly increasing, at least 3.
    pub times: Vec<f64>,
    /// Positions per sample [rad], `n_samples x n_dofs`.
    pub positions: Vec<Vec<f64>>,
    /// Velocities per sample [rad/s], same shape, optional.
    #[serde(default)]
    pub velocities: Option<Vec<Vec<f64>>>,
    /// Accelerations per sample [rad/s^2], same shape, optional.
    #[serde(default)]
    pub accelerations: Option<Vec<Vec<f64>>>,
}

impl Demonstration {
    /// A demonstration of positions only.
    pub fn new(times: Vec<f64>, positions: Vec<Vec<f64>>) -> Self {
        Self {
            times,
            positions,
            velocities: None,
            accelerations: None,
        }
    }

    /// Number of degrees of freedom (length of the first sample; 0 if empty).
    pub fn n_dofs(&self) -> usize {
        self.positions.first().map_or(0, Vec::len)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Duration `t_N - t_0` [s].
    pub fn duration(&self) -> f64 {
        match (self.times.first(), self.times.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// Validates shapes, finiteness and times; names the field, sample and value that is wrong.
    pub fn validate(&self) -> Result<()> {
        if self.times.len() < 3 {
            return Err(CdmpError::BadTimes {
                reason: format!("needs at least 3 samples, got {}", self.times.len()),
            });
        }
        check_finite("demonstration.times", &self.times)?;
        for k in 1..self.times.len() {
            if self.times[k] <= self.times[k - 1] {
                return Err(CdmpError::BadTimes {
                    reason: format!(
                        "not strictly increasing at sample {k}: {} after {}",
                        self.times[k],
                        self.times[k - 1]
                    ),
                });
            }
        }
        check_len(
            "demonstration.positions",
            self.positions.len(),
            self.times.len(),
        )?;
        let n = self.n_dofs();
        if n == 0 {
            return Err(CdmpError::SizeMismatch {
                field: "demonstration.positions[0]".into(),
                actual: 0,
                expected: 1,
            });
        }
        let check_rows = |name: &str, rows: &[Vec<f64>]| -> Result<()> {
            check_len(name, rows.len(), self.times.len())?;
            for (k, r) in rows.iter().enumerate() {
                // format the field name only on failure (this runs once per sample)
                if r.len() != n || r.iter().any(|v| !v.is_finite()) {
                    check_len(&format!("{name}[{k}]"), r.len(), n)?;
                    check_finite(&format!("{name}[{k}]"), r)?;
                }
            }
            Ok(())
        };
        check_rows("demonstration.positions", &self.positions)?;
        if let Some(v) = &self.velocities {
            check_rows("demonstration.velocities", v)?;
        }
        if let Some(a) = &self.accelerations {
            check_rows("demonstration.accelerations", a)?;
        }
        Ok(())
    }
}

/// Regression of the forcing target onto the basis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Regression {
    /// Ridge least squares on the normalised basis: `(Phi^T Phi + lambda I) w = Phi^T f`, with
    /// `lambda = relative * trace(Phi^T Phi) / n_basis`.
    Ridge {
        /// Regularisation relative to the mean diagonal of `Phi^T Phi` (>= 0).
        relative: f64,
    },
    /// Locally weighted regression of Ijspeert 2013: `w_j = sum s psi_j f / sum s^2 psi_j`.
    Lwr,
}

impl Default for Regression {
    fn default() -> Self {
        Regression::Ridge { relative: 1e-9 }
    }
}

impl Regression {
    /// Checks the regularisation.
    pub fn validate(&self) -> Result<()> {
        if let Regression::Ridge { relative } = *self {
            if !(relative.is_finite() && relative >= 0.0) {
                return Err(CdmpError::InvalidParameter {
                    field: "dmp.regression.relative".into(),
                    value: relative,
                    reason: "must be finite and >= 0".into(),
                });
            }
        }
        Ok(())
    }
}

/// What imitation did besides fitting: for the user and for tests.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ImitationReport {
    /// DoFs whose demonstration starts where it ends: fitted with fixed (unscaled) forcing.
    pub fixed_scaling_dofs: Vec<usize>,
    /// Demonstration samples pulled inside the limits by the boundary margin: `(sample, dof,
    /// original, adjusted)`.
    pub adjusted_samples: Vec<(usize, usize, f64, f64)>,
    /// RMS of the forcing-target residual per DoF (DMP space).
    pub forcing_rmse: Vec<f64>,
}

/// Non-uniform second-order central differences (like `numpy.gradient` with edge_order 2).
#[cfg(test)]
pub(crate) fn gradient(t: &[f64], x: &[f64]) -> Vec<f64> {
    Gradient::new(t).apply(x)
}

/// The factors of [`gradient`] on one time grid, computed once for every signal sampled on it:
/// the same operations on the signal as the formula computed in full, the same bits.
pub(crate) struct Gradient {
    /// Interior sample `i`: `[h1^2, h2^2, h2^2 - h1^2, h1 h2 (h1 + h2)]`; the first and last
    /// entries hold the one-sided edge coefficients of `x[0..3]` and `x[n-3..n]` (and a 0).
    coeffs: Vec<[f64; 4]>,
    /// `t[1] - t[0]` for a grid of two samples (0 otherwise).
    two: f64,
}

impl Gradient {
    /// The coefficients on the grid `t` (strictly increasing).
    pub fn new(t: &[f64]) -> Self {
        let n = t.len();
        if n < 3 {
            let two = if n == 2 { t[1] - t[0] } else { 0.0 };
            return Self {
                coeffs: Vec::new(),
                two,
            };
        }
        let mut coeffs = Vec::with_capacity(n);
        // second-order one-sided at the edges
        let (h1, h2) = (t[1] - t[0], t[2] - t[1]);
        coeffs.push([
            -(2.0 * h1 + h2) / (h1 * (h1 + h2)),
            (h1 + h2) / (h1 * h2),
            -h1 / (h2 * (h1 + h2)),
            0.0,
        ]);
        for i in 1..n - 1 {
            let h1 = t[i] - t[i - 1];
            let h2 = t[i + 1] - t[i];
            coeffs.push([h1 * h1, h2 * h2, h2 * h2 - h1 * h1, h1 * h2 * (h1 + h2)]);
        }
        let (h1, h2) = (t[n - 2] - t[n - 3], t[n - 1] - t[n - 2]);
        coeffs.push([
            h2 / (h1 * (h1 + h2)),
            -(h1 + h2) / (h1 * h2),
            (2.0 * h2 + h1) / (h2 * (h1 + h2)),
            0.0,
        ]);
        Self { coeffs, two: 0.0 }
    }

    /// The derivative of `x` (sampled on the grid).
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        if n < 3 {
            return if n == 2 {
                let v = (x[1] - x[0]) / self.two;
                vec![v, v]
            } else {
                vec![0.0; n]
            };
        }
        let (first, last) = (self.coeffs[0], self.coeffs[n - 1]);
        let mut d = Vec::with_capacity(n);
        d.push(first[0] * x[0] + first[1] * x[1] + first[2] * x[2]);
        for (i, c) in self.coeffs[1..n - 1]
            .iter()
            .enumerate()
            .map(|(i, c)| (i + 1, c))
        {
            d.push((c[0] * x[i + 1] - c[1] * x[i - 1] + c[2] * x[i]) / c[3]);
        }
        d.push(last[0] * x[n - 3] + last[1] * x[n - 2] + last[2] * x[n - 1]);
        d
    }
}

/// Fits weights (row-major `n_dofs x n_basis`) to the forcing targets `f[dof][sample]` at phases
/// `s[sample]`. Returns the weights and the residual RMS per DoF.
pub(crate) fn fit_weights(
    basis: &Basis,
    regression: Regression,
    s: &[f64],
    f: &[Vec<f64>],
) -> Result<(Vec<f64>, Vec<f64>)> {
    let nb = basis.len();
    let ns = s.len();
    let nd = f.len();
    // rows of the design matrix Phi[i][j] = s_i * phi_j(s_i), each nonzero on a window only
    let mut rows = Rows {
        lo: Vec::with_capacity(ns),
        off: Vec::with_capacity(ns + 1),
        vals: Vec::with_capacity(ns * 20),
    };
    rows.off.push(0);
    let mut buf = vec![0.0; nb];
    let mut window = (0, 1);
    for &si in s {
        // searched from the last sample's window: the same window and values for any start
        let (lo, hi) = basis.normalized_window(si, window, &mut buf);
        window = (lo, hi);
        rows.lo.push(lo);
        rows.vals.extend(buf[lo..hi].iter().map(|p| si * p));
        rows.off.push(rows.vals.len());
    }
    let mut w = vec![0.0; nd * nb];
    match regression {
        Regression::Ridge { relative } => {
            // normal equations accumulated over the windows: O(ns * window^2), flat row-major
            let mut af = vec![0.0; nb * nb];
            let mut bf = vec![0.0; nd * nb];
            simd::fit::normal_equations(&rows, f, nb, &mut af, &mut bf);
            let mut a = DMatrix::<f64>::from_row_slice(nb, nb, &af);
            let rhs = DMatrix::<f64>::from_column_slice(nb, nd, &bf);
            let mean_diag = a.trace() / nb as f64;
            let lambda = (relative * mean_diag).max(1e-300) + 1e-14 * mean_diag;
            for j in 0..nb {
                a[(j, j)] += lambda;
            }
            let chol = a.cholesky().ok_or_else(|| CdmpError::InvalidParameter {
                field: "dmp.regression.relative".into(),
                value: relative,
                reason: "the regularised normal equations are not positive definite".into(),
            })?;
            let sol = chol.solve(&rhs);
            for d in 0..nd {
                for j in 0..nb {
                    w[d * nb + j] = sol[(j, d)];
                }
            }
        }
        Regression::Lwr => {
            let mut raw = vec![0.0; nb];
            let mut num = vec![vec![0.0; nb]; nd];
            let mut den = vec![0.0; nb];
            for (i, &si) in s.iter().enumerate() {
                basis.raw(si, &mut raw);
                for j in 0..nb {
                    den[j] += si * si * raw[j];
                    for d in 0..nd {
                        num[d][j] += si * raw[j] * f[d][i];
                    }
                }
            }
            // a kernel whose support in the data is negligible next to the best supported one
            // (e.g. a fast phase, large alpha_s, leaves late kernels with ~0 activation) gets no
            // weight: num / den would be a ratio of two underflowed sums, a huge meaningless
            // weight that breaks the rollout and the saved model
            let den_max = den.iter().copied().fold(0.0, f64::max);
            for d in 0..nd {
                for j in 0..nb {
                    w[d * nb + j] = if den[j] > 1e-300 && den[j] > 1e-12 * den_max {
                        num[d][j] / den[j]
                    } else {
                        0.0
                    };
                }
            }
        }
    }
    let ss = simd::fit::squared_residuals(&rows, f, &w, nb);
    let mut rmse = vec![0.0; nd];
    for d in 0..nd {
        let ss = ss[d];
        rmse[d] = (ss / ns as f64).sqrt();
        if !rmse[d].is_finite() {
            return Err(CdmpError::InvalidParameter {
                field: format!("forcing fit of DoF {d}"),
                value: rmse[d],
                reason: "the residual of the fitted forcing term is not finite: the basis \
                         (n_basis, alpha_s, width_factor) cannot represent this demonstration; \
                         use fewer, wider basis functions or a smaller alpha_s"
                    .into(),
            });
        }
    }
    Ok((w, rmse))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_exact_on_quadratics_nonuniform() {
        let t: Vec<f64> = (0..20).map(|i| (i as f64 * 0.1).powf(1.3)).collect();
        let x: Vec<f64> = t.iter().map(|t| 3.0 * t * t - 2.0 * t + 1.0).collect();
        let d = gradient(&t, &x);
        for (ti, di) in t.iter().zip(&d) {
            assert!((di - (6.0 * ti - 2.0)).abs() < 1e-9, "{ti} {di}");
        }
    }

    #[test]
    fn validation_names_culprits() {
        let ok = Demonstration::new(vec![0.0, 0.5, 1.0], vec![vec![0.0], vec![0.5], vec![1.0]]);
        ok.validate().unwrap();
        let mut d = ok.clone();
        d.times[2] = 0.5;
        let e = d.validate().unwrap_err().to_string();
        assert!(e.contains("sample 2") && e.contains("0.5"), "{e}");
        let mut d = ok.clone();
        d.positions[1][0] = f64::NAN;
        let e = d.validate().unwrap_err().to_string();
        assert!(e.contains("demonstration.positions[1][0]"), "{e}");
        let mut d = ok.clone();
        d.positions[2] = vec![1.0, 2.0];
        let e = d.validate().unwrap_err().to_string();
        assert!(
            e.contains("demonstration.positions[2]") && e.contains("length 2"),
            "{e}"
        );
        let d = Demonstration::new(vec![0.0, 1.0], vec![vec![0.0], vec![1.0]]);
        assert!(d.validate().unwrap_err().to_string().contains("at least 3"));
    }
}
