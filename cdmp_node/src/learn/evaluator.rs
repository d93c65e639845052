//! The [`RolloutEvaluator`] of the ball-drop task over sim bridges: every exploratory
//! trajectory is checked against the CDMP limits before it is sent, sent as a compact
//! `trajectory_msgs/JointTrajectory` (the policy's 100 Hz samples with positions, velocities and
//! accelerations), and the bridge's reply becomes the cost of Eq. 40-41.

use std::sync::Arc;
use std::time::Duration;

use anyhow::{anyhow, bail, Result};
use cdmp::learning::{RolloutRecord, SessionEvaluator};
use cdmp::pi2::{Rollout, RolloutCost, RolloutEvaluator};
use cdmp::tasks::ball_drop::{BallDropTask, PolicyKind};
use cdmp::{CdmpError, Trajectory};

use super::transport::{dispatch, Attempt, Transport};
use crate::ros::convert::joint_trajectory;
use crate::ros::msgs::{ExecuteRolloutRequest, ExecuteRolloutResponse, JointTrajectory};

/// The policy's trajectory as a JointTrajectory (every sample; the last point at rest).
pub fn to_joint_trajectory(names: &[String], tr: &Trajectory) -> JointTrajectory {
    joint_trajectory(
        names,
        &tr.times,
        &tr.positions,
        &tr.velocities,
        &tr.accelerations,
    )
}

/// The cost of one reply. Checks the reply's arrays (lengths, at least one sample, the path).
///
/// # Errors
/// A reply that is inconsistent (names the field and its length).
pub fn reply_to_cost(
    task: &BallDropTask,
    resp: &ExecuteRolloutResponse,
    theta_norm_sq: f64,
) -> Result<RolloutCost> {
    if !resp.success {
        bail!("the bridge rejected the rollout: {}", resp.message);
    }
    let n = resp.torque_sq.len();
    if n == 0 || resp.qdd_sq.len() != n {
        bail!(
            "ExecuteRollout reply: torque_sq has {n} samples and qdd_sq {}: expected the same number > 0",
            resp.qdd_sq.len()
        );
    }
    if !(resp.dt.is_finite() && resp.dt > 0.0) {
        bail!(
            "ExecuteRollout reply: dt = {} must be finite and > 0",
            resp.dt
        );
    }
    let last = resp
        .ee_path
        .last()
        .ok_or_else(|| anyhow!("ExecuteRollout reply: ee_path is empty"))?;
    let x_final = [last.x, last.y, last.z];
    if !x_final.iter().all(|v| v.is_finite()) {
        bail!("ExecuteRollout reply: ee_path[last] = {x_final:?} is not finite");
    }
    Ok(task.cost_from_reply(
        resp.dt,
        &resp.torque_sq,
        &resp.qdd_sq,
        theta_norm_sq,
        x_final,
        resp.task_success,
    ))
}

/// Sends rollouts to the bridges of `transport`.
pub struct BridgeEvaluator<T: Transport> {
    transport: T,
    task: Arc<BallDropTask>,
    /// Which bridges are still used.
    pub alive: Vec<bool>,
    /// Per-request timeout.
    pub timeout: Duration,
    /// Every executed rollout, in order.
    pub records: Vec<RolloutRecord>,
    /// Every attempt (bridge, failure).
    pub attempts: Vec<Attempt>,
    /// The full error of the last failed batch (the PI² core only carries its own error type).
    pub error: Option<anyhow::Error>,
    scene: String,
}

impl<T: Transport> BridgeEvaluator<T> {
    /// An evaluator over the bridges of `transport` that answered (`alive`).
    pub fn new(transport: T, alive: Vec<bool>, task: Arc<BallDropTask>, timeout: Duration) -> Self {
        Self {
            transport,
            task,
            alive,
            timeout,
            records: Vec::new(),
            attempts: Vec::new(),
            error: None,
            scene: "ball_drop".into(),
        }
    }

    fn request(&self, tr: &Trajectory) -> ExecuteRolloutRequest {
        ExecuteRolloutRequest {
            scene: self.scene.clone(),
            trajectory: to_joint_trajectory(&self.task.joint_names, tr),
            settle_time: self.task.settings.settle_time,
            sample_stride: self.task.settings.sample_stride,
            release_ball: true,
        }
    }

