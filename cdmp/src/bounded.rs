//! The exogenous transform of CDMPs (Eq. 19-20, 27-29).
//!
//! A bounded joint coordinate `y` in `(lower, upper)` is written as
//! `y = d tanh(xi) + o`, with centre `o = (lower + upper) / 2` and half range
//! `d = (upper - lower) / 2` (the paper's Eq. 19 swaps the two names; Eq. 3 has them right).
//! The DMP runs on the unbounded exogenous state `xi`; outputs are mapped back with
//!
//! * `dy  = d (1 - tanh^2 xi) dxi`                                   (Eq. 28)
//! * `ddy = d (1 - tanh^2 xi) ddxi - 2 d tanh(xi) (1 - tanh^2 xi) dxi^2` (Eq. 29)
//!
//! Floating point: `tanh` is exactly `+-1` for `|xi| > ~19.1`, where `1 - tanh^2` is 0 and the
//! inverse Jacobian overflows. `|xi|` is therefore capped at [`XI_MAX`], the inverse Jacobian uses
//! a floor, and every returned position is clamped into `[lower, upper]` as a last guard against
//! rounding in `d tanh(xi) + o`.

use serde::{Deserialize, Serialize};

use crate::error::{CdmpError, Result};

/// Largest `|xi|` the integrator lets the exogenous state reach. `1 - tanh^2(XI_MAX) ~ 3.7e-13`,
/// so a position can get within `~1e-12` half-ranges of a limit but never onto it.
pub const XI_MAX: f64 = 15.0;

/// Largest `|dxi|` (exogenous velocity [1/s]) the integrator lets the state reach.
pub const DXI_MAX: f64 = 1.0e9;

/// Largest `|ddxi|` (exogenous acceleration [1/s^2]) the integrator applies: a larger push
/// (forcing term, coupling) saturates here, so that every output, `ddy` included, stays finite
/// (`|ddy| <= d DDXI_MAX + 2 d DXI_MAX^2`).
pub const DDXI_MAX: f64 = 1.0e24;

/// Largest `|lower|`, `|upper|` of [`Limits`]: larger bounds are refused (their half range would
/// overflow the outputs, and no joint or Cartesian coordinate is that large).
pub const LIMIT_ABS_MAX: f64 = 1.0e6;

