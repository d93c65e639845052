//! Pure conversion and validation of incoming messages into plain inputs of the core, and the
//! last guard on outgoing trajectories. No DDS, no clock: everything here is unit-tested.
//!
//! Every refusal is a [`Rejected`] that names the field, the value and the reason, e.g.
//! `position[2] (torso_yaw) = NaN is not finite`.

use std::fmt;

use cdmp::coupling::LinkDistance as MeasuredDistance;
use cdmp::planning::{Obstacle, Obstacles, Shape};
use cdmp::{BoundaryPolicy, CdmpError, Limits};

use crate::ros::msgs::{
    JointLimits, JointState, LinkDistanceArray, Marker, MarkerArray, PointStamped,
};

/// Why an input was refused: the field, its value and a sentence that names both.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// The offending field, e.g. `position[2]`, `markers[0].scale.x`, `name`.
    pub field: String,
    /// The offending value as text (`NaN`, `-0.1`, `'elbow'`, `0 entries`).
    pub value: String,
    /// The whole reason, naming field and value.
    pub reason: String,
}

impl Rejected {
    fn new(field: impl Into<String>, value: impl fmt::Display, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

impl fmt::Display for Rejected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.reason)
    }
}

/// A float in shortest round-trip form: plain for ordinary magnitudes (`0.8726705`), scientific
/// for huge or tiny ones (`1e308`, `3.7e-9`).
#[derive(Debug, Clone, Copy)]
pub struct F(pub f64);

