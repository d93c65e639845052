//! Planning: from a plan request (measured start, goal, active limits, obstacles) to a bounded
//! [`Trajectory`].
//!
//! - [`Planner`] turns a [`PlanRequest`] into a trajectory; three implementations
//!   ([`PlannerKind`]): [`CdmpPlanner`] (a CDMP imitating the straight minimum-jerk joint line per
//!   goal, the paper's initial policy), [`CdmpCachedPlanner`] (one CDMP per (limits, duration),
//!   min-jerk in exogenous space) and [`MinJerkExogenous`] (no dynamical system).
//! - [`Obstacle`]/[`Obstacles`]: the obstacle model (world frame) the coupling terms see.
//! - [`ArmModel`]: the robot's kinematics as planning needs it: Cartesian goals through IK
//!   strictly inside the limits ([`GoalSolver`]) and link coupling terms from measured or
//!   modelled link-obstacle distances ([`LinkCouplingSource`]).
//!
//! The ROS node validates messages into these plain types, calls a planner, checks the result
//! once more and publishes it; nothing here knows about ROS.

mod arm;
mod obstacles;

pub use arm::{
    ArmModel, CapsuleSpec, GoalSolver, IkSolver, LinkCouplingSource, MeasuredDistances,
    NoLinkCoupling, PlanReport,
};
pub use obstacles::{obstacle_boxes, Obstacle, Obstacles, Shape};

use serde::{Deserialize, Serialize};

use crate::bounded::{atanh_capped, jacobian_floor, to_joint, XI_MAX};
use crate::error::parse_name;
use crate::{
    CdmpError, Coupling, Demonstration, DmpConfig, Integrator, KinematicLimits, Limits, Primitive,
    Result, RolloutOptions, Trajectory,
};

/// One planning problem. Slices have length `n_dofs`; `start` and `goal` lie strictly inside
/// `limits` (the caller checks; the CDMP planners refuse otherwise).
#[derive(Debug, Clone, Copy)]
pub struct PlanRequest<'a> {
    /// Start positions [rad] (measured).
    pub start: &'a [f64],
    /// Start velocities [rad/s]: the motion the plan continues (`None`: at rest). The plan's
    /// first sample is `(start, start_velocity)`; see [`Integrator::set_start_velocity`] for
    /// what is refused.
    pub start_velocity: Option<&'a [f64]>,
    /// Goal positions [rad].
    pub goal: &'a [f64],
    /// Active CDMP limits.
    pub limits: &'a Limits,
    /// Duration of the motion [s].
    pub duration_s: f64,
    /// Period of the samples [s].
    pub dt_s: f64,
    /// Obstacles currently held (for coupling terms).
    pub obstacles: &'a Obstacles,
    /// Velocity and acceleration limits every sample must respect (`None`: positions only).
    /// When they slow the motion, plans are extended until it has settled (see [`roll_out`]).
    pub kinematic: Option<&'a KinematicLimits>,
}

impl PlanRequest<'_> {
    /// Integration substeps per sample: with obstacles (a coupling field may be active) plans
    /// integrate at [`MAX_INTEGRATION_DT_S`]; without, the uncoupled DMP is integrated at the
    /// sample period (non-stiff: `a_z dt / tau` is small), which keeps goal-to-trajectory latency
    /// low.
    pub fn substeps(&self) -> usize {
        if self.obstacles.is_empty() {
            1
        } else {
            substeps(self.dt_s)
        }
    }
}

/// Largest integration step of a plan [s], whatever its sample period: stiff coupling fields
/// (a strong obstacle field near a limit) integrated at a 10 ms sample period make the CDMP
/// chatter between its limits, which a controller cannot track (seen in the simulated reaching
/// task).
pub const MAX_INTEGRATION_DT_S: f64 = 1e-3;

/// Integration substeps per sample for a sample period `dt_s` (at least 1).
pub fn substeps(dt_s: f64) -> usize {
    ((dt_s / MAX_INTEGRATION_DT_S) - 1e-9).ceil().max(1.0) as usize
}

