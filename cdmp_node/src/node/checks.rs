//! The last guard before publishing: whatever the planner returned, nothing non-finite, outside
//! the active or URDF limits, beyond the velocity and acceleration limits, or starting away from
//! the robot is ever published.

use cdmp::Limits;

use super::validate::F;
use crate::ros::convert::seconds;
use crate::ros::msgs::JointTrajectory;

/// The last guard before publishing: at least 2 points, the joint names, lengths, finite
/// values, every position inside `limits`, strictly increasing `time_from_start`, zero velocity and
/// acceleration at the end. Returns the first violation.
pub fn check_trajectory(
    traj: &JointTrajectory,
    names: &[String],
    limits: &Limits,
) -> Result<(), String> {
    check_segment(traj, names, limits, true)
}

/// [`check_trajectory`] for a streamed segment: rest at the end only if `rest_at_end`.
pub fn check_segment(
    traj: &JointTrajectory,
    names: &[String],
    limits: &Limits,
    rest_at_end: bool,
) -> Result<(), String> {
    if traj.joint_names != names {
        return Err(format!(
            "joint_names {:?} differ from {:?}",
            traj.joint_names, names
        ));
    }
    if traj.points.len() < 2 {
        return Err(format!("{} points, expected at least 2", traj.points.len()));
    }
    let n = names.len();
    let mut prev = -1.0;
    for (k, p) in traj.points.iter().enumerate() {
        for (what, v) in [
            ("positions", &p.positions),
            ("velocities", &p.velocities),
            ("accelerations", &p.accelerations),
        ] {
            if v.len() != n {
                return Err(format!(
                    "points[{k}].{what} has {} entries, expected {n}",
                    v.len()
                ));
            }
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(format!("points[{k}].{what}[{j}] = {} is not finite", v[j]));
            }
        }
        for (j, &q) in p.positions.iter().enumerate() {
            if !limits.contains(j, q) {
                return Err(format!(
                    "points[{k}].positions[{j}] ({}) = {q} is outside the active limits [{}, {}]",
                    names[j],
                    limits.lower()[j],
                    limits.upper()[j]
                ));
            }
        }
        let t = seconds(&p.time_from_start);
        if t <= prev {
            return Err(format!(
                "points[{k}].time_from_start = {t} s does not increase (previous {prev} s)"
            ));
        }
        prev = t;
    }
    let end = &traj.points[traj.points.len() - 1];
    if rest_at_end
        && end
            .velocities
            .iter()
            .chain(&end.accelerations)
            .any(|&v| v != 0.0)
    {
        return Err("the last point has non-zero velocity or acceleration".into());
    }
    Ok(())
}

/// The guards of a plan beyond [`check_trajectory`]: its first point within `tol[i]` of the
/// measured start (no jump at the first point), and every point inside the hardware (URDF)
/// limits `hard` too.
pub fn check_start_and_hard(
    traj: &JointTrajectory,
    measured: &[f64],
    tol: &[f64],
    hard: &Limits,
) -> Result<(), String> {
    let first = traj.points.first().ok_or("no points")?;
    for (j, (&q, &m)) in first.positions.iter().zip(measured).enumerate() {
        if (q - m).abs() > tol[j] + 1e-12 {
            return Err(format!(
                "points[0].positions[{j}] = {} is {} rad from the measured start {} (allowed {})",
                F(q),
                F((q - m).abs()),
                F(m),
                F(tol[j])
            ));
        }
    }
    for (k, p) in traj.points.iter().enumerate() {
        for (j, &q) in p.positions.iter().enumerate() {
            if !hard.contains(j, q) {
                return Err(format!(
                    "points[{k}].positions[{j}] = {} is outside the URDF limits [{}, {}]",
                    F(q),
                    F(hard.lower()[j]),
                    F(hard.upper()[j])
                ));
            }
        }
    }
    Ok(())
}

