//! Teaching a skill from a demonstration of named joints: validation, imitation as a CDMP inside
//! the active limits, and the imitation error; [`SkillPlanner`] plans a taught skill toward new
//! goals, durations and couplings.
//!
//! A [`JointDemonstration`] names its joints (any order, a subset of the robot's joints allowed)
//! and gives positions at strictly increasing times, with optional velocities and accelerations.
//! [`teach`] checks it whole, naming the field, the sample, the joint and the value of the first
//! fault (unknown or duplicate joints, fewer than 3 samples, non-increasing or non-finite times,
//! non-finite values, sizes that do not match, positions outside the active limits by more than
//! the pull-inside margin), pulls samples on or beyond a limit by at most that margin inside it
//! (and reports each), and imitates a CDMP over **all** the robot's joints: the joints the
//! demonstration does not name hold a constant position, so their forcing term is zero and a
//! rollout with their goal at their start keeps them there.

use crate::planning::{roll_out, PlanRequest, Planner};
use crate::{
    Coupling, Demonstration, DmpConfig, Integrator, Limits, NoCoupling, Primitive, RolloutOptions,
    Space,
};

/// A demonstration of named joints, as a `trajectory_msgs/JointTrajectory` carries it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointDemonstration {
    /// The joints, in the order of every sample's values.
    pub joint_names: Vec<String>,
    /// Sample times [s] (`time_from_start`), strictly increasing.
    pub times: Vec<f64>,
    /// Positions per sample [rad], each of length `joint_names.len()`.
    pub positions: Vec<Vec<f64>>,
    /// Velocities per sample [rad/s]: every row empty (derived by finite differences) or every
    /// row of length `joint_names.len()`.
    pub velocities: Vec<Vec<f64>>,
    /// Accelerations per sample [rad/s^2], like `velocities` (used only with velocities).
    pub accelerations: Vec<Vec<f64>>,
}

/// What [`teach`] needs of the robot.
#[derive(Debug, Clone, Copy)]
pub struct Teaching<'a> {
    /// The robot's joints, in the order of `limits` and `hold` (and of the taught primitive).
    pub joints: &'a [String],
    /// The active limits (length `joints.len()`).
    pub limits: &'a Limits,
    /// Positions the joints the demonstration does not name hold [rad] (e.g. the measured
    /// state; length `joints.len()`; the named joints' entries are ignored).
    pub hold: &'a [f64],
    /// Pull-inside margin, a fraction of each joint's half range in (0, 1): a sample at most
    /// this far beyond a limit (or this close inside it) is moved to this far inside.
    pub margin: f64,
    /// DMP parameters of the imitation (`n_basis` and the rest).
    pub dmp: &'a DmpConfig,
}

/// A demonstration sample moved inside the limits.
#[derive(Debug, Clone, PartialEq)]
pub struct PulledSample {
    /// Sample index.
    pub sample: usize,
    /// Joint name.
    pub joint: String,
    /// The demonstrated position [rad].
    pub value: f64,
    /// The position imitated instead [rad].
    pub used: f64,
}

/// A taught skill: the primitive and what teaching measured.
#[derive(Debug, Clone)]
pub struct Taught {
    /// The CDMP over every joint of [`Teaching::joints`], inside the active limits; its goal is
    /// the demonstration's last sample (held joints: their hold position).
    pub primitive: Primitive,
    /// The joints the demonstration moves, in the robot's order.
    pub moved: Vec<String>,
    /// Imitation RMSE [rad] per moved joint (rollout of the primitive from the demonstration's
    /// start to its goal over its duration, against the imitated samples), in `moved` order.
    pub rmse_per_joint: Vec<f64>,
    /// The largest of `rmse_per_joint` [rad].
    pub rmse_rad: f64,
    /// Samples pulled inside the limits.
    pub pulled: Vec<PulledSample>,
    /// Duration of the demonstration [s].
    pub duration_s: f64,
}

/// Why a demonstration is refused: the field (e.g. `demonstration.points[3].positions[1]`), the
/// sample and joint when there is one, the value and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}{} = {value}: {reason}", joint.as_ref().map(|j| format!(" ({j})")).unwrap_or_default())]
pub struct Refusal {
    /// The field, as a path into the message.
    pub field: String,
    /// The sample, if the fault is in one.
    pub sample: Option<usize>,
    /// The joint, if the fault is in one.
    pub joint: Option<String>,
    /// The offending value, as text.
    pub value: String,
    /// What is wrong.
    pub reason: String,
}

