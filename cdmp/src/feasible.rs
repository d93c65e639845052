//! Velocity and acceleration bounds beside the position bound: a CDMP whose every sample is
//! inside the position limits **and** the robot's velocity and acceleration limits, by
//! construction.
//!
//! # The construction
//!
//! The tanh transform (Eq. 19-20) bounds positions whatever the dynamics do in exogenous space,
//! but nothing bounds `dy = d (1 - tanh^2 xi) dxi` or `ddy`. Velocity and acceleration bounds are
//! enforced in joint space, per DoF, as a filter on each integration step of length `dt`, with
//! the joint-space semi-implicit Euler relation `v' = v + dt a`, `y' = y + dt v'`:
//!
//! 1. *acceleration*: `|a| <= a_max`, i.e. `v' in [v - a_max dt, v + a_max dt]`;
//! 2. *velocity*: `|v'| <= v_max`;
//! 3. *braking* (what the position bound implies under a bounded acceleration): from `(y', v')`
//!    the joint must be able to stop before the limit with deceleration `a_max`. With full
//!    braking the remaining travel is `dt sum_{j>=1} max(0, v' - j a dt) <= v'^2 / (2 a)`, so the
//!    viability condition `I(y, v)`: `v <= sqrt(2 a (u - y))` and `v >= -sqrt(2 a (y - l))`
//!    suffices. Substituting `y' = y + dt v'` into `v'^2 <= 2 a (u - y')` gives the upper bound
//!    `v' <= V(u - y) = -a dt + sqrt(a^2 dt^2 + 2 a (u - y))` (and `v' >= -V(y - l)`). The
//!    admissible velocity shrinks to 0 towards a limit, as it must.
//!
//! **The interval is never empty** while `I(y, v)` holds: for `v >= 0` the braking velocity
//! `v' = max(v - a dt, 0)` satisfies all three (`v - a dt <= S - a dt <= V`, with
//! `S = sqrt(2 a (u - y))`), and the state it reaches satisfies `I` again; `v <= 0` is
//! symmetric. A motion that starts at rest strictly inside the limits therefore stays feasible
//! at every step, for any weights, goal, noise or coupling. In floating point a last fallback
//! (decelerate towards 0 by at most `a_max dt`) keeps bounds 1 and 2 even if rounding empties the
//! interval; the tanh transform keeps the positions inside in any case.
//!
//! The integrator ([`crate::Integrator`]) steps the CDMP as usual for the next velocity `v'`
//! and integrates the joint position with it, `y' = y + dt v'`, mapping the state back to
//! exogenous space; it keeps that step whenever it satisfies all bounds (with bounds that are
//! never hit the trajectory is the plain CDMP's integrated in joint space, which converges to
//! it with `dt`; deep in the tanh's saturation, `|tanh| > 0.999`, the exogenous step is kept).
//! Otherwise it projects the DoF's next velocity onto the admissible interval, integrates the
//! joint position with it and maps the state back. Why joint space: the exogenous step moves
//! the position by `dt v' + dt^2 d tanh(xi) (1 - tanh^2(xi)) dxi^2`, and a controller that
//! interpolates the samples `(y, v)` with a cubic turns that second term into accelerations
//! beyond `a_max` at every sample (measured in preempt.sh: 1.7 x a_max, 170-190 steps above
//! `a_max dt` in 47 s of online mode; none with the joint-space step). The DMP's attractor then continues from the state actually reached: a
//! limited motion is slower and arrives later (planners extend the plan until it has settled and
//! report the time scaling).
//!
//! Guaranteed at every integration step, for every DoF: `|dy| <= v_max`, `|ddy| <= a_max`,
//! `|y_{k+1} - y_k| <= v_max dt` and `|dy_{k+1} - dy_k| <= a_max dt` (up to a relative rounding
//! margin of 1e-9), positions inside the limits, every value finite.

use serde::{Deserialize, Serialize};

use crate::{check_finite, check_len, CdmpError, Result};

/// Relative margin by which the admissible interval is shrunk, against rounding in the mapping
/// back to exogenous space.
const MARGIN: f64 = 1e-9;

/// Per-joint velocity and acceleration limits (slices of length `n_dofs`), and an optional
/// position margin.
///
/// The margin `m` [rad] makes the braking condition aim at `[l + m, u - m]` instead of the
/// limits themselves: a motion that starts inside that band never leaves it (a controller's
/// tracking error then stays inside the real limits). It is capped at a quarter of each range;
/// positions closer to a limit than `m` (a start or goal there) are still allowed, the motion
/// just does not go further towards the limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KinematicLimits {
    v_max: Vec<f64>,
    a_max: Vec<f64>,
    #[serde(default)]
    position_margin: f64,
}

