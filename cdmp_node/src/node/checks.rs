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
/// acceleration inside `kin`, and the velocity implied by consecutive positions too.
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