/// The velocity and acceleration guard of a published trajectory: every point's velocity and
/// acceleration inside `kin`, every velocity change between consecutive points within
/// `a_max dt` (relative 1e-9), and the velocity implied by consecutive positions within `v_max`.
pub fn check_kinematic(
    traj: &JointTrajectory,
    kin: Option<&cdmp::KinematicLimits>,
) -> Result<(), String> {
    let Some(k) = kin else {
        return Ok(());
    };
    let slack = 1.0 + 1e-8;
    for (i, p) in traj.points.iter().enumerate() {
        for j in 0..p.positions.len().min(k.n_dofs()) {
            let (v, a) = (p.velocities[j], p.accelerations[j]);
            if v.abs() > k.v_max()[j] * slack || a.abs() > k.a_max()[j] * slack {
                return Err(format!(
                    "points[{i}] joint {j}: velocity {} / acceleration {} beyond the limits {} / {}",
                    F(v),
                    F(a),
                    F(k.v_max()[j]),
                    F(k.a_max()[j])
                ));
            }
            if i > 0 {
                let prev = &traj.points[i - 1];
                let dt = seconds(&p.time_from_start) - seconds(&prev.time_from_start);
                // the velocity change of a step within a_max dt (the acceleration the controller
                // executes between two points, the last point's brake to rest included)
                let dv = (p.velocities[j] - prev.velocities[j]).abs();
                if dv > k.a_max()[j] * dt * (1.0 + 1e-9) + 1e-12 {
                    return Err(format!(
                        "points[{i}] joint {j}: the velocity changes by {} rad/s in {} s, more \
                         than a_max = {} rad/s^2 allows",
                        F(dv),
                        F(dt),
                        F(k.a_max()[j])
                    ));
                }
                let dq = (p.positions[j] - prev.positions[j]).abs();
                if dq > k.v_max()[j] * dt * slack + 1e-9 {
                    return Err(format!(
                        "points[{i}] joint {j} moves {} rad in {} s, faster than {} rad/s",
                        F(dq),
                        F(dt),
                        F(k.v_max()[j])
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The controller side of [`jtc_accepts`]: what a `joint_trajectory_controller` is configured
/// with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JtcRules {
    /// `allow_partial_joints_goal`: a trajectory may name a subset of the controller's joints.
    pub allow_partial_joints_goal: bool,
    /// `allow_nonzero_velocity_at_trajectory_end` (needed for the streamed segments of the
    /// online mode, which end in motion).
    pub allow_nonzero_velocity_at_trajectory_end: bool,
}

/// The rules a plan is published under: a controller of exactly the node's joints, with its
/// defaults (the plan ends at rest).
pub const JTC_PLAN: JtcRules = JtcRules {
    allow_partial_joints_goal: false,
    allow_nonzero_velocity_at_trajectory_end: false,
};

/// The rules of a streamed segment of the online mode (it ends in motion: the controller needs
/// `allow_nonzero_velocity_at_trajectory_end: true`).
pub const JTC_STREAM: JtcRules = JtcRules {
    allow_partial_joints_goal: false,
    allow_nonzero_velocity_at_trajectory_end: true,
};

/// Whether `joint_trajectory_controller` (ros2_controllers, `validate_trajectory_msg`) with the
/// joints `controller_joints` and `rules` would accept `traj`, plus what it leaves to the sender
/// (unique names, finite values): joint names given, unique and the controller's; at least one
/// point; positions of every point sized like the names, velocities and accelerations sized so
/// or empty, no efforts; `time_from_start` strictly increasing; every value finite; the last
/// velocities zero (within `f32::EPSILON`) unless allowed. A nonzero `header.stamp` is a start
/// time: the controller refuses the trajectory if it ends before its clock, which is checked
/// when `now_ns` (the controller's clock) is given. Returns the first rule broken.
pub fn jtc_accepts(
    traj: &JointTrajectory,
    controller_joints: &[String],
    rules: JtcRules,
    now_ns: Option<i64>,
) -> Result<(), String> {
    let names = &traj.joint_names;
    if names.is_empty() {
        return Err("joint_names is empty".into());
    }
    if !rules.allow_partial_joints_goal && names.len() != controller_joints.len() {
        return Err(format!(
            "joint_names has {} joints, the controller {} (partial goals not allowed)",
            names.len(),
            controller_joints.len()
        ));
    }
    for (i, n) in names.iter().enumerate() {
        if !controller_joints.contains(n) {
            return Err(format!(
                "joint_names[{i}] = '{n}' is not a controller joint"
            ));
        }
        if names[..i].contains(n) {
            return Err(format!("joint_names[{i}] = '{n}' appears twice"));
        }
    }
    let Some(last) = traj.points.last() else {
        return Err("no points".into());
    };
    if !rules.allow_nonzero_velocity_at_trajectory_end {
        if let Some(j) = last
            .velocities
            .iter()
            .position(|v| v.abs() > f64::from(f32::EPSILON))
        {
            return Err(format!(
                "the last point's velocity of {} is {}, not zero",
                names[j], last.velocities[j]
            ));
        }
    }
    let stamp =
        i64::from(traj.header.stamp.sec) * 1_000_000_000 + i64::from(traj.header.stamp.nanosec);
    if let (Some(now), true) = (now_ns, stamp != 0) {
        let end = stamp
            + i64::from(last.time_from_start.sec) * 1_000_000_000
            + i64::from(last.time_from_start.nanosec);
        if end < now {
            return Err(format!(
                "header.stamp + the last time_from_start ends {} s in the past",
                (now - end) as f64 * 1e-9
            ));
        }
    }
    let n = names.len();
    let mut prev = i64::MIN;
    for (k, p) in traj.points.iter().enumerate() {
        let t =
            i64::from(p.time_from_start.sec) * 1_000_000_000 + i64::from(p.time_from_start.nanosec);
        if k > 0 && t <= prev {
            return Err(format!(
                "points[{k}].time_from_start = {} s is not after points[{}] = {} s",
                t as f64 * 1e-9,
                k - 1,
                prev as f64 * 1e-9
            ));
        }
        prev = t;
        if p.time_from_start.nanosec >= 1_000_000_000 {
            return Err(format!(
                "points[{k}].time_from_start.nanosec = {} >= 1e9",
                p.time_from_start.nanosec
            ));
        }
        for (what, v, may_be_empty) in [
            ("positions", &p.positions, false),
            ("velocities", &p.velocities, true),
            ("accelerations", &p.accelerations, true),
        ] {
            if v.len() != n && !(may_be_empty && v.is_empty()) {
                return Err(format!(
                    "points[{k}].{what} has {} entries for {n} joints",
                    v.len()
                ));
            }
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(format!("points[{k}].{what}[{j}] = {} is not finite", v[j]));
            }
        }
        if !p.effort.is_empty() {
            return Err(format!("points[{k}].effort is not empty"));
        }
    }
    Ok(())
}

/// Continuity with the reference the trajectory takes over from: its first point must be the
/// handover state `(q, dq)` (the running reference's point at the new trajectory's stamp),
/// positions within 1e-9 rad and velocities within 1e-9 rad/s (relative to the velocity).
pub fn check_continuity(traj: &JointTrajectory, q: &[f64], dq: &[f64]) -> Result<(), String> {
    let first = traj.points.first().ok_or("no points")?;
    for j in 0..q.len() {
        let (p, v) = (
            first.positions[j],
            first.velocities.get(j).copied().unwrap_or(0.0),
        );
        if (p - q[j]).abs() > 1e-9 || (v - dq[j]).abs() > 1e-9 * (1.0 + dq[j].abs()) {
            return Err(format!(
                "points[0] joint {j} = ({}, {}) does not continue the reference ({}, {}) it \
                 takes over from",
                F(p),
                F(v),
                F(q[j]),
                F(dq[j])
            ));
        }
    }
    Ok(())
}