impl fmt::Display for F {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if self.0.is_finite() && (a >= 1e9 || (a != 0.0 && a < 1e-6)) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// `(dof, received, used)` of positions pulled inside the limits by a boundary policy.
pub type Adjusted = Vec<(usize, f64, f64)>;

/// Result of a validation.
pub type Checked<T> = Result<T, Rejected>;

fn label(field: &str, i: usize, name: &str) -> String {
    format!("{field}[{i}] ({name})")
}

fn finite(field: &str, i: usize, name: &str, v: f64) -> Checked<()> {
    if v.is_finite() {
        Ok(())
    } else {
        let f = format!("{field}[{i}]");
        Err(Rejected::new(
            &f,
            F(v),
            format!("{} = {} is not finite", label(field, i, name), F(v)),
        ))
    }
}

/// Index of every name of `msg_names` in `known`, rejecting unknown and repeated names.
fn indices(field: &str, msg_names: &[String], known: &[String]) -> Checked<Vec<usize>> {
    let mut out = Vec::with_capacity(msg_names.len());
    for (i, n) in msg_names.iter().enumerate() {
        let Some(k) = known.iter().position(|m| m == n) else {
            return Err(Rejected::new(
                format!("{field}[{i}]"),
                format!("'{n}'"),
                format!(
                    "{field}[{i}] = '{n}' is not an active joint (active: {})",
                    known.join(", ")
                ),
            ));
        };
        if out.contains(&k) {
            return Err(Rejected::new(
                format!("{field}[{i}]"),
                format!("'{n}'"),
                format!("{field}[{i}] = '{n}' appears more than once"),
            ));
        }
        out.push(k);
    }
    Ok(out)
}

fn same_len(field: &str, len: usize, name_field: &str, n: usize) -> Checked<()> {
    if len == n {
        Ok(())
    } else {
        Err(Rejected::new(
            field,
            format!("{len} entries"),
            format!("{field} has {len} entries but {name_field} has {n}"),
        ))
    }
}

/// Positions of the active joints (`names` order) in a measured `/joint_states`.
///
/// Other joints in the message are ignored; every active joint must be present and finite.
pub fn measured_state(msg: &JointState, names: &[String]) -> Checked<Vec<f64>> {
    same_len("position", msg.position.len(), "name", msg.name.len())?;
    // O(n) even for a hostile message with many names
    let mut seen = std::collections::HashMap::with_capacity(msg.name.len());
    for (i, n) in msg.name.iter().enumerate() {
        if let Some(j) = seen.insert(n.as_str(), i) {
            return Err(Rejected::new(
                format!("name[{i}]"),
                format!("'{n}'"),
                format!(
                    "name[{i}] = '{n}' repeats name[{j}]: a joint state must name each joint once"
                ),
            ));
        }
    }
    let mut q = Vec::with_capacity(names.len());
    for want in names {
        let Some(i) = msg.name.iter().position(|n| n == want) else {
            return Err(Rejected::new(
                "name",
                format!("{} entries", msg.name.len()),
                format!("name does not contain the active joint '{want}'"),
            ));
        };
        finite("position", i, want, msg.position[i])?;
        q.push(msg.position[i]);
    }
    Ok(q)
}

/// A goal in joint space, in `names` order, strictly inside the active limits.
#[derive(Debug, Clone, PartialEq)]
pub struct JointGoal {
    /// Goal positions [rad], length `n_dofs`.
    pub positions: Vec<f64>,
    /// Joints not named in the message (held at their start position).
    pub held: Vec<usize>,
    /// `(dof, received, used)` of goals pulled inside the limits by the goal policy.
    pub adjusted: Adjusted,
}

fn outside(field: &str, i: usize, name: &str, v: f64, lim: &Limits, dof: usize) -> Rejected {
    Rejected::new(
        format!("{field}[{i}]"),
        F(v),
        format!(
            "{} = {} is not strictly inside the active limits [{}, {}]",
            label(field, i, name),
            F(v),
            F(lim.lower()[dof]),
            F(lim.upper()[dof])
        ),
    )
}

/// Maps position `v` (message index `i`) of DoF `dof` through the boundary policy.
fn inside(
    field: &str,
    i: usize,
    names: &[String],
    dof: usize,
    v: f64,
    lim: &Limits,
    policy: BoundaryPolicy,
) -> Checked<(f64, Option<f64>)> {
    match lim.to_exogenous(field, dof, v, policy) {
        Ok((_, adj)) => Ok((adj.unwrap_or(v), adj)),
        Err(CdmpError::NotFinite { .. }) => {
            finite(field, i, &names[dof], v)?;
            Err(outside(field, i, &names[dof], v, lim, dof))
        }
        Err(_) => Err(outside(field, i, &names[dof], v, lim, dof)),
    }
}

/// Validates a `/cdmp/goal`. Joints it does not name are held at `start`.
///
/// Rejects: no joints, mismatched lengths, unknown or repeated names, non-finite positions,
/// positions on or beyond the active limits (unless `policy` pulls them inside).
pub fn joint_goal(
    msg: &JointState,
    names: &[String],
    start: &[f64],
    limits: &Limits,
    policy: BoundaryPolicy,
) -> Checked<JointGoal> {
    if msg.name.is_empty() {
        return Err(Rejected::new(
            "name",
            format!("0 entries (position has {})", msg.position.len()),
            "the goal is empty: name must list the joints to move".to_string(),
        ));
    }
    same_len("position", msg.position.len(), "name", msg.name.len())?;
    let idx = indices("name", &msg.name, names)?;
    for (i, &v) in msg.position.iter().enumerate() {
        finite("position", i, &msg.name[i], v)?;
    }
    let mut positions = start.to_vec();
    let mut held: Vec<usize> = (0..names.len()).collect();
    let mut adjusted = Vec::new();
    for (i, (&dof, &v)) in idx.iter().zip(&msg.position).enumerate() {
        let (used, adj) = inside("position", i, names, dof, v, limits, policy)?;
        if adj.is_some() {
            adjusted.push((dof, v, used));
        }
        positions[dof] = used;
        held.retain(|&h| h != dof);
    }
    Ok(JointGoal {
        positions,
        held,
        adjusted,
    })
}

/// How far outside the active limits a measured start of DoF `dof` may lie and still be pulled
/// inside [rad]: the start policy's margin (a fraction of the half range), 0 for `reject`.
pub fn start_margin(limits: &Limits, dof: usize, policy: BoundaryPolicy) -> f64 {
    match policy {
        BoundaryPolicy::Reject => 0.0,
        BoundaryPolicy::PullInside { margin } => margin * limits.half_range(dof),
    }
}

/// Checks a measured start state against the active limits (start policy), returning the start
/// the plan uses and the adjusted `(dof, measured, used)`.
///
/// Strictly inside: used as is. On a limit, or outside by at most the policy's margin: pulled
/// inside by that margin (reported). Further outside, or not finite: rejected, naming the joint,
/// the measured value and the limits (a plan from there would start away from the robot).
pub fn start_state(
    q: &[f64],
    names: &[String],
    limits: &Limits,
    policy: BoundaryPolicy,
) -> Checked<(Vec<f64>, Adjusted)> {
    let mut out = q.to_vec();
    let mut adjusted = Vec::new();
    for (dof, &v) in q.iter().enumerate() {
        let field = format!("joint_states.position ({})", names[dof]);
        if !v.is_finite() {
            return Err(Rejected::new(
                &field,
                F(v),
                format!("the measured {} = {} is not finite", names[dof], F(v)),
            ));
        }
        let (lo, hi) = (limits.lower()[dof], limits.upper()[dof]);
        let excess = (lo - v).max(v - hi);
        let allowed = start_margin(limits, dof, policy);
        if excess > allowed || (excess >= 0.0 && matches!(policy, BoundaryPolicy::Reject)) {
            return Err(Rejected::new(
                &field,
                F(v),
                format!(
                    "the measured {} = {} lies outside the active limits [{}, {}] by {} rad, more \
                     than the start margin {} rad of plan.start_policy: a plan from there would \
                     jump the joint; widen the limits on /cdmp/limits (within the URDF's) or move \
                     the joint back inside",
                    names[dof],
                    F(v),
                    F(lo),
                    F(hi),
                    F(excess),
                    F(allowed)
                ),
            ));
        }
        let (used, adj) = inside(&field, dof, names, dof, v, limits, policy)?;
        if adj.is_some() {
            adjusted.push((dof, v, used));
        }
        out[dof] = used;
    }
    Ok((out, adjusted))
}

/// Re-checks a validated goal (`names` order) against the current active limits, naming joints
/// by name (the limits may have changed since it arrived).
pub fn goal_still_inside(goal: &[f64], names: &[String], limits: &Limits) -> Checked<()> {
    for (dof, &v) in goal.iter().enumerate() {
        if !(v > limits.lower()[dof] && v < limits.upper()[dof]) {
            return Err(Rejected::new(
                format!("goal ({})", names[dof]),
                F(v),
                format!(
                    "the goal of {} = {} is no longer strictly inside the active limits [{}, {}] \
                     (they changed after it arrived): send it again",
                    names[dof],
                    F(v),
                    F(limits.lower()[dof]),
                    F(limits.upper()[dof])
                ),
            ));
        }
    }
    Ok(())
}

/// Validates a `/cdmp/limits` and returns the new active limits of every joint.
///
/// Joints the message does not name keep their `current` limits. Rejects: no joints, mismatched
/// lengths, unknown or repeated names, non-finite bounds, `lower >= upper`, bounds outside the
/// hardware limits `hard`, and limits that do not strictly contain the measured `state`.
pub fn joint_limits(
    msg: &JointLimits,
    names: &[String],
    hard: &Limits,
    current: &Limits,
    state: Option<&[f64]>,
) -> Checked<Limits> {
    if msg.name.is_empty() {
        return Err(Rejected::new(
            "name",
            "0 entries",
            "the limits are empty: name must list the joints to bound",
        ));
    }
    same_len("lower", msg.lower.len(), "name", msg.name.len())?;
    same_len("upper", msg.upper.len(), "name", msg.name.len())?;
    let idx = indices("name", &msg.name, names)?;
    let mut lower = current.lower().to_vec();
    let mut upper = current.upper().to_vec();
    for (i, &dof) in idx.iter().enumerate() {
        let (l, u, n) = (msg.lower[i], msg.upper[i], &msg.name[i]);
        finite("lower", i, n, l)?;
        finite("upper", i, n, u)?;
        if l >= u {
            return Err(Rejected::new(
                format!("lower[{i}]"),
                l,
                format!("{} = {l} must be < upper[{i}] = {u}", label("lower", i, n)),
            ));
        }
        if l < hard.lower()[dof] {
            return Err(Rejected::new(
                format!("lower[{i}]"),
                F(l),
                format!(
                    "{} = {} is below the hardware limit {}",
                    label("lower", i, n),
                    F(l),
                    F(hard.lower()[dof])
                ),
            ));
        }
        if u > hard.upper()[dof] {
            return Err(Rejected::new(
                format!("upper[{i}]"),
                F(u),
                format!(
                    "{} = {} is above the hardware limit {}",
                    label("upper", i, n),
                    F(u),
                    F(hard.upper()[dof])
                ),
            ));
        }
        if let Some(q) = state {
            let v = q[dof];
            if !(v > l && v < u) {
                return Err(Rejected::new(
                    format!("lower[{i}]"),
                    format!("[{}, {}]", F(l), F(u)),
                    format!(
                        "limits [{}, {}] of joint {i} ({n}) exclude its current position {}",
                        F(l),
                        F(u),
                        F(v)
                    ),
                ));
            }
        }
        lower[dof] = l;
        upper[dof] = u;
    }
    Limits::new(lower, upper).map_err(|e| Rejected::new("limits", "", e.to_string()))
}

fn check_frame(field: &str, frame: &str, frames: &[String]) -> Checked<()> {
    if frame.is_empty() || frames.iter().any(|f| f == frame) {
        Ok(())
    } else {
        Err(Rejected::new(
            field,
            format!("'{frame}'"),
            format!(
                "{field} = '{frame}' is not an accepted frame (accepted: {}; no tf lookup)",
                frames.join(", ")
            ),
        ))
    }
}

fn coord(field: &str, v: f64, max: f64) -> Checked<()> {
    if !v.is_finite() {
        return Err(Rejected::new(
            field,
            F(v),
            format!("{field} = {} is not finite", F(v)),
        ));
    }
    if v.abs() > max {
        return Err(Rejected::new(
            field,
            F(v),
            format!(
                "{field} = {} is beyond the largest accepted |coordinate| {max} m",
                F(v)
            ),
        ));
    }
    Ok(())
}

/// Validates a `/cdmp/goal_point`: accepted frame, finite coordinates within `max_coordinate`.
pub fn goal_point(msg: &PointStamped, frames: &[String], max_coordinate: f64) -> Checked<[f64; 3]> {
    check_frame("header.frame_id", &msg.header.frame_id, frames)?;
    let p = [msg.point.x, msg.point.y, msg.point.z];
    for (axis, &v) in ["x", "y", "z"].iter().zip(&p) {
        coord(&format!("point.{axis}"), v, max_coordinate)?;
    }
    Ok(p)
}

/// What a `/cdmp/obstacles` message did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObstacleUpdate {
    /// Ids added or modified.
    pub added: Vec<String>,
    /// Ids deleted.
    pub deleted: Vec<String>,
    /// Whether a DELETEALL cleared the set.
    pub cleared: bool,
}

