//! The samples a controller interpolates. An integrated motion (the CDMP planners, the online
//! integrator, a braking ramp) advances in semi-implicit Euler steps, `y_{k+1} = y_k + dt v_{k+1}`:
//! its positions run half a step ahead of its velocities. A controller that interpolates the
//! points (joint_trajectory_controller: a cubic through positions and velocities, a quintic
//! with accelerations too) has to reconcile the two, and on the 10 ms grid of a plan that costs
//! up to `dt^2 a / 2 = 1.25 mrad` per interval at 25 rad/s^2: its interpolated reference then
//! accelerates at several times `a_max` (measured by `launch_scripts/preempt.sh`: 3.7-3.9x).
//!
//! So the published positions are those of the motion with the same velocities and a constant
//! acceleration over each interval: `p_k = y_k - (t_{k+1} - t_k) v_k / 2` (then
//! `p_{k+1} - p_k = dt (v_k + v_{k+1}) / 2` exactly), the accelerations that interval's
//! `(v_{k+1} - v_k) / dt`. A cubic through `(p_k, v_k)` is then exactly that motion, with
//! `|a| <= a_max` and no velocity step anywhere. The shift is at most `dt v_max / 2` (zero at
//! rest), and the positions are kept inside the active limits. A motion that starts from a
//! published point `(q, v)` starts its integrator at `q + dt v / 2` ([`integrator_start`]), so
//! that its first published point is `q` again.

use cdmp::{Limits, Trajectory};

/// Rewrites the samples of an integrated motion as described in the module docs. The last
/// point keeps its velocity; its acceleration is 0 when it is at rest, else the integrator's.
pub(super) fn as_controller_samples(tr: &mut Trajectory, limits: &Limits) {
    let n = tr.n_dofs;
    let rows = tr.times.len();
    if n == 0 || rows < 2 {
        return;
    }
    for k in 0..rows {
        let h = if k + 1 < rows {
            tr.times[k + 1] - tr.times[k]
        } else {
            tr.times[k] - tr.times[k - 1]
        };
        for i in 0..n {
            let v = tr.velocities[k * n + i];
            let p = tr.positions[k * n + i] - 0.5 * h * v;
            tr.positions[k * n + i] = p.clamp(limits.lower()[i], limits.upper()[i]);
            if k + 1 < rows {
                tr.accelerations[k * n + i] = (tr.velocities[(k + 1) * n + i] - v) / h;
            } else if v == 0.0 {
                tr.accelerations[k * n + i] = 0.0;
            }
        }
    }
}

/// Where an integrated motion that continues the published point `(q, v)` starts, for a grid
/// step `dt`: `q + dt v / 2` (its first published point is then `q`).
pub(super) fn integrator_start(q: &[f64], v: &[f64], dt: f64) -> Vec<f64> {
    q.iter().zip(v).map(|(q, v)| q + 0.5 * dt * v).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cubic_through_the_samples_is_the_constant_acceleration_motion() {
        // semi-implicit Euler at 25 rad/s^2 then -25 (a reversal), 10 ms
        let (dt, a) = (0.01, 25.0);
        let (mut y, mut v) = (0.0, 0.0);
        let mut tr = Trajectory {
            n_dofs: 1,
            ..Default::default()
        };
        for k in 0..40 {
            tr.times.push(k as f64 * dt);
            tr.positions.push(y);
            tr.velocities.push(v);
            tr.accelerations.push(0.0);
            let acc = if k < 20 { a } else { -a };
            v += dt * acc;
            y += dt * v;
        }
        let lim = Limits::new(vec![-10.0], vec![10.0]).unwrap();
        let raw = tr.clone();
        as_controller_samples(&mut tr, &lim);
        for k in 0..39 {
            let (p0, p1) = (tr.positions[k], tr.positions[k + 1]);
            let (v0, v1) = (tr.velocities[k], tr.velocities[k + 1]);
            // the cubic Hermite's acceleration at both ends of the interval
            let h = dt;
            let a0 = (6.0 * (p1 - p0) - h * (4.0 * v0 + 2.0 * v1)) / (h * h);
            let a1 = (-6.0 * (p1 - p0) + h * (2.0 * v0 + 4.0 * v1)) / (h * h);
            assert!(
                a0.abs() <= a * (1.0 + 1e-6) && a1.abs() <= a * (1.0 + 1e-6),
                "{k}: {a0} {a1}"
            );
            // the raw semi-implicit samples would ask for three times as much
            let (r0, r1) = (raw.positions[k], raw.positions[k + 1]);
            let ra = (6.0 * (r1 - r0) - h * (4.0 * v0 + 2.0 * v1)) / (h * h);
            assert!(k == 0 || ra.abs() > 1.9 * a, "{k}: {ra}");
        }
        let start = integrator_start(&[tr.positions[10]], &[tr.velocities[10]], dt);
        assert!((start[0] - raw.positions[10]).abs() < 1e-15);
    }
}
