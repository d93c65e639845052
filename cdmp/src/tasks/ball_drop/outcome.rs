//! Scoring a rollout: the limit checks, the cost of Eq. 40-41 from a simulator's report, and the
//! kinematic stand-in for the simulator (where the held ball ends).

use nalgebra::Vector3;

use super::BallDropTask;
use crate::dmp::Trajectory;
use crate::error::{CdmpError, Result};
use crate::pi2::{ball_drop_cost_resampled, RolloutCost};

impl BallDropTask {
    /// Samples (of `tr`) outside the task's limits; 0 for every CDMP rollout.
    pub fn limit_violations(&self, tr: &Trajectory) -> usize {
        tr.limit_violations(&self.limits)
    }

    /// The largest excess [rad] of any sample of `positions` (row-major, one row per sample, the
    /// task's joints) beyond the task's limits; 0 inside.
    pub fn max_excess(&self, positions: &[f64]) -> f64 {
        let n = self.limits.n_dofs();
        positions
            .chunks(n)
            .flat_map(|row| {
                row.iter().enumerate().map(|(i, &q)| {
                    (self.limits.lower()[i] - q)
                        .max(q - self.limits.upper()[i])
                        .max(0.0)
                })
            })
            .fold(0.0, f64::max)
    }

    /// Samples of `positions` (row-major, the task's joints) with a joint outside the task's
    /// limits.
    pub fn samples_outside(&self, positions: &[f64]) -> usize {
        let n = self.limits.n_dofs();
        positions
            .chunks(n)
            .filter(|row| {
                row.iter()
                    .enumerate()
                    .any(|(i, &q)| !self.limits.contains(i, q))
            })
            .count()
    }

    /// Samples of `tr` beyond the task's velocity and acceleration limits (0 without any).
    pub fn kinematic_violations(&self, tr: &Trajectory) -> usize {
        self.primitive
            .kinematic_limits()
            .map_or(0, |k| tr.kinematic_violations(k))
    }

    /// The cost of Eq. 40-41 from a simulator's report: squared torque and acceleration norms at
    /// `sample_dt`, the final end-effector position, the outcome.
    #[allow(clippy::too_many_arguments)]
    pub fn cost_from_reply(
        &self,
        sample_dt: f64,
        torque_sq: &[f64],
        qdd_sq: &[f64],
        theta_norm_sq: f64,
        x_final: [f64; 3],
        success: bool,
    ) -> RolloutCost {
        ball_drop_cost_resampled(
            &self.settings.weights,
            sample_dt,
            torque_sq,
            qdd_sq,
            theta_norm_sq,
            self.n_samples(),
            self.settings.dt,
            x_final,
            success,
        )
    }

    /// End-effector position [m] at posture `q` (FK).
    ///
    /// # Errors
    /// `q` of the wrong length.
    pub fn end_effector(&self, q: &[f64]) -> Result<[f64; 3]> {
        let frames = self.chain.forward(q)?;
        let ee = self.chain.link(&self.end_effector)?;
        Ok(self.chain.link_pose(&frames, ee).translation.vector.into())
    }

    /// Kinematic stand-in for the simulator: `(x_final, success)` where success means the held
    /// ball (end effector + `ball.offset`) ends horizontally within `cup.radius - ball.radius` of
    /// the cup's axis and above the cup's floor.
    ///
    /// # Errors
    /// An empty trajectory.
    pub fn model_outcome(&self, tr: &Trajectory) -> Result<([f64; 3], bool)> {
        if tr.is_empty() {
            return Err(CdmpError::SizeMismatch {
                field: "trajectory".into(),
                actual: 0,
                expected: 1,
            });
        }
        let x = self.end_effector(tr.position(tr.len() - 1))?;
        let ball = Vector3::from(x) + Vector3::from(self.ball.offset);
        let c = Vector3::from(self.cup.position);
        let horizontal = ((ball.x - c.x).powi(2) + (ball.y - c.y).powi(2)).sqrt();
        // released above the floor (the held ball may already be below the rim)
        let above = ball.z - self.ball.radius > c.z;
        Ok((x, above && horizontal < self.cup.radius - self.ball.radius))
    }

    /// Horizontal distance [m] of the end effector at `q` from the real cup's axis.
    ///
    /// # Errors
    /// `q` of the wrong length.
    pub fn miss_distance(&self, q: &[f64]) -> Result<f64> {
        let x = self.end_effector(q)?;
        let ball = Vector3::from(x) + Vector3::from(self.ball.offset);
        Ok(
            ((ball.x - self.cup.position[0]).powi(2) + (ball.y - self.cup.position[1]).powi(2))
                .sqrt(),
        )
    }
}