fn marker_shape(i: usize, m: &Marker, max_size: f64) -> Checked<Shape> {
    let s = [m.scale.x, m.scale.y, m.scale.z];
    for (axis, &v) in ["x", "y", "z"].iter().zip(&s) {
        let field = format!("markers[{i}].scale.{axis}");
        if !v.is_finite() {
            return Err(Rejected::new(
                &field,
                F(v),
                format!("{field} = {} is not finite", F(v)),
            ));
        }
        if v <= 0.0 {
            return Err(Rejected::new(
                &field,
                v,
                format!("{field} = {}: an obstacle needs a size > 0", F(v)),
            ));
        }
        if v > max_size {
            return Err(Rejected::new(
                &field,
                F(v),
                format!(
                    "{field} = {} is larger than the largest accepted size {max_size} m",
                    F(v)
                ),
            ));
        }
    }
    match m.type_ {
        Marker::CUBE => Ok(Shape::Box { size: s }),
        Marker::SPHERE => Ok(Shape::sphere_from_scale(s)),
        Marker::CYLINDER => Ok(Shape::cylinder_from_scale(s)),
        t => Err(Rejected::new(
            format!("markers[{i}].type"),
            t,
            format!(
                "markers[{i}].type = {t} is not an obstacle shape (CUBE = 1, SPHERE = 2, CYLINDER = 3)"
            ),
        )),
    }
}

