//! Cartesian goals: a joint goal that puts a point of a link on a target, inside the limits.
//!
//! Solved in exogenous coordinates (Eq. 3): `q = o + d tanh(xi)`, so every iterate is strictly
//! inside the limits. With the residual `e = x* - p(q(xi))` and
//! `J_xi = J_q diag(d (1 - tanh^2 xi))`, each step is damped least squares plus a posture
//! term toward home in the null space:
//! `dxi = J_xi^+ e + (I - J_xi^+ J_xi) k (xi_home - xi)`, the step clipped to `max_step`,
//! `|xi|` capped at `xi_max`. If the first start fails, deterministic restarts spread around
//! home are tried.

use nalgebra::{DMatrix, Matrix3xX, MatrixXx3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::chain::{Chain, LinkId};
use super::linalg::{damped_pinv_3xn, null_space_projector, Damping};
use crate::bounded::{BoundaryPolicy, Limits};
use crate::error::{check_finite, check_len, CdmpError, Result};

/// Settings of [`solve_position`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IkOptions {
    /// Accepted residual [m].
    pub tolerance: f64,
    /// Iterations per start.
    pub max_iterations: usize,
    /// Number of starts (home first, then deterministic perturbations of it).
    pub max_starts: usize,
    /// Damping of the pseudoinverse of `J_xi`.
    pub damping: Damping,
    /// Gain of the posture term toward home (per iteration, in exogenous units).
    pub posture_gain: f64,
    /// Largest step `|dxi|` per iteration.
    pub max_step: f64,
    /// Cap on `|xi|`: the solution stays `1 - tanh(xi_max)` half ranges away from the limits.
    pub xi_max: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            max_iterations: 300,
            max_starts: 8,
            damping: Damping {
                threshold: 0.01,
                lambda: 0.01,
            },
            posture_gain: 0.05,
            max_step: 0.3,
            xi_max: 4.0,
        }
    }
}

/// A joint goal found by [`solve_position`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IkSolution {
    /// Joint positions [rad], length `n_dofs`, strictly inside the limits.
    pub q: Vec<f64>,
    /// The point's position at `q` [m].
    pub position: [f64; 3],
    /// `|target - position|` [m].
    pub residual_m: f64,
    /// Iterations used (all starts).
    pub iterations: usize,
}

/// Finds `q` strictly inside `limits` with the point `local` [m] of link `link` at `target`
/// [m, world], preferring postures near `home` (length `n_dofs`, strictly inside the limits).
///
/// # Errors
/// [`CdmpError::NotFinite`] / [`CdmpError::SizeMismatch`] for bad input,
/// [`CdmpError::OutsideLimits`] for a home outside the limits, [`CdmpError::Unreachable`] when
/// no start reaches `tolerance` (the error carries the best residual).
pub fn solve_position(
    chain: &Chain,
    limits: &Limits,
    link: LinkId,
    local: &Point3<f64>,
    target: &Point3<f64>,
    home: &[f64],
    opts: &IkOptions,
) -> Result<IkSolution> {
    let n = chain.n_dofs();
    check_len("limits", limits.n_dofs(), n)?;
    check_len("home", home.len(), n)?;
    check_finite("target", target.coords.as_slice())?;
    check_finite("local", local.coords.as_slice())?;
    check_finite("home", home)?;
    opts.damping.validate()?;
    for (field, value) in [
        ("ik.tolerance", opts.tolerance),
        ("ik.max_step", opts.max_step),
        ("ik.xi_max", opts.xi_max),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: field.into(),
                value,
                reason: "must be finite and > 0".into(),
            });
        }
    }
    let mut xi_home = vec![0.0; n];
    for i in 0..n {
        xi_home[i] = limits
            .to_exogenous("home", i, home[i], BoundaryPolicy::Reject)?
            .0;
        xi_home[i] = xi_home[i].clamp(-opts.xi_max, opts.xi_max);
    }
    let mut frames = chain.frames();
    let mut jq = Matrix3xX::zeros(n);
    let mut jx = Matrix3xX::zeros(n);
    let mut jx_pinv = MatrixXx3::zeros(n);
    let mut proj = DMatrix::zeros(n, n);
    let mut q = vec![0.0; n];
    let mut best: Option<IkSolution> = None;
    let mut iterations = 0;
    for start in 0..opts.max_starts.max(1) {
        // deterministic starts: home, then home pushed by +-0.5 on alternating joints
        let mut xi: Vec<f64> = xi_home
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                if start == 0 {
                    x
                } else {
                    let sign = if (i + start) % 2 == 0 { 1.0 } else { -1.0 };
                    let scale = 0.3 * start.div_ceil(2) as f64;
                    (x + sign * scale).clamp(-opts.xi_max, opts.xi_max)
                }
            })
            .collect();
        for _ in 0..opts.max_iterations {
            iterations += 1;
            for i in 0..n {
                q[i] = limits.position(i, xi[i]);
            }
            chain.update(&q, &mut frames)?;
            let p = chain.point_position(&frames, link, local);
            let e: Vector3<f64> = target - p;
            let err = e.norm();
            if best.as_ref().is_none_or(|b| err < b.residual_m) {
                best = Some(IkSolution {
                    q: q.clone(),
                    position: [p.x, p.y, p.z],
                    residual_m: err,
                    iterations,
                });
            }
            if err <= opts.tolerance {
                break;
            }
            chain.point_jacobian(&frames, link, local, &mut jq);
            for (i, x) in xi.iter().enumerate() {
                let t = x.tanh();
                let scale = limits.half_range(i) * (1.0 - t * t);
                jx.set_column(i, &(jq.column(i) * scale));
            }
            damped_pinv_3xn(&jx, &opts.damping, &mut jx_pinv);
            null_space_projector(&jx, &jx_pinv, &mut proj);
            let mut dxi = &jx_pinv * e;
            let post: nalgebra::DVector<f64> = nalgebra::DVector::from_iterator(
                n,
                xi.iter()
                    .zip(&xi_home)
                    .map(|(x, h)| opts.posture_gain * (h - x)),
            );
            dxi += &proj * post;
            let norm = dxi.norm();
            if norm > opts.max_step {
                dxi *= opts.max_step / norm;
            }
            for (x, d) in xi.iter_mut().zip(dxi.iter()) {
                *x = (*x + d).clamp(-opts.xi_max, opts.xi_max);
            }
        }
        if best
            .as_ref()
            .is_some_and(|b| b.residual_m <= opts.tolerance)
        {
            break;
        }
    }
    match best {
        Some(mut b) if b.residual_m <= opts.tolerance => {
            b.iterations = iterations;
            Ok(b)
        }
        Some(b) => Err(CdmpError::Unreachable {
            target: [target.x, target.y, target.z],
            residual_m: b.residual_m,
        }),
        None => Err(CdmpError::Unreachable {
            target: [target.x, target.y, target.z],
            residual_m: f64::INFINITY,
        }),
    }
}
