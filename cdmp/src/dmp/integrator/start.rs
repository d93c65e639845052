//! A start in motion: the integrator's initial velocity, so that a plan that preempts a moving
//! robot continues its velocity instead of stepping it to zero.
//!
//! The joint velocity `v0` maps into the DMP's state as `z0 = tau dx0`: `dx0 = v0` for a plain
//! DMP and `dxi0 = v0 / J(xi0)` for a CDMP (`J = d (1 - tanh^2 xi)`, the Jacobian of Eq. 19, with
//! the same floor as the coupling term's inverse). The first reference is then `(y0, v0)` up to
//! rounding, and every later step keeps the guarantees of a start at rest:
//! - positions stay inside the limits whatever the velocity (the tanh transform);
//! - with velocity and acceleration limits ([`crate::feasible`]) the first step's velocity is
//!   within `a_max dt` of `v0` and the joint brakes within `a_max` before the braking band;
//!   a start that cannot stop inside the band but can inside the limits is braked at `a_max`
//!   (counted as limited steps in [`crate::BoundActivity`]); one that cannot stop inside the
//!   limits at all, or moves faster than `v_max`, is refused with the joint, its velocity and
//!   the braking distance it needs.

use super::Integrator;
use crate::bounded::{jacobian_floor, DXI_MAX};
use crate::feasible::braking_distance;
use crate::{check_finite, check_len, CdmpError, Result};

/// Relative slack of the checks (rounding of a velocity measured exactly at its limit).
const SLACK: f64 = 1e-9;

/// Relative slack of the braking check: the states the integrator itself reaches brake at
/// `a_max` to within rounding (`v^2 = 2 a_max room`, [`crate::feasible`]'s viability).
const BRAKING_SLACK: f64 = 1e-7;

impl Integrator {
    /// Sets the joint velocity of the start (length `n_dofs`, finite) before the first step: the
    /// first reference is `(start, start_velocity)` and the motion continues from it (see the
    /// module docs for the guarantees). All zeros leaves the integrator exactly as it was.
    ///
    /// # Errors
    /// [`CdmpError::SizeMismatch`], [`CdmpError::NotFinite`]; [`CdmpError::InvalidParameter`]
    /// naming `start_velocity[i]` when the integrator has already stepped, when `|v_i|` exceeds
    /// the DoF's `v_max` (with kinematic limits), or when the joint cannot stop inside its
    /// position limits with `a_max` (the reason gives the braking distance and the room).
    pub fn set_start_velocity(&mut self, v0: &[f64]) -> Result<()> {
        check_len("start_velocity", v0.len(), self.n)?;
        check_finite("start_velocity", v0)?;
        if self.step_k != 0 || self.t != 0.0 {
            return Err(CdmpError::InvalidParameter {
                field: "start_velocity".into(),
                value: self.t,
                reason: "can only be set before the first step (t = 0)".into(),
            });
        }
        if let (Some(k), Some(l)) = (&self.kin, &self.limits) {
            for (i, &v) in v0.iter().enumerate() {
                let (vm, am) = (k.v_max()[i], k.a_max()[i]);
                if v.abs() > vm * (1.0 + SLACK) {
                    return Err(CdmpError::InvalidParameter {
                        field: format!("start_velocity[{i}]"),
                        value: v,
                        reason: format!("faster than the joint's v_max = {vm} rad/s"),
                    });
                }
                let y = l.centre(i) + l.half_range(i) * crate::bounded::tanh_capped(self.x[i]);
                let (room, side) = if v > 0.0 {
                    (l.upper()[i] - y, "upper")
                } else {
                    (y - l.lower()[i], "lower")
                };
                let need = braking_distance(v, am);
                if v != 0.0 && need > room * (1.0 + BRAKING_SLACK) {
                    return Err(CdmpError::InvalidParameter {
                        field: format!("start_velocity[{i}]"),
                        value: v,
                        reason: format!(
                            "cannot stop inside the limits: braking at a_max = {am} rad/s^2 \
                             needs {need:.6} rad, {room:.6} rad are left to the {side} limit {}",
                            if side == "upper" {
                                l.upper()[i]
                            } else {
                                l.lower()[i]
                            }
                        ),
                    });
                }
            }
        }
        let tau = self.tau;
        for (i, &v) in v0.iter().enumerate() {
            if v == 0.0 {
                continue;
            }
            self.z[i] = match &self.limits {
                Some(l) => {
                    let d = l.half_range(i);
                    let t = crate::bounded::tanh_capped(self.x[i]);
                    let j = (d * (1.0 - t * t)).max(jacobian_floor(d));
                    let z_max = DXI_MAX * tau;
                    (tau * v / j).clamp(-z_max, z_max)
                }
                None => tau * v,
            };
        }
        Ok(())
    }
}