/// Per-joint position limits of a CDMP (all slices of length `n_dofs`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Limits {
    /// Checked constructor: equal lengths, finite values within `±LIMIT_ABS_MAX`,
    /// `lower[i] < upper[i]`.
    ///
    /// # Examples
    /// ```
    /// let lim = cdmp::Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).unwrap();
    /// assert_eq!(lim.centre(1), 1.0);
    /// assert!(cdmp::Limits::new(vec![1.0], vec![1.0]).is_err());
    /// ```
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        crate::error::check_len("limits.upper", upper.len(), lower.len())?;
        crate::error::check_finite("limits.lower", &lower)?;
        crate::error::check_finite("limits.upper", &upper)?;
        for (field, v) in [("limits.lower", &lower), ("limits.upper", &upper)] {
            if let Some(i) = v.iter().position(|x| x.abs() > LIMIT_ABS_MAX) {
                return Err(CdmpError::InvalidParameter {
                    field: format!("{field}[{i}]"),
                    value: v[i],
                    reason: format!("|bound| must be <= {LIMIT_ABS_MAX:e}"),
                });
            }
        }
        for (dof, (&l, &u)) in lower.iter().zip(&upper).enumerate() {
            if l >= u {
                return Err(CdmpError::InvalidLimits {
                    dof,
                    name: String::new(),
                    lower: l,
                    upper: u,
                });
            }
        }
        Ok(Self { lower, upper })
    }

    /// Number of degrees of freedom.
    pub fn n_dofs(&self) -> usize {
        self.lower.len()
    }

    /// Lower bounds, length `n_dofs`.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Upper bounds, length `n_dofs`.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// Centre `o = (lower + upper) / 2` of DoF `i`.
    pub fn centre(&self, i: usize) -> f64 {
        0.5 * (self.lower[i] + self.upper[i])
    }

    /// Half range `d = (upper - lower) / 2` of DoF `i`.
    pub fn half_range(&self, i: usize) -> f64 {
        0.5 * (self.upper[i] - self.lower[i])
    }

    /// True when `y` lies in the closed interval `[lower, upper]` of DoF `i`.
    pub fn contains(&self, i: usize, y: f64) -> bool {
        y >= self.lower[i] && y <= self.upper[i]
    }

    /// Maps a position strictly inside the limits to `xi` (Eq. 20).
    ///
    /// `field` names the input in the error. Positions on or beyond a limit have no `xi`: they are
    /// rejected unless `policy` pulls them inside by its margin, in which case the adjusted
    /// position is returned too (`Some(adjusted)`), so the caller can report it.
    pub fn to_exogenous(
        &self,
        field: &str,
        i: usize,
        y: f64,
        policy: BoundaryPolicy,
    ) -> Result<(f64, Option<f64>)> {
        if !y.is_finite() {
            return Err(CdmpError::NotFinite {
                field: field.to_string(),
                index: i,
                value: y,
            });
        }
        let (o, d) = (self.centre(i), self.half_range(i));
        let u = (y - o) / d;
        let outside = || CdmpError::OutsideLimits {
            field: field.to_string(),
            dof: i,
            name: String::new(),
            value: y,
            lower: self.lower[i],
            upper: self.upper[i],
        };
        let u_max = XI_MAX.tanh();
        match policy {
            // on or beyond a limit: compared with the limits themselves, not through the
            // rounded u = (y - o) / d (which can be exactly +-1 inside, or inside when one ulp out)
            BoundaryPolicy::Reject => {
                if y <= self.lower[i] || y >= self.upper[i] {
                    return Err(outside());
                }
                Ok((atanh_capped(u), None))
            }
            BoundaryPolicy::PullInside { margin } => {
                // margin is a fraction of the half range; validated by BoundaryPolicy::validate
                let lim = (1.0 - margin).min(u_max);
                if u.abs() > lim || y <= self.lower[i] || y >= self.upper[i] {
                    let u_in = u.signum() * lim;
                    let y_in = (d * u_in + o).clamp(self.lower[i], self.upper[i]);
                    Ok((atanh_capped(u_in), Some(y_in)))
                } else {
                    Ok((atanh_capped(u), None))
                }
            }
        }
    }

    /// Position of DoF `i` for exogenous state `xi` (Eq. 27), clamped into `[lower, upper]`.
    #[inline]
    pub fn position(&self, i: usize, xi: f64) -> f64 {
        let y = self.half_range(i) * tanh_capped(xi) + self.centre(i);
        y.clamp(self.lower[i], self.upper[i])
    }
}

/// `tanh(xi)` with `xi` capped to `[-XI_MAX, XI_MAX]`, as `e / (e + 2)` with `e = expm1(2 xi)`
/// (within 3 ulp of `f64::tanh`, relative accuracy near 0 included).
///
/// `expm1` is the crate's own polynomial (module `simd::math`: Cody-Waite reduction, a degree-12
/// Taylor polynomial by Estrin's scheme, no fused multiply-add), whose AVX2 twin
/// [`tanh_capped_batch`] uses: the same bits on every x86-64 CPU and elsewhere.
#[inline]
pub fn tanh_capped(xi: f64) -> f64 {
    crate::simd::math::tanh_capped(xi, XI_MAX)
}

/// [`tanh_capped`] of every element of `xs` into `out` (equal lengths): four at a time with AVX2
/// when the CPU has it, bit-identical to the scalar function either way.
///
/// # Panics
/// When the lengths differ.
#[inline]
pub fn tanh_capped_batch(xs: &[f64], out: &mut [f64]) {
    assert_eq!(xs.len(), out.len(), "tanh_capped_batch: lengths differ");
    crate::simd::math::tanh_capped_batch(xs, out, XI_MAX);
}

/// `atanh` with the result capped to `[-XI_MAX, XI_MAX]`.
#[inline]
pub fn atanh_capped(u: f64) -> f64 {
    u.clamp(-1.0, 1.0).atanh().clamp(-XI_MAX, XI_MAX)
}