/// Sample times `0, dt, 2 dt, ..., duration` (the last one exactly `duration`).
pub fn sample_times(duration: f64, dt: f64) -> Vec<f64> {
    let n = (duration / dt).round().max(1.0) as usize;
    (0..=n).map(|k| duration * k as f64 / n as f64).collect()
}

/// The minimum-jerk phase `s(r) = 10 r^3 - 15 r^4 + 6 r^5` at `r = t / duration` (clamped to
/// [0, 1]) with its time derivatives: `(s, ds/dt, d2s/dt2)`.
pub fn min_jerk_phase(t: f64, duration: f64) -> (f64, f64, f64) {
    let r = (t / duration).clamp(0.0, 1.0);
    let s = r * r * r * (10.0 - 15.0 * r + 6.0 * r * r);
    let ds = 30.0 * r * r * (1.0 - r) * (1.0 - r) / duration;
    let dds = 60.0 * r * (1.0 - r) * (1.0 - 2.0 * r) / (duration * duration);
    (s, ds, dds)
}

/// The quintic that carries a start velocity of 1 into a minimum-jerk motion over `duration`:
/// `T h(r)`, `h(r) = r - 6 r^3 + 8 r^4 - 3 r^5` (`r = t / T`: value 0 at both ends, slope 1 at
/// the start and 0 at the end, no acceleration at either); returns it and its first two time
/// derivatives.
pub fn start_velocity_phase(t: f64, duration: f64) -> (f64, f64, f64) {
    let r = (t / duration).clamp(0.0, 1.0);
    let (r2, r3) = (r * r, r * r * r);
    let h = duration * (r - 6.0 * r3 + 8.0 * r2 * r2 - 3.0 * r2 * r3);
    let dh = 1.0 - 18.0 * r2 + 32.0 * r3 - 15.0 * r2 * r2;
    let ddh = (-36.0 * r + 96.0 * r2 - 60.0 * r3) / duration;
    (h, dh, ddh)
}

/// The planners, by the name used in configuration (`plan.planner`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PlannerKind {
    /// [`CdmpPlanner`] (the default).
    #[default]
    Cdmp,
    /// [`CdmpCachedPlanner`].
    CdmpCached,
    /// [`MinJerkExogenous`].
    MinJerk,
}

impl PlannerKind {
    /// Every planner, in documentation order.
    pub const ALL: [PlannerKind; 3] = [Self::Cdmp, Self::CdmpCached, Self::MinJerk];

    /// The configuration name (`"cdmp"`, `"cdmp_cached"`, `"min_jerk"`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Cdmp => "cdmp",
            Self::CdmpCached => "cdmp_cached",
            Self::MinJerk => "min_jerk",
        }
    }

    /// The planner of this kind with `n_basis` basis functions per DoF (ignored by `min_jerk`).
    pub fn build(self, n_basis: usize) -> Box<dyn Planner + Send> {
        match self {
            Self::Cdmp => Box::new(CdmpPlanner::new(n_basis)),
            Self::CdmpCached => Box::new(CdmpCachedPlanner::new(n_basis)),
            Self::MinJerk => Box::new(MinJerkExogenous),
        }
    }
}

impl std::str::FromStr for PlannerKind {
    type Err = CdmpError;

    fn from_str(s: &str) -> Result<Self> {
        parse_name(s, &Self::ALL.map(|k| (k.name(), k)), |names| {
            format!("planner (one of {})", names.join(", "))
        })
    }
}

/// Turns a planning problem into a bounded trajectory.
pub trait Planner {
    /// Short name for logs and status (`"cdmp"`, ...).
    fn name(&self) -> &'static str;