fn marker_obstacle(
    i: usize,
    m: &Marker,
    frames: &[String],
    max_coord: f64,
    max_size: f64,
) -> Checked<Obstacle> {
    check_frame(
        &format!("markers[{i}].header.frame_id"),
        &m.header.frame_id,
        frames,
    )?;
    let shape = marker_shape(i, m, max_size)?;
    let p = &m.pose.position;
    let position = [p.x, p.y, p.z];
    for (axis, &v) in ["x", "y", "z"].iter().zip(&position) {
        coord(&format!("markers[{i}].pose.position.{axis}"), v, max_coord)?;
    }
    let o = &m.pose.orientation;
    let q = [o.x, o.y, o.z, o.w];
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !norm.is_finite() || norm < 1e-6 {
        return Err(Rejected::new(
            format!("markers[{i}].pose.orientation"),
            format!("({}, {}, {}, {})", q[0], q[1], q[2], q[3]),
            format!(
                "markers[{i}].pose.orientation = ({}, {}, {}, {}) is not a rotation (norm {norm})",
                q[0], q[1], q[2], q[3]
            ),
        ));
    }
    Ok(Obstacle {
        shape,
        position,
        orientation: q.map(|v| v / norm),
    })
}

/// Applies a `/cdmp/obstacles` MarkerArray to `current`, atomically: one bad marker rejects the
/// whole message and `current` is left as it was.
///
/// Markers: CUBE, SPHERE, CYLINDER with ADD (= MODIFY), DELETE, DELETEALL. Rejects: no markers,
/// other types or actions, non-finite or non-positive sizes, sizes above `max_size`, coordinates
/// beyond `max_coord`, degenerate orientations, frames not in `frames`, more than `max_obstacles`.
pub fn obstacles(
    msg: &MarkerArray,
    current: &Obstacles,
    frames: &[String],
    max_coord: f64,
    max_size: f64,
    max_obstacles: usize,
) -> Checked<(Obstacles, ObstacleUpdate)> {
    if msg.markers.is_empty() {
        return Err(Rejected::new(
            "markers",
            "0 entries",
            "markers is empty: nothing to add or delete (send a DELETEALL marker to clear)",
        ));
    }
    let mut next = current.clone();
    let mut up = ObstacleUpdate::default();
    for (i, m) in msg.markers.iter().enumerate() {
        let id = format!("{}/{}", m.ns, m.id);
        match m.action {
            Marker::ADD => {
                let o = marker_obstacle(i, m, frames, max_coord, max_size)?;
                next.insert(id.clone(), o);
                up.added.push(id);
            }
            Marker::DELETE => {
                if next.remove(&id).is_none() {
                    return Err(Rejected::new(
                        format!("markers[{i}].id"),
                        format!("'{id}'"),
                        format!("markers[{i}]: DELETE of unknown obstacle '{id}'"),
                    ));
                }
                up.deleted.push(id);
            }
            // ROS semantics: DELETEALL clears the marker's namespace, everything when it is ""
            Marker::DELETEALL => {
                if m.ns.is_empty() {
                    next.clear();
                } else {
                    let prefix = format!("{}/", m.ns);
                    next.retain(|k, _| !k.starts_with(&prefix));
                }
                up.cleared = true;
            }
            a => {
                return Err(Rejected::new(
                    format!("markers[{i}].action"),
                    a,
                    format!(
                        "markers[{i}].action = {a} is not ADD (0), DELETE (2) or DELETEALL (3)"
                    ),
                ))
            }
        }
        if next.len() > max_obstacles {
            return Err(Rejected::new(
                "markers",
                format!("{} obstacles", next.len()),
                format!(
                    "markers would hold {} obstacles, more than inputs.max_obstacles = {max_obstacles}",
                    next.len()
                ),
            ));
        }
    }
    Ok((next, up))
}