/// Output of the transform for one DoF: position, velocity, acceleration in joint space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointKinematics {
    /// Position [rad], inside the limits.
    pub y: f64,
    /// Velocity [rad/s] (Eq. 28).
    pub dy: f64,
    /// Acceleration [rad/s^2] (Eq. 29).
    pub ddy: f64,
}

/// Maps an exogenous state `(xi, dxi, ddxi)` of a DoF with centre `o` and half range `d` to joint
/// space (Eq. 27-29), clamping the position into `[o - d, o + d]`.
#[inline]
pub fn to_joint(o: f64, d: f64, xi: f64, dxi: f64, ddxi: f64) -> JointKinematics {
    let t = tanh_capped(xi);
    let j = d * (1.0 - t * t);
    let y = (d * t + o).clamp(o - d, o + d);
    JointKinematics {
        y,
        dy: j * dxi,
        ddy: j * ddxi - 2.0 * d * t * (1.0 - t * t) * dxi * dxi,
    }
}

/// Smallest value of the diagonal Jacobian `d (1 - tanh^2 xi)` used when dividing by it, as a
/// fraction of `d`: `1 - tanh^2(XI_MAX)`.
#[inline]
pub fn jacobian_floor(d: f64) -> f64 {
    d * JACOBIAN_FLOOR
}

/// [`jacobian_floor`] over `d`: `1 - tanh^2(15) = 3.7430e-13`; a slightly smaller floor keeps the
/// bound on the safe side.
pub(crate) const JACOBIAN_FLOOR: f64 = 3.7e-13;

/// Maps a joint acceleration `ddq` into exogenous space at `xi` (the diagonal inverse Jacobian),
/// returning a finite value: `ddq / max(d (1 - tanh^2 xi), floor)`, non-finite input gives 0.
#[inline]
pub fn joint_acc_to_exogenous(d: f64, xi: f64, ddq: f64) -> f64 {
    let t = tanh_capped(xi);
    joint_acc_to_exogenous_with_jacobian(d * (1.0 - t * t), d, ddq)
}

/// As [`joint_acc_to_exogenous`] with the Jacobian `j = d (1 - tanh^2 xi)` already computed.
#[inline]
pub fn joint_acc_to_exogenous_with_jacobian(j: f64, d: f64, ddq: f64) -> f64 {
    if ddq == 0.0 {
        // the uncoupled step: `ddq / j` is this zero (j > 0), without the division
        return ddq;
    }
    if !ddq.is_finite() {
        return 0.0;
    }
    let v = ddq / j.max(jacobian_floor(d));
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

/// What to do with a start, goal or demonstration sample on or beyond a limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BoundaryPolicy {
    /// Reject it with [`CdmpError::OutsideLimits`].
    #[default]
    Reject,
    /// Move it to `margin` half-ranges inside the nearest limit (`0 < margin < 1`) and report it.
    PullInside {
        /// Fraction of the half range, in (0, 1).
        margin: f64,
    },
}