    /// Plans with the coupling term `coupling`.
    fn plan(&mut self, req: &PlanRequest<'_>, coupling: &mut dyn Coupling) -> Result<Trajectory>;

    /// An integrator for the online mode (stepped in real time by the caller), if this planner
    /// has one.
    fn integrator(&mut self, req: &PlanRequest<'_>) -> Result<Integrator> {
        let _ = req;
        Err(CdmpError::Unsupported {
            what: format!("the online mode of planner '{}'", self.name()),
            reason: "it has no dynamical system to step; use planner 'cdmp' or 'cdmp_cached'"
                .into(),
        })
    }
}

/// Plan durations tried, as multiples of the requested one, while kinematic limits slow a motion
/// that has not settled by its end.
pub const TIME_SCALINGS: [f64; 5] = [1.0, 1.5, 2.0, 3.0, 4.0];

/// Whether `tr` ends at rest: every final velocity below 1e-3 of its limit (or 1e-3 rad/s).
fn settled(tr: &Trajectory, kin: Option<&KinematicLimits>) -> bool {
    let n = tr.n_dofs;
    if tr.velocities.len() < n {
        return true;
    }
    let last = &tr.velocities[tr.velocities.len() - n..];
    last.iter().enumerate().all(|(i, v)| {
        let tol = kin.map_or(1e-3, |k| 1e-3 * k.v_max()[i].min(1.0));
        v.abs() <= tol
    })
}

/// Rolls `prim` out from the request's start to its goal over its duration, sampled at its
/// period and integrated in [`PlanRequest::substeps`] substeps per sample. When the kinematic
/// limits acted and left the motion unsettled at the end while the same motion without them
/// settles (the limits, not a coupling field, made it late), the plan is extended (same `tau`,
/// longer duration, [`TIME_SCALINGS`]); the returned trajectory's duration tells by how much.
pub fn roll_out(
    prim: &Primitive,
    req: &PlanRequest<'_>,
    coupling: &mut dyn Coupling,
) -> Result<Trajectory> {
    let opts = |m: f64| RolloutOptions {
        dt: req.dt_s,
        duration: Some(req.duration_s * m),
        tau: Some(req.duration_s),
    };
    let roll = |p: &Primitive, m: f64, c: &mut dyn Coupling| {
        p.rollout_from(
            req.start,
            req.start_velocity,
            req.goal,
            &opts(m),
            req.substeps(),
            c,
        )
    };
    let first = roll(prim, 1.0, coupling)?;
    if !first.bound_activity.active() || settled(&first, req.kinematic) {
        return Ok(first);
    }
    let free = prim.clone().with_kinematic_limits(None)?;
    let unbounded = roll(&free, 1.0, coupling)?;
    if !settled(&unbounded, None) {
        return Ok(first);
    }
    let mut last = first;
    for m in &TIME_SCALINGS[1..] {
        last = roll(prim, *m, coupling)?;
        if settled(&last, req.kinematic) {
            break;
        }
    }
    Ok(last)
}

/// The time scaling of a plan: its duration over the requested one (1 when not extended).
pub fn time_scaling(tr: &Trajectory, requested_s: f64) -> f64 {
    tr.times.last().map_or(1.0, |t| t / requested_s)
}

fn with_basis(n_basis: usize) -> DmpConfig {
    DmpConfig {
        n_basis,
        ..DmpConfig::default()
    }
}

/// The CDMP planner: a bounded primitive imitating the minimum-jerk straight joint-space line
/// from start to goal (the paper's initial policy), rolled out over the plan's duration with
/// `tau = duration`. Positions stay inside the active limits by construction (Eq. 19-20).
#[derive(Debug, Clone)]
pub struct CdmpPlanner {
    /// DMP parameters (number of basis functions from the config, the rest [3]'s defaults).
    pub dmp: DmpConfig,
}

impl CdmpPlanner {
    /// A planner with `n_basis` basis functions per DoF.
    pub fn new(n_basis: usize) -> Self {
        Self {
            dmp: with_basis(n_basis),
        }
    }

    fn primitive(&self, req: &PlanRequest<'_>) -> Result<Primitive> {
        Primitive::min_jerk(
            &self.dmp,
            req.start,
            req.goal,
            req.duration_s,
            Some(req.limits.clone()),
        )?
        .with_kinematic_limits(req.kinematic.cloned())
    }
}

impl Planner for CdmpPlanner {
    fn name(&self) -> &'static str {
        PlannerKind::Cdmp.name()
    }