/// Validates a `/cdmp/link_distances`: finite values within `max_coord`, unit normals.
pub fn link_distances(msg: &LinkDistanceArray, max_coord: f64) -> Checked<Vec<MeasuredDistance>> {
    let mut out = Vec::with_capacity(msg.distances.len());
    for (i, d) in msg.distances.iter().enumerate() {
        coord(&format!("distances[{i}].distance"), d.distance, max_coord)?;
        let pl = [d.point_on_link.x, d.point_on_link.y, d.point_on_link.z];
        let pll = [
            d.point_on_link_local.x,
            d.point_on_link_local.y,
            d.point_on_link_local.z,
        ];
        let n = [d.normal.x, d.normal.y, d.normal.z];
        for (what, v) in [
            ("point_on_link", pl),
            ("point_on_link_local", pll),
            ("normal", n),
        ] {
            for (axis, &c) in ["x", "y", "z"].iter().zip(&v) {
                coord(&format!("distances[{i}].{what}.{axis}"), c, max_coord)?;
            }
        }
        let norm = n.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-3 {
            return Err(Rejected::new(
                format!("distances[{i}].normal"),
                norm,
                format!("distances[{i}].normal has length {norm}, expected a unit vector"),
            ));
        }
        out.push(MeasuredDistance {
            link_name: d.link_name.clone(),
            obstacle_id: d.obstacle_id.clone(),
            distance: d.distance,
            point_on_link: pl,
            point_on_link_local: pll,
            point_on_obstacle: [0.0; 3],
            normal: n,
        });
    }
    Ok(out)
}

#[cfg(test)]
#[path = "validate_tests.rs"]
mod tests;