impl BoundaryPolicy {
    /// Checks the margin.
    pub fn validate(&self) -> Result<()> {
        if let BoundaryPolicy::PullInside { margin } = *self {
            if !(margin > 0.0 && margin < 1.0) {
                return Err(CdmpError::InvalidParameter {
                    field: "boundary_policy.margin".into(),
                    value: margin,
                    reason: "must be in (0, 1) (a fraction of the half range)".into(),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_batch_gives_the_bits_of_the_scalar_function() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        for n in [1usize, 3, 4, 5, 7, 8, 13] {
            for round in 0..20_000 {
                let xs: Vec<f64> = (0..n)
                    .map(|_| {
                        seed ^= seed << 13;
                        seed ^= seed >> 7;
                        seed ^= seed << 17;
                        let u = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                        match round % 4 {
                            0 => u * 50.0,
                            1 => u * 1e-6,
                            2 => u * 2.0,
                            _ => u * 1e-300,
                        }
                    })
                    .collect();
                let mut out = vec![0.0; n];
                tanh_capped_batch(&xs, &mut out);
                for (x, t) in xs.iter().zip(&out) {
                    assert_eq!(t.to_bits(), tanh_capped(*x).to_bits(), "x = {x:e}");
                }
            }
        }
        let mut o = [0.0; 4];
        tanh_capped_batch(&[f64::INFINITY, f64::NEG_INFINITY, 15.0, -15.0], &mut o);
        assert_eq!(o[0], tanh_capped(15.0));
        assert_eq!(o[1], tanh_capped(-15.0));
        assert!(o.iter().all(|t| t.abs() < 1.0));
    }

    #[test]
    fn tanh_capped_matches_std() {
        for k in -4000..=4000 {
            let x = k as f64 * 0.005;
            let t = tanh_capped(x);
            assert!(
                (t - x.clamp(-XI_MAX, XI_MAX).tanh()).abs() < 4.0 * f64::EPSILON,
                "{x}"
            );
            assert!(t.abs() < 1.0);
        }
        assert!((tanh_capped(1e-12) - 1e-12).abs() < 1e-27);
        // relative accuracy from 1e-300 to the cap, both signs: within 4 ulp of tanh
        for e in -300..=1 {
            for m in [1.0, 1.7, 3.3, 5.9, 9.1] {
                for x in [m * 10f64.powi(e), -m * 10f64.powi(e)] {
                    let r = x.clamp(-XI_MAX, XI_MAX).tanh();
                    let t = tanh_capped(x);
                    assert!(
                        (t - r).abs() <= 4.0 * f64::EPSILON * r.abs(),
                        "{x:e}: {t:e} vs {r:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn round_trip_inside() {
        let lim = Limits::new(vec![-0.3491], vec![1.2217]).unwrap();
        for &y in &[-0.3, 0.0, 0.5, 1.2] {
            let (xi, adj) = lim
                .to_exogenous("goal", 0, y, BoundaryPolicy::Reject)
                .unwrap();
            assert!(adj.is_none());
            assert!((lim.position(0, xi) - y).abs() < 1e-12);
        }
    }

    #[test]
    fn on_limit_rejected_or_pulled() {
        let lim = Limits::new(vec![0.0], vec![2.0]).unwrap();
        let err = lim
            .to_exogenous("goal", 0, 2.0, BoundaryPolicy::Reject)
            .unwrap_err();
        assert!(err.to_string().contains("goal of DoF 0"), "{err}");
        assert!(err.to_string().contains("= 2"), "{err}");
        let (xi, adj) = lim
            .to_exogenous("goal", 0, 3.0, BoundaryPolicy::PullInside { margin: 0.01 })
            .unwrap();
        assert!((adj.unwrap() - 1.99).abs() < 1e-12);
        assert!(xi.is_finite());
    }

    #[test]
    fn saturated_xi_stays_finite_and_inside() {
        let (o, d) = (0.5, 0.5);
        for &xi in &[-1e300, -40.0, -19.5, 0.0, 19.5, 40.0, 1e300] {
            let k = to_joint(o, d, xi, 1e9, 1e12);
            assert!(k.y >= 0.0 && k.y <= 1.0);
            assert!(k.dy.is_finite() && k.ddy.is_finite());
            let a = joint_acc_to_exogenous(d, xi, 1e8);
            assert!(a.is_finite());
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let (o, d) = (0.2, 1.3);
        let xi = |t: f64| 0.7 * (2.0 * t).sin() + 0.3 * t;
        let y = |t: f64| d * xi(t).tanh() + o;
        let t = 0.4;
        let h = 1e-4;
        let dxi = (xi(t + h) - xi(t - h)) / (2.0 * h);
        let ddxi = (xi(t + h) - 2.0 * xi(t) + xi(t - h)) / (h * h);
        let k = to_joint(o, d, xi(t), dxi, ddxi);
        let dy = (y(t + h) - y(t - h)) / (2.0 * h);
        let ddy = (y(t + h) - 2.0 * y(t) + y(t - h)) / (h * h);
        assert!((k.dy - dy).abs() < 1e-7);
        assert!((k.ddy - ddy).abs() < 1e-5);
    }

    #[test]
    fn limits_validation_names_dof() {
        let e = Limits::new(vec![0.0, 1.0], vec![1.0, 1.0]).unwrap_err();
        assert!(e.to_string().contains("DoF 1"), "{e}");
        let e = Limits::new(vec![0.0, f64::NAN], vec![1.0, 1.0]).unwrap_err();
        assert!(e.to_string().contains("limits.lower[1]"), "{e}");
    }
}