impl KinematicLimits {
    /// Checked constructor: equal lengths, every value finite and `> 0`.
    ///
    /// # Examples
    /// ```
    /// let k = cdmp::KinematicLimits::new(vec![2.0, 3.0], vec![10.0, 20.0]).unwrap();
    /// assert_eq!(k.v_max()[1], 3.0);
    /// assert!(cdmp::KinematicLimits::new(vec![0.0], vec![1.0]).is_err());
    /// ```
    ///
    /// # Errors
    /// [`CdmpError::SizeMismatch`], [`CdmpError::NotFinite`] or [`CdmpError::InvalidParameter`]
    /// naming the field and the joint index.
    pub fn new(v_max: Vec<f64>, a_max: Vec<f64>) -> Result<Self> {
        check_len("kinematic_limits.a_max", a_max.len(), v_max.len())?;
        check_finite("kinematic_limits.v_max", &v_max)?;
        check_finite("kinematic_limits.a_max", &a_max)?;
        for (field, v) in [
            ("kinematic_limits.v_max", &v_max),
            ("kinematic_limits.a_max", &a_max),
        ] {
            if let Some(i) = v.iter().position(|&x| x <= 0.0) {
                return Err(CdmpError::InvalidParameter {
                    field: format!("{field}[{i}]"),
                    value: v[i],
                    reason: "must be > 0".into(),
                });
            }
        }
        Ok(Self {
            v_max,
            a_max,
            position_margin: 0.0,
        })
    }

    /// These limits with a position margin `m >= 0` [rad] (see the type's docs).
    ///
    /// # Errors
    /// [`CdmpError::InvalidParameter`] for a negative or non-finite margin.
    pub fn with_position_margin(mut self, m: f64) -> Result<Self> {
        if !(m.is_finite() && m >= 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: "kinematic_limits.position_margin".into(),
                value: m,
                reason: "must be finite and >= 0".into(),
            });
        }
        self.position_margin = m;
        Ok(self)
    }

    /// The position margin [rad].
    pub fn position_margin(&self) -> f64 {
        self.position_margin
    }

    /// The band `[l + m, u - m]` the braking condition aims at for limits `[l, u]` (the margin
    /// capped at a quarter of the range).
    #[inline]
    pub fn braking_band(&self, l: f64, u: f64) -> (f64, f64) {
        let m = self.position_margin.min(0.25 * (u - l));
        (l + m, u - m)
    }

    /// Number of degrees of freedom.
    pub fn n_dofs(&self) -> usize {
        self.v_max.len()
    }

    /// Velocity limits [rad/s], length `n_dofs`.
    pub fn v_max(&self) -> &[f64] {
        &self.v_max
    }

    /// Acceleration limits [rad/s^2], length `n_dofs`.
    pub fn a_max(&self) -> &[f64] {
        &self.a_max
    }
}

/// Distance [rad] a joint moving at `v` travels while braking at `a > 0` in semi-implicit steps
/// (at most `v^2 / (2 a)`, whatever the step).
#[inline]
pub fn braking_distance(v: f64, a: f64) -> f64 {
    v * v / (2.0 * a)
}

/// The largest velocity with which a joint can still stop within `room >= 0` [rad] after one
/// semi-implicit step of `dt` under deceleration `a`: `-a dt + sqrt(a^2 dt^2 + 2 a room)`.
#[inline]
pub fn braking_velocity(room: f64, a: f64, dt: f64) -> f64 {
    let ad = a * dt;
    (-ad + (ad * ad + 2.0 * a * room.max(0.0)).sqrt()).max(0.0)
}

/// The admissible next velocity `[lo, hi]` of a DoF at position `y` in `[l, u]` moving at `v`,
/// for one step of `dt` under the limits `v_max`, `a_max` (see the module docs). `lo <= hi`
/// whenever the state is viable; callers fall back to braking otherwise.
#[inline]
pub fn admissible_velocity(
    y: f64,
    v: f64,
    (l, u): (f64, f64),
    v_max: f64,
    a_max: f64,
    dt: f64,
) -> (f64, f64) {
    let shrink = 1.0 - MARGIN;
    let up = braking_velocity(u - y, a_max, dt) * shrink;
    let down = braking_velocity(y - l, a_max, dt) * shrink;
    let dv = a_max * dt * shrink;
    let vm = v_max * shrink;
    let lo = (v - dv).max(-down).max(-vm);
    let hi = (v + dv).min(up).min(vm);
    (lo, hi)
}

/// Whether the step from `(y, v)` to `(y1, v1)` with reported acceleration `a` satisfies the
/// bounds and leaves a viable state (the test the integrator applies before keeping a step).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn step_is_feasible(
    (y, v, a): (f64, f64, f64),
    (y1, v1): (f64, f64),
    (l, u): (f64, f64),
    v_max: f64,
    a_max: f64,
    dt: f64,
) -> bool {
    let slack = 1.0 - MARGIN;
    a.abs() <= a_max * slack
        && v1.abs() <= v_max * slack
        && (v1 - v).abs() <= a_max * dt * slack
        && (y1 - y).abs() <= v_max * dt * slack
        && (v1 <= 0.0 || v1 * v1 <= 2.0 * a_max * (u - y1) * slack)
        && (v1 >= 0.0 || v1 * v1 <= 2.0 * a_max * (y1 - l) * slack)
}