fn refuse(
    field: impl Into<String>,
    sample: Option<usize>,
    joint: Option<&str>,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
) -> Refusal {
    Refusal {
        field: field.into(),
        sample,
        joint: joint.map(str::to_string),
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// Checks `demo` against the robot's joints: returns, per demonstrated joint, its index in
/// `joints`.
fn joint_indices(demo: &JointDemonstration, joints: &[String]) -> Result<Vec<usize>, Refusal> {
    if demo.joint_names.is_empty() {
        return Err(refuse(
            "demonstration.joint_names",
            None,
            None,
            "[]",
            "names no joint",
        ));
    }
    let mut idx = Vec::with_capacity(demo.joint_names.len());
    for (k, name) in demo.joint_names.iter().enumerate() {
        let field = format!("demonstration.joint_names[{k}]");
        let Some(i) = joints.iter().position(|j| j == name) else {
            return Err(refuse(
                field,
                None,
                None,
                format!("'{name}'"),
                format!("unknown joint (the node's joints: {})", joints.join(", ")),
            ));
        };
        if let Some(first) = demo.joint_names[..k].iter().position(|j| j == name) {
            return Err(refuse(
                field,
                None,
                None,
                format!("'{name}'"),
                format!("duplicate joint (also joint_names[{first}])"),
            ));
        }
        idx.push(i);
    }
    Ok(idx)
}

/// Checks the times: at least 3, finite, strictly increasing.
fn check_times(t: &[f64]) -> Result<(), Refusal> {
    if t.len() < 3 {
        return Err(refuse(
            "demonstration.points",
            None,
            None,
            format!("{} samples", t.len()),
            "a demonstration needs at least 3 samples",
        ));
    }
    for (k, &v) in t.iter().enumerate() {
        let field = format!("demonstration.points[{k}].time_from_start");
        if !v.is_finite() {
            return Err(refuse(field, Some(k), None, v, "not finite"));
        }
        if k > 0 && v <= t[k - 1] {
            return Err(refuse(
                field,
                Some(k),
                None,
                v,
                format!(
                    "times must increase strictly (sample {} is at {})",
                    k - 1,
                    t[k - 1]
                ),
            ));
        }
    }
    Ok(())
}

/// Checks an optional per-sample quantity: every row empty (`Ok(false)`) or every row sized and
/// finite (`Ok(true)`).
fn check_rows(what: &str, rows: &[Vec<f64>], ns: usize, names: &[String]) -> Result<bool, Refusal> {
    let n = names.len();
    if rows.iter().all(Vec::is_empty) {
        return Ok(false);
    }
    if rows.len() != ns {
        return Err(refuse(
            format!("demonstration.points[].{what}"),
            None,
            None,
            format!("{} rows", rows.len()),
            format!("{ns} samples"),
        ));
    }
    for (k, r) in rows.iter().enumerate() {
        let field = format!("demonstration.points[{k}].{what}");
        if r.len() != n {
            return Err(refuse(
                field,
                Some(k),
                None,
                format!("length {}", r.len()),
                format!(
                    "must have one value per joint ({n}) in every sample, or be empty in every sample"
                ),
            ));
        }
        if let Some((j, v)) = r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(refuse(
                format!("{field}[{j}]"),
                Some(k),
                Some(&names[j]),
                v,
                "not finite",
            ));
        }
    }
    Ok(true)
}

/// Maps `y` of joint `i` strictly inside `limits`: unchanged when inside by more than `margin`
/// half ranges, moved to `margin` inside when closer or beyond by at most `margin`
/// (`Ok((used, true))`); `Err(())` when beyond by more.
fn inside(limits: &Limits, i: usize, y: f64, margin: f64) -> Result<(f64, bool), ()> {
    let (o, d) = (limits.centre(i), limits.half_range(i));
    let u = (y - o) / d;
    if u.abs() > 1.0 + margin {
        return Err(());
    }
    if u.abs() < 1.0 - margin && y > limits.lower()[i] && y < limits.upper()[i] {
        return Ok((y, false));
    }
    let used = o + d * u.signum() * (1.0 - margin);
    Ok((used.clamp(limits.lower()[i], limits.upper()[i]), true))
}

/// Validates `demo` against the robot of `t` and imitates it as a CDMP inside the active limits.
///
/// # Errors
/// A [`Refusal`] naming the first fault: the demonstration, the hold positions, the margin, or
/// the imitation itself (an unrepresentable demonstration).
pub fn teach(demo: &JointDemonstration, t: &Teaching<'_>) -> Result<Taught, Refusal> {
    let n = t.joints.len();
    if t.limits.n_dofs() != n || t.hold.len() != n {
        return Err(refuse(
            "teaching",
            None,
            None,
            format!(
                "{} limits, {} hold positions",
                t.limits.n_dofs(),
                t.hold.len()
            ),
            format!("the robot has {n} joints"),
        ));
    }
    if !(t.margin > 0.0 && t.margin < 1.0) {
        return Err(refuse(
            "teaching.margin",
            None,
            None,
            t.margin,
            "must be in (0, 1) (a fraction of the half range)",
        ));
    }
    let idx = joint_indices(demo, t.joints)?;
    check_times(&demo.times)?;
    let ns = demo.times.len();
    if demo.positions.len() != ns {
        return Err(refuse(
            "demonstration.points[].positions",
            None,
            None,
            format!("{} rows", demo.positions.len()),
            format!("positions are required in every one of the {ns} samples"),
        ));
    }
    for (k, r) in demo.positions.iter().enumerate() {
        if r.len() != demo.joint_names.len() {
            return Err(refuse(
                format!("demonstration.points[{k}].positions"),
                Some(k),
                None,
                format!("length {}", r.len()),
                format!("must have one value per joint ({})", demo.joint_names.len()),
            ));
        }
    }
    let has_v = check_rows("velocities", &demo.velocities, ns, &demo.joint_names)?;
    let has_a = check_rows("accelerations", &demo.accelerations, ns, &demo.joint_names)?;
    // held joints: their hold position, inside the limits
    let mut base = vec![0.0; n];
    for (i, b) in base.iter_mut().enumerate() {
        if idx.contains(&i) {
            continue;
        }
        *b = inside(t.limits, i, t.hold[i], t.margin)
            .map_err(|()| {
                refuse(
                    format!("hold[{i}]"),
                    None,
                    Some(&t.joints[i]),
                    t.hold[i],
                    format!(
                        "the position a joint the demonstration does not move holds is outside \
                         the active limits [{}, {}]",
                        t.limits.lower()[i],
                        t.limits.upper()[i]
                    ),
                )
            })?
            .0;
    }
    let mut pulled = Vec::new();
    let mut positions = Vec::with_capacity(ns);
    for (k, r) in demo.positions.iter().enumerate() {
        let mut row = base.clone();
        for (j, (&i, &y)) in idx.iter().zip(r).enumerate() {
            let name = &t.joints[i];
            let field = format!("demonstration.points[{k}].positions[{j}]");
            if !y.is_finite() {
                return Err(refuse(field, Some(k), Some(name), y, "not finite"));
            }
            let (used, moved) = inside(t.limits, i, y, t.margin).map_err(|()| {
                refuse(
                    field,
                    Some(k),
                    Some(name),
                    y,
                    format!(
                        "outside the active limits [{}, {}] by more than the pull-inside margin \
                         ({} of the half range)",
                        t.limits.lower()[i],
                        t.limits.upper()[i],
                        t.margin
                    ),
                )
            })?;
            if moved {
                pulled.push(PulledSample {
                    sample: k,
                    joint: name.clone(),
                    value: y,
                    used,
                });
            }
            row[i] = used;
        }
        positions.push(row);
    }
    let spread = |rows: &[Vec<f64>]| -> Vec<Vec<f64>> {
        rows.iter()
            .map(|r| {
                let mut full = vec![0.0; n];
                for (&i, &v) in idx.iter().zip(r) {
                    full[i] = v;
                }
                full
            })
            .collect()
    };
    // velocities only where no sample was pulled (a pulled sample's velocity would not match
    // its moved position); accelerations only with velocities
    let use_v = has_v && pulled.is_empty();
    let d = Demonstration {
        times: demo.times.clone(),
        positions,
        velocities: use_v.then(|| spread(&demo.velocities)),
        accelerations: (use_v && has_a).then(|| spread(&demo.accelerations)),
    };
    let mut cfg = t.dmp.clone();
    cfg.boundary = crate::BoundaryPolicy::Reject; // every sample is strictly inside now
    let imitation_error = |e: crate::CdmpError| {
        refuse(
            "demonstration",
            None,
            None,
            format!("{ns} samples"),
            format!("cannot be imitated: {e}"),
        )
    };
    let primitive =
        Primitive::imitate(&cfg, &d, Some(t.limits.clone())).map_err(imitation_error)?;
    let duration_s = d.duration();
    let rmse_all = imitation_rmse(&primitive, &d).map_err(imitation_error)?;
    let mut order: Vec<usize> = idx.clone();
    order.sort_unstable();
    let rmse_per_joint: Vec<f64> = order.iter().map(|&i| rmse_all[i]).collect();
    let rmse_rad = rmse_per_joint.iter().copied().fold(0.0, f64::max);
    Ok(Taught {
        primitive,
        moved: order.iter().map(|&i| t.joints[i].clone()).collect(),
        rmse_per_joint,
        rmse_rad,
        pulled,
        duration_s,
    })
}

/// RMSE per DoF [rad] between the rollout of `p` from the demonstration's first sample to its
/// last over its duration (1 ms steps, linearly interpolated at the sample times) and the
/// demonstration.
pub fn imitation_rmse(p: &Primitive, d: &Demonstration) -> crate::Result<Vec<f64>> {
    let ns = d.len();
    let n = d.n_dofs();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(d.duration()),
        tau: Some(d.duration()),
    };
    let tr = p.rollout(
        &d.positions[0],
        &d.positions[ns - 1],
        &opts,
        &mut NoCoupling,
    )?;
    let t0 = d.times[0];
    let mut ss = vec![0.0; n];
    for (k, row) in d.positions.iter().enumerate() {
        let t = d.times[k] - t0;
        // the rollout's samples are uniform: interpolate between the two around t
        let m = tr.len() - 1;
        let x = (t / opts.dt).clamp(0.0, m as f64);
        let a = (x.floor() as usize).min(m);
        let b = (a + 1).min(m);
        let w = x - a as f64;
        for i in 0..n {
            let y = (1.0 - w) * tr.positions[a * n + i] + w * tr.positions[b * n + i];
            ss[i] += (y - row[i]).powi(2);
        }
    }
    Ok(ss.into_iter().map(|s| (s / ns as f64).sqrt()).collect())
}