    fn integrator(&mut self, req: &PlanRequest<'_>) -> Result<Integrator> {
        self.primitive(req)?.integrator_from(
            req.start,
            req.start_velocity,
            req.goal,
            Some(req.duration_s),
        )
    }

    fn plan(&mut self, req: &PlanRequest<'_>, coupling: &mut dyn Coupling) -> Result<Trajectory> {
        let prim = self.primitive(req)?;
        roll_out(&prim, req, coupling)
    }
}

/// The CDMP planner with one primitive per (limits, duration): a bounded primitive imitating a
/// minimum-jerk motion **in exogenous space** (from `xi = -0.5` to `+0.5` in every DoF), imitated
/// once and then rolled out to any start and goal. The forcing term scales with `g - x0` in
/// exogenous space, so every plan is the min-jerk profile between `atanh` of start and goal,
/// mapped back by `tanh`: no imitation per goal (about 5x faster than [`CdmpPlanner`]); the
/// joint-space path bends near the limits instead of being straight.
#[derive(Debug, Clone)]
pub struct CdmpCachedPlanner {
    /// DMP parameters.
    pub dmp: DmpConfig,
    cache: Option<(Limits, f64, Option<KinematicLimits>, Primitive)>,
}

impl CdmpCachedPlanner {
    /// A planner with `n_basis` basis functions per DoF.
    pub fn new(n_basis: usize) -> Self {
        Self {
            dmp: with_basis(n_basis),
            cache: None,
        }
    }

    /// The exogenous min-jerk demonstration for `limits` over `duration`.
    fn demonstration(&self, limits: &Limits, duration: f64) -> Demonstration {
        let n = limits.n_dofs();
        let ns = (20 * self.dmp.n_basis).clamp(200, 20_000) + 1;
        let (mut pos, mut vel, mut acc) = (Vec::new(), Vec::new(), Vec::new());
        let times: Vec<f64> = (0..ns)
            .map(|k| duration * k as f64 / (ns - 1) as f64)
            .collect();
        for &t in &times {
            let (s, ds, dds) = min_jerk_phase(t, duration);
            let ks: Vec<_> = (0..n)
                .map(|i| to_joint(limits.centre(i), limits.half_range(i), -0.5 + s, ds, dds))
                .collect();
            pos.push(ks.iter().map(|k| k.y).collect());
            vel.push(ks.iter().map(|k| k.dy).collect());
            acc.push(ks.iter().map(|k| k.ddy).collect());
        }
        Demonstration {
            times,
            positions: pos,
            velocities: Some(vel),
            accelerations: Some(acc),
        }
    }

    fn primitive(
        &mut self,
        limits: &Limits,
        duration: f64,
        kin: Option<&KinematicLimits>,
    ) -> Result<&Primitive> {
        let hit = matches!(&self.cache, Some((l, d, k, _)) if l == limits && *d == duration && k.as_ref() == kin);
        if !hit {
            let demo = self.demonstration(limits, duration);
            let prim = Primitive::imitate(&self.dmp, &demo, Some(limits.clone()))?
                .with_kinematic_limits(kin.cloned())?;
            return Ok(&self
                .cache
                .insert((limits.clone(), duration, kin.cloned(), prim))
                .3);
        }
        match &self.cache {
            Some((_, _, _, p)) => Ok(p),
            None => unreachable!("a cache hit has a primitive"),
        }
    }
}

impl Planner for CdmpCachedPlanner {
    fn name(&self) -> &'static str {
        PlannerKind::CdmpCached.name()
    }

    fn integrator(&mut self, req: &PlanRequest<'_>) -> Result<Integrator> {
        self.primitive(req.limits, req.duration_s, req.kinematic)?
            .integrator_from(
                req.start,
                req.start_velocity,
                req.goal,
                Some(req.duration_s),
            )
    }

    fn plan(&mut self, req: &PlanRequest<'_>, coupling: &mut dyn Coupling) -> Result<Trajectory> {
        let prim = self.primitive(req.limits, req.duration_s, req.kinematic)?;
        roll_out(prim, req, coupling)
    }
}