/// A stop: from `(q0, v0)` every DoF decelerates at `a[i] > 0` until it rests, sampled every
/// `dt` in semi-implicit steps (`v' = v - sign(v) min(|v|, a dt)`, `q' = q + dt v'`), so that
/// every velocity change is within `a dt` and the last sample is at rest. The first sample is
/// `(q0, v0)`; each DoF travels at most `v0^2 / (2 a)` (the braking distance of
/// [`braking_distance`]). Reported accelerations are the steps' `(v' - v) / dt` (0 at the end).
pub fn braking_trajectory(q0: &[f64], v0: &[f64], a: &[f64], dt: f64) -> crate::Trajectory {
    let n = q0.len();
    let (mut q, mut v) = (q0.to_vec(), v0.to_vec());
    let mut tr = crate::Trajectory {
        n_dofs: n,
        ..Default::default()
    };
    let steps = (0..n)
        .map(|i| (v[i].abs() / (a[i] * dt)).ceil())
        .fold(0.0f64, f64::max)
        .min(1e6) as usize;
    for k in 0..=steps {
        tr.times.push(k as f64 * dt);
        tr.positions.extend_from_slice(&q);
        tr.velocities.extend_from_slice(&v);
        if k == steps {
            tr.accelerations.extend(std::iter::repeat_n(0.0, n));
            break;
        }
        for i in 0..n {
            let dv = v[i].abs().min(a[i] * dt);
            let v1 = if k + 1 == steps {
                0.0
            } else {
                v[i] - v[i].signum() * dv
            };
            tr.accelerations.push((v1 - v[i]) / dt);
            v[i] = v1;
            q[i] += dt * v1;
        }
    }
    tr
}

/// How the kinematic limits shaped a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BoundActivity {
    /// Integration steps in which at least one DoF was limited.
    pub limited_steps: u64,
    /// Integration steps in all.
    pub steps: u64,
}

impl BoundActivity {
    /// True when a bound changed at least one step.
    pub fn active(&self) -> bool {
        self.limited_steps > 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn braking_velocity_stops_before_the_room() {
        for &(room, a, dt) in &[(0.1, 5.0, 1e-3), (1.0, 40.0, 1e-2), (0.0, 1.0, 1e-3)] {
            let v = braking_velocity(room, a, dt);
            // one step at v, then full braking: the travel stays within the room
            let (mut y, mut w) = (v * dt, v);
            while w > 0.0 {
                w = (w - a * dt).max(0.0);
                y += w * dt;
            }
            assert!(y <= room + 1e-12, "room {room}: travelled {y}");
        }
    }

    #[test]
    fn the_interval_is_never_empty_for_viable_states() {
        let (l, u, vm, am) = (-1.0, 1.0, 2.0, 10.0);
        for i in 0..=200 {
            let y = l + (u - l) * i as f64 / 200.0;
            let vmax_here = (2.0 * am * (u - y)).sqrt().min(vm);
            let vmin_here = (-(2.0 * am * (y - l)).sqrt()).max(-vm);
            for k in 0..=20 {
                let v = vmin_here + (vmax_here - vmin_here) * k as f64 / 20.0;
                for dt in [1e-4, 1e-3, 1e-2, 0.1] {
                    let (lo, hi) = admissible_velocity(y, v, (l, u), vm, am, dt);
                    assert!(lo <= hi + 1e-12, "y {y} v {v} dt {dt}: [{lo}, {hi}]");
                }
            }
        }
    }

    #[test]
    fn a_braking_trajectory_stops_within_a_max_and_its_distance() {
        let (q0, v0, a, dt) = ([0.1, -0.2, 0.3], [1.3, -0.7, 0.0], [10.0, 4.0, 5.0], 0.01);
        let tr = braking_trajectory(&q0, &v0, &a, dt);
        let n = 3;
        let rows = tr.times.len();
        assert_eq!(&tr.positions[..n], &q0);
        assert_eq!(&tr.velocities[..n], &v0);
        assert!(tr.velocities[(rows - 1) * n..].iter().all(|v| *v == 0.0));
        for k in 1..rows {
            for i in 0..n {
                let dv = tr.velocities[k * n + i] - tr.velocities[(k - 1) * n + i];
                assert!(
                    dv.abs() <= a[i] * dt * (1.0 + 1e-12),
                    "row {k} dof {i}: {dv}"
                );
                // never reverses
                assert!(tr.velocities[k * n + i] * v0[i] >= 0.0);
            }
        }
        for i in 0..n {
            let travel = (tr.positions[(rows - 1) * n + i] - q0[i]).abs();
            assert!(
                travel <= braking_distance(v0[i], a[i]) + 1e-12,
                "dof {i}: {travel}"
            );
        }
        // the slowest to stop: 0.7 rad/s at 4 rad/s^2, 18 steps of 10 ms
        assert_eq!(rows, 19);
    }

    #[test]
    fn limits_are_checked() {
        assert!(KinematicLimits::new(vec![1.0], vec![1.0, 2.0]).is_err());
        let e = KinematicLimits::new(vec![1.0, -2.0], vec![1.0, 2.0]).unwrap_err();
        assert!(e.to_string().contains("kinematic_limits.v_max[1]"), "{e}");
        assert!(KinematicLimits::new(vec![f64::NAN], vec![1.0]).is_err());
    }
}
