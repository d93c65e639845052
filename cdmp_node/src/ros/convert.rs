//! Plain data <-> ROS messages: trajectories and durations.

use super::msgs::{Duration, JointTrajectory, JointTrajectoryPoint};

/// `time_from_start` of `t` seconds (rounded to the nanosecond).
pub fn duration(t: f64) -> Duration {
    let ns = (t.max(0.0) * 1e9).round() as u64;
    Duration {
        sec: (ns / 1_000_000_000) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

pub fn seconds(d: &Duration) -> f64 {
    d.sec as f64 + d.nanosec as f64 * 1e-9
}

/// Builds a JointTrajectory from row-major samples (`times.len()` rows of `names.len()`), with
/// the velocity and acceleration of the last point set to exactly zero.
pub fn joint_trajectory(
    names: &[String],
    times: &[f64],
    positions: &[f64],
    velocities: &[f64],
    accelerations: &[f64],
) -> JointTrajectory {
    trajectory_segment(names, times, positions, velocities, accelerations, true)
}

/// Like [`joint_trajectory`]; the last point is brought to rest only if `rest_at_end` (a
/// streamed segment of the online mode ends in motion).
pub fn trajectory_segment(
    names: &[String],
    times: &[f64],
    positions: &[f64],
    velocities: &[f64],
    accelerations: &[f64],
    rest_at_end: bool,
) -> JointTrajectory {
    let n = names.len();
    let last = times.len().saturating_sub(1);
    let points = times
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let row = k * n..(k + 1) * n;
            let (vel, acc) = if k == last && rest_at_end {
                (vec![0.0; n], vec![0.0; n])
            } else {
                (
                    velocities[row.clone()].to_vec(),
                    accelerations[row.clone()].to_vec(),
                )
            };
            JointTrajectoryPoint {
                positions: positions[row].to_vec(),
                velocities: vel,
                accelerations: acc,
                effort: Vec::new(),
                time_from_start: duration(t),
            }
        })
        .collect();
    JointTrajectory {
        joint_names: names.to_vec(),
        points,
        ..Default::default()
    }
}