/// Minimum-jerk motion in the exogenous space of the CDMP transform (Eq. 19-20, 27-29):
/// `xi(t) = xi_0 + (xi_g - xi_0) (10 r^3 - 15 r^4 + 6 r^5)`, `r = t / T`, mapped back through
/// `y = d tanh(xi) + o`. Bounded by construction, zero velocity and acceleration at both ends.
/// The fallback planner (`planner = "min_jerk"`).
#[derive(Debug, Clone, Copy, Default)]
pub struct MinJerkExogenous;

impl Planner for MinJerkExogenous {
    fn name(&self) -> &'static str {
        PlannerKind::MinJerk.name()
    }

    /// Ignores `coupling` (no dynamical system to couple). With kinematic limits the motion is
    /// time-scaled (velocities scale with `1/T`, accelerations with `1/T^2`) to the shortest
    /// duration `>= duration_s` that respects them.
    fn plan(&mut self, req: &PlanRequest<'_>, _coupling: &mut dyn Coupling) -> Result<Trajectory> {
        let duration = match req.kinematic {
            Some(k) => self.feasible_duration(req, k),
            None => req.duration_s,
        };
        self.sample(req, duration, req.dt_s)
    }
}

impl MinJerkExogenous {
    /// The shortest duration `>= duration_s` whose motion respects `k` (densely sampled, with a
    /// 2 % margin for the peaks between samples).
    fn feasible_duration(&self, req: &PlanRequest<'_>, k: &KinematicLimits) -> f64 {
        let probe = self
            .sample(req, req.duration_s, req.duration_s / 2000.0)
            .unwrap_or_default();
        let n = probe.n_dofs.max(1);
        let mut ratio = 1.0f64;
        for (j, (v, a)) in probe
            .velocities
            .iter()
            .zip(&probe.accelerations)
            .enumerate()
        {
            let i = j % n;
            ratio = ratio
                .max(v.abs() / k.v_max()[i])
                .max((a.abs() / k.a_max()[i]).sqrt());
        }
        if ratio > 1.0 {
            req.duration_s * ratio * 1.02
        } else {
            req.duration_s
        }
    }

    fn sample(&self, req: &PlanRequest<'_>, duration: f64, dt: f64) -> Result<Trajectory> {
        let n = req.limits.n_dofs();
        let times = sample_times(duration, dt);
        let lim = req.limits;
        let xi = |q: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|i| atanh_capped((q[i] - lim.centre(i)) / lim.half_range(i)))
                .collect()
        };
        let (x0, xg) = (xi(req.start), xi(req.goal));
        // the start velocity in exogenous space (dxi = v / J), continued by the quintic
        // h(r) = r - 6 r^3 + 8 r^4 - 3 r^5 (h'(0) = 1, every other end condition 0)
        let dx0: Vec<f64> = (0..n)
            .map(|i| {
                let v = req.start_velocity.map_or(0.0, |v| v[i]);
                if v == 0.0 {
                    return 0.0;
                }
                let (d, t) = (lim.half_range(i), ((x0[i]).clamp(-XI_MAX, XI_MAX)).tanh());
                v / (d * (1.0 - t * t)).max(jacobian_floor(d))
            })
            .collect();
        let mut plan = Trajectory {
            n_dofs: n,
            ..Default::default()
        };
        for &t in &times {
            let (s, ds, dds) = min_jerk_phase(t, duration);
            let (h, dh, ddh) = start_velocity_phase(t, duration);
            for i in 0..n {
                let dx = xg[i] - x0[i];
                let k = to_joint(
                    lim.centre(i),
                    lim.half_range(i),
                    x0[i] + dx * s + dx0[i] * h,
                    dx * ds + dx0[i] * dh,
                    dx * dds + dx0[i] * ddh,
                );
                plan.positions.push(k.y);
                plan.velocities.push(k.dy);
                plan.accelerations.push(k.ddy);
            }
        }
        plan.times = times;
        Ok(plan)
    }
}

#[cfg(test)]
mod tests;
