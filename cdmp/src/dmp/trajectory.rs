//! A sampled joint-space trajectory: what rollouts and planners return.

use serde::{Deserialize, Serialize};

use crate::bounded::Limits;

/// A sampled joint-space trajectory. `positions`, `velocities`, `accelerations` are row-major
/// `n_samples x n_dofs` (sample `k` at `times[k]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Trajectory {
    /// Number of degrees of freedom.
    pub n_dofs: usize,
    /// Sample times [s], starting at 0.
    pub times: Vec<f64>,
    /// Positions [rad].
    pub positions: Vec<f64>,
    /// Velocities [rad/s].
    pub velocities: Vec<f64>,
    /// Accelerations [rad/s^2].
    pub accelerations: Vec<f64>,
    /// How the kinematic limits (velocity, acceleration) shaped it; zero when none were set or
    /// none acted.
    #[serde(default)]
    pub bound_activity: crate::feasible::BoundActivity,
}

impl Trajectory {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Positions of sample `k` (length `n_dofs`).
    pub fn position(&self, k: usize) -> &[f64] {
        &self.positions[k * self.n_dofs..(k + 1) * self.n_dofs]
    }

    /// The position of DoF `i` over time.
    pub fn dof_positions(&self, i: usize) -> Vec<f64> {
        self.positions
            .iter()
            .skip(i)
            .step_by(self.n_dofs)
            .copied()
            .collect()
    }

    /// Largest and smallest position of DoF `i`.
    pub fn dof_range(&self, i: usize) -> (f64, f64) {
        self.dof_positions(i)
            .into_iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    }

    /// Number of samples at which some DoF lies outside `limits` (closed interval).
    pub fn limit_violations(&self, limits: &Limits) -> usize {
        (0..self.len())
            .filter(|&k| {
                self.position(k)
                    .iter()
                    .enumerate()
                    .any(|(i, &y)| !limits.contains(i, y))
            })
            .count()
    }

    /// Number of samples with a velocity or acceleration beyond `k` (a relative slack of 1e-8
    /// for rounding).
    pub fn kinematic_violations(&self, k: &crate::feasible::KinematicLimits) -> usize {
        let n = self.n_dofs;
        (0..self.len())
            .filter(|&s| {
                (0..n.min(k.n_dofs())).any(|i| {
                    self.velocities[s * n + i].abs() > k.v_max()[i] * (1.0 + 1e-8)
                        || self.accelerations[s * n + i].abs() > k.a_max()[i] * (1.0 + 1e-8)
                })
            })
            .count()
    }

    /// True when every position, velocity and acceleration is finite.
    pub fn is_finite(&self) -> bool {
        self.positions
            .iter()
            .chain(&self.velocities)
            .chain(&self.accelerations)
            .all(|v| v.is_finite())
    }

    /// Positions of DoF `i` linearly interpolated at time `t` (clamped to the time range).
    pub fn interpolate(&self, i: usize, t: f64) -> f64 {
        let n = self.len();
        if n == 0 {
            return f64::NAN;
        }
        if t <= self.times[0] {
            return self.positions[i];
        }
        if t >= self.times[n - 1] {
            return self.positions[(n - 1) * self.n_dofs + i];
        }
        let k = self.times.partition_point(|&x| x <= t).max(1) - 1;
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let a = (t - t0) / (t1 - t0);
        let p0 = self.positions[k * self.n_dofs + i];
        let p1 = self.positions[(k + 1) * self.n_dofs + i];
        p0 + a * (p1 - p0)
    }
}