/// A skill plan has arrived when every joint is this close to its goal [rad].
pub const SETTLE_RAD: f64 = 1e-3;

/// Durations tried, as multiples of the requested one, until a skill plan has arrived.
pub const SETTLE_SCALINGS: [f64; 5] = [1.25, 1.5, 2.0, 3.0, 4.0];

/// A planner that rolls out a taught skill: its weights in the active limits' exogenous space
/// (the same parameters under other limits, [`Primitive::with_space`]), with the request's
/// kinematic limits, start (in motion or at rest), goal and duration (`tau` = the duration).
#[derive(Debug, Clone)]
pub struct SkillPlanner {
    primitive: Primitive,
}

impl SkillPlanner {
    /// A planner of `primitive` (over the robot's joints).
    pub fn new(primitive: Primitive) -> Self {
        Self { primitive }
    }

    /// The primitive as the request's limits and kinematic limits shape it.
    fn shaped(&self, req: &PlanRequest<'_>) -> crate::Result<Primitive> {
        crate::check_len("start", req.start.len(), self.primitive.n_dofs())?;
        self.primitive
            .with_space(Space::Bounded {
                limits: req.limits.clone(),
            })?
            .with_kinematic_limits(req.kinematic.cloned())
    }
}

impl Planner for SkillPlanner {
    fn name(&self) -> &'static str {
        "skill"
    }

    /// Rolls the skill out over the request's duration; a skill whose new goal asks more of it
    /// than the demonstration (a larger amplitude, a goal near a limit) may still be on its way
    /// at `t = tau`: the rollout is then continued (same `tau`, longer duration,
    /// [`SETTLE_SCALINGS`]) until every joint is within [`SETTLE_RAD`] of its goal.
    fn plan(
        &mut self,
        req: &PlanRequest<'_>,
        coupling: &mut dyn Coupling,
    ) -> crate::Result<crate::Trajectory> {
        let prim = self.shaped(req)?;
        let mut tr = roll_out(&prim, req, coupling)?;
        let off = |tr: &crate::Trajectory| {
            let end = tr.position(tr.len() - 1);
            end.iter()
                .zip(req.goal)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let done = tr.times.last().copied().unwrap_or(0.0) / req.duration_s;
        for m in SETTLE_SCALINGS.iter().filter(|m| **m > done) {
            if off(&tr) <= SETTLE_RAD {
                break;
            }
            let opts = RolloutOptions {
                dt: req.dt_s,
                duration: Some(req.duration_s * m),
                tau: Some(req.duration_s),
            };
            tr = prim.rollout_from(
                req.start,
                req.start_velocity,
                req.goal,
                &opts,
                req.substeps(),
                coupling,
            )?;
        }
        Ok(tr)
    }

    fn integrator(&mut self, req: &PlanRequest<'_>) -> crate::Result<Integrator> {
        self.shaped(req)?.integrator_from(
            req.start,
            req.start_velocity,
            req.goal,
            Some(req.duration_s),
        )
    }
}

#[cfg(test)]
mod tests;