    /// The reply's measured positions, row-major in the task's joint order (empty when the reply
    /// has none).
    fn measured_in_task_order(&self, resp: &ExecuteRolloutResponse) -> Result<Vec<f64>> {
        let m = resp.joint_names.len();
        if m == 0 || resp.positions.is_empty() {
            return Ok(Vec::new());
        }
        if resp.positions.len() % m != 0 {
            bail!(
                "ExecuteRollout reply: positions has {} values, not a multiple of its {m} joint_names",
                resp.positions.len()
            );
        }
        let idx = self
            .task
            .joint_names
            .iter()
            .map(|n| {
                resp.joint_names.iter().position(|j| j == n).ok_or_else(|| {
                    anyhow!(
                        "ExecuteRollout reply: joint_names {:?} lacks '{n}'",
                        resp.joint_names
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(resp
            .positions
            .chunks(m)
            .flat_map(|row| idx.iter().map(move |&i| row[i]))
            .collect())
    }

    fn evaluate_batch(&mut self, rollouts: &[Rollout]) -> Result<Vec<RolloutCost>> {
        let mut reqs = Vec::with_capacity(rollouts.len());
        // the plain-DMP control is sent as it is (the simulator's hard stops hold the joints)
        let control = self.task.settings.policy == PolicyKind::Dmp;
        for (k, r) in rollouts.iter().enumerate() {
            let v = self.task.limit_violations(&r.trajectory);
            let kv = self.task.kinematic_violations(&r.trajectory);
            if !r.trajectory.is_finite() || (!control && (v > 0 || kv > 0)) {
                bail!(
                    "rollout {} has {v} samples outside the CDMP limits and {kv} beyond the velocity or \
                     acceleration limits (or is not finite): not sent",
                    k + 1
                );
            }
            reqs.push(self.request(&r.trajectory));
        }
        let replies = crate::ros::block_on(dispatch(
            &self.transport,
            &mut self.alive,
            &reqs,
            self.timeout,
            &mut self.attempts,
        ))?;
        let mut costs = Vec::with_capacity(replies.len());
        for (r, resp) in rollouts.iter().zip(&replies) {
            let c = reply_to_cost(&self.task, resp, r.theta_norm_sq)?;
            let b = &resp.ball_final;
            let x = resp
                .ee_path
                .last()
                .map(|p| [p.x, p.y, p.z])
                .unwrap_or([f64::NAN; 3]);
            let measured = self.measured_in_task_order(resp)?;
            self.records.push(RolloutRecord {
                exploratory: r.exploratory,
                cost: c.total(),
                success: c.success,
                sent_limit_violations: self.task.samples_outside(&r.trajectory.positions),
                bridge_limit_violations: resp.limit_violations,
                sent_max_excess_rad: self.task.max_excess(&r.trajectory.positions),
                measured_limit_violations: self.task.samples_outside(&measured),
                measured_max_excess_rad: self.task.max_excess(&measured),
                positions: r.trajectory.positions.clone(),
                x_final: x,
                ball_final: [b.x, b.y, b.z],
                wall_time: resp.wall_time,
            });
            costs.push(c);
        }
        Ok(costs)
    }
}

impl<T: Transport> SessionEvaluator for BridgeEvaluator<T> {
    fn records(&self) -> &[RolloutRecord] {
        &self.records
    }

    fn set_records(&mut self, records: Vec<RolloutRecord>) {
        self.records = records;
    }

    fn pop_record(&mut self) -> Option<RolloutRecord> {
        self.records.pop()
    }
}

impl<T: Transport> RolloutEvaluator for BridgeEvaluator<T> {
    fn evaluate(&mut self, rollouts: &[Rollout]) -> cdmp::Result<Vec<RolloutCost>> {
        self.evaluate_batch(rollouts).map_err(|e| {
            let msg = format!("{e:#}");
            self.error = Some(e);
            CdmpError::Evaluation {
                evaluator: "sim bridges".into(),
                reason: msg,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::Point;

    #[test]
    fn trajectory_message_is_compact_and_at_rest_at_the_end() {
        let names = vec!["a".to_string(), "b".to_string()];
        let tr = Trajectory {
            n_dofs: 2,
            times: vec![0.0, 0.01, 0.02],
            positions: vec![0.0, 1.0, 0.1, 1.1, 0.2, 1.2],
            velocities: vec![1.0; 6],
            accelerations: vec![2.0; 6],
            ..Default::default()
        };
        let m = to_joint_trajectory(&names, &tr);
        assert_eq!(m.joint_names, names);
        assert_eq!(m.points.len(), 3);
        assert_eq!(m.points[1].positions, vec![0.1, 1.1]);
        assert_eq!(m.points[1].velocities, vec![1.0, 1.0]);
        assert_eq!(m.points[2].velocities, vec![0.0, 0.0]);
        assert_eq!(m.points[1].time_from_start.nanosec, 10_000_000);
        assert!(m.points[0].effort.is_empty());
    }

    #[test]
    fn bad_replies_are_named() {
        let task = super::super::tests::task();
        let mut r = ExecuteRolloutResponse {
            success: true,
            dt: 0.01,
            torque_sq: vec![1.0; 10],
            qdd_sq: vec![1.0; 9],
            ee_path: vec![Point::default()],
            ..Default::default()
        };
        let e = reply_to_cost(&task, &r, 0.0).unwrap_err().to_string();
        assert!(e.contains("qdd_sq 9"), "{e}");
        r.qdd_sq.push(1.0);
        r.ee_path.clear();
        let e = reply_to_cost(&task, &r, 0.0).unwrap_err().to_string();
        assert!(e.contains("ee_path is empty"), "{e}");
        r.ee_path.push(Point {
            x: 0.312,
            y: 0.19,
            z: 0.79,
        });
        r.task_success = true;
        let c = reply_to_cost(&task, &r, 0.0).unwrap();
        assert_eq!(c.per_step.len(), task.n_samples());
        let expected = (1e-3 + 1e-2) * 0.01 * 10.0 + 1.0;
        assert!((c.total() - expected).abs() < 1e-12);
        r.dt = 0.0;
        assert!(reply_to_cost(&task, &r, 0.0)
            .unwrap_err()
            .to_string()
            .contains("dt = 0"));
    }
}
