//! The planning seam of the node: what it asks the core for, and the core behind it.
//!
//! [`Planner`] turns (start, goal, limits, obstacles) into a bounded trajectory; [`GoalSolver`]
//! turns a Cartesian end-effector goal into a joint goal inside the limits (IK, from the
//! kinematics module). The node only talks to these two traits, so the core and the kinematics
//! plug in without touching the ROS code.

use cdmp::bounded::{atanh_capped, to_joint};
use cdmp::{Coupling, DmpConfig, Integrator, Limits, Primitive, RolloutOptions};

use super::validate::Obstacles;

/// One planning problem. Slices have length `n_dofs`; `start` and `goal` lie strictly inside
/// `limits` (checked by the node before).
#[derive(Debug, Clone, Copy)]
pub struct PlanRequest<'a> {
    /// Start positions [rad] (measured).
    pub start: &'a [f64],
    /// Goal positions [rad].
    pub goal: &'a [f64],
    /// Active CDMP limits.
    pub limits: &'a Limits,
    /// Duration of the motion [s].
    pub duration_s: f64,
    /// Period of the samples [s].
    pub dt_s: f64,
    /// Obstacles currently held by the node (for coupling terms).
    pub obstacles: &'a Obstacles,
}

impl PlanRequest<'_> {
    /// Integration substeps per sample: with obstacles (a coupling field may be active) plans
    /// integrate at [`MAX_INTEGRATION_DT_S`]; without, the uncoupled DMP is integrated at the
    /// sample period (non-stiff: `a_z dt / tau` is small), which keeps goal-to-trajectory latency low.
    pub fn substeps(&self) -> usize {
        if self.obstacles.is_empty() {
            1
        } else {
            substeps(self.dt_s)
        }
    }
}

/// Largest integration step of a plan [s], whatever its sample period: stiff coupling fields
/// (a strong obstacle field near a limit) integrated at a 10 ms sample period make the CDMP chatter
/// between its limits, which a controller cannot track (seen in the simulated reaching task).
pub const MAX_INTEGRATION_DT_S: f64 = 1e-3;

/// Integration substeps per sample for a sample period `dt_s` (at least 1).
pub fn substeps(dt_s: f64) -> usize {
    ((dt_s / MAX_INTEGRATION_DT_S) - 1e-9).ceil().max(1.0) as usize
}

/// Rolls `prim` out from the request's start to its goal over its duration, sampled at its
/// period and integrated in [`PlanRequest::substeps`] substeps per sample.
fn roll_out(
    prim: &Primitive,
    req: &PlanRequest<'_>,
    coupling: &mut dyn Coupling,
) -> Result<Plan, String> {
    let opts = RolloutOptions {
        dt: req.dt_s,
        duration: Some(req.duration_s),
        tau: Some(req.duration_s),
    };
    let tr = prim
        .rollout_substeps(req.start, req.goal, &opts, req.substeps(), coupling)
        .map_err(|e| e.to_string())?;
    Ok(Plan {
        times: tr.times,
        positions: tr.positions,
        velocities: tr.velocities,
        accelerations: tr.accelerations,
        n_dofs: tr.n_dofs,
    })
}

/// A planned trajectory: row-major samples (`times.len()` rows of `n_dofs`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plan {
    /// Sample times [s], from 0, strictly increasing.
    pub times: Vec<f64>,
    /// Positions [rad].
    pub positions: Vec<f64>,
    /// Velocities [rad/s].
    pub velocities: Vec<f64>,
    /// Accelerations [rad/s^2].
    pub accelerations: Vec<f64>,
    /// Number of degrees of freedom.
    pub n_dofs: usize,
}

/// Turns a planning problem into a bounded trajectory.
pub trait Planner {
    /// Short name for logs and status (`"cdmp"`, ...).
    fn name(&self) -> &'static str;
    /// Plans with the coupling term `coupling`; the error text goes to the status topic.
    fn plan(&mut self, req: &PlanRequest<'_>, coupling: &mut dyn Coupling) -> Result<Plan, String>;

    /// An integrator for the online mode (stepped in real time by the node), if this planner
    /// has one.
    fn integrator(&mut self, req: &PlanRequest<'_>) -> Result<Integrator, String> {
        let _ = req;
        Err(format!("planner '{}' has no online mode", self.name()))
    }
}

/// Sample times `0, dt, 2 dt, ..., duration` (the last one exactly `duration`).
pub fn sample_times(duration: f64, dt: f64) -> Vec<f64> {
    let n = (duration / dt).round().max(1.0) as usize;
    (0..=n).map(|k| duration * k as f64 / n as f64).collect()
}

/// The CDMP planner: a bounded primitive imitating the minimum-jerk straight joint-space line
/// from start to goal (the paper's initial policy), rolled out over the plan's duration with
/// `tau = duration`. Positions stay inside the active limits by construction (Eq. 19-20).
#[derive(Debug, Clone)]
pub struct CdmpPlanner {
    /// DMP parameters (number of basis functions from the node config, the rest [3]'s defaults).
    pub dmp: DmpConfig,
}

impl CdmpPlanner {
    /// A planner with `n_basis` basis functions per DoF.
    pub fn new(n_basis: usize) -> Self {
        Self {
            dmp: DmpConfig {
                n_basis,
                ..DmpConfig::default()
            },
        }
    }
}

impl CdmpPlanner {
    fn primitive(&self, req: &PlanRequest<'_>) -> Result<Primitive, String> {
        Primitive::min_jerk(
            &self.dmp,
            req.start,
            req.goal,
            req.duration_s,
            Some(req.limits.clone()),
        )
        .map_err(|e| e.to_string())
    }
}

impl Planner for CdmpPlanner {
    fn name(&self) -> &'static str {
        "cdmp"
    }

    fn integrator(&mut self, req: &PlanRequest<'_>) -> Result<Integrator, String> {
        self.primitive(req)?
            .integrator(req.start, req.goal, Some(req.duration_s))
            .map_err(|e| e.to_string())
    }

    fn plan(&mut self, req: &PlanRequest<'_>, coupling: &mut dyn Coupling) -> Result<Plan, String> {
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
    cache: Option<(Limits, f64, Primitive)>,
}

impl CdmpCachedPlanner {
    /// A planner with `n_basis` basis functions per DoF.
    pub fn new(n_basis: usize) -> Self {
        Self {
            dmp: DmpConfig {
                n_basis,
                ..DmpConfig::default()
            },
            cache: None,
        }
    }

    fn primitive(&mut self, limits: &Limits, duration: f64) -> Result<&Primitive, String> {
        let hit = matches!(&self.cache, Some((l, d, _)) if l == limits && *d == duration);
        if !hit {
            let n = limits.n_dofs();
            let ns = (20 * self.dmp.n_basis).clamp(200, 20_000) + 1;
            let (mut pos, mut vel, mut acc) = (Vec::new(), Vec::new(), Vec::new());
            let times: Vec<f64> = (0..ns)
                .map(|k| duration * k as f64 / (ns - 1) as f64)
                .collect();
            for &t in &times {
                let r = t / duration;
                let s = r * r * r * (10.0 - 15.0 * r + 6.0 * r * r);
                let ds = 30.0 * r * r * (1.0 - r) * (1.0 - r) / duration;
                let dds = 60.0 * r * (1.0 - r) * (1.0 - 2.0 * r) / (duration * duration);
                let ks: Vec<_> = (0..n)
                    .map(|i| to_joint(limits.centre(i), limits.half_range(i), -0.5 + s, ds, dds))
                    .collect();
                pos.push(ks.iter().map(|k| k.y).collect());
                vel.push(ks.iter().map(|k| k.dy).collect());
                acc.push(ks.iter().map(|k| k.ddy).collect());
            }
            let demo = cdmp::Demonstration {
                times,
                positions: pos,
                velocities: Some(vel),
                accelerations: Some(acc),
            };
            let prim = Primitive::imitate(&self.dmp, &demo, Some(limits.clone()))
                .map_err(|e| e.to_string())?;
            self.cache = Some((limits.clone(), duration, prim));
        }
        match &self.cache {
            Some((_, _, p)) => Ok(p),
            None => Err("no primitive".into()),
        }
    }
}

impl Planner for CdmpCachedPlanner {
    fn name(&self) -> &'static str {
        "cdmp_cached"
    }

    fn integrator(&mut self, req: &PlanRequest<'_>) -> Result<Integrator, String> {
        self.primitive(req.limits, req.duration_s)?
            .integrator(req.start, req.goal, Some(req.duration_s))
            .map_err(|e| e.to_string())
    }

    fn plan(&mut self, req: &PlanRequest<'_>, coupling: &mut dyn Coupling) -> Result<Plan, String> {
        let prim = self.primitive(req.limits, req.duration_s)?;
        roll_out(prim, req, coupling)
    }
}

/// Minimum-jerk motion in the exogenous space of the CDMP transform (Eq. 19-20, 27-29):
/// `xi(t) = xi_0 + (xi_g - xi_0) (10 r^3 - 15 r^4 + 6 r^5)`, `r = t / T`, mapped back through
/// `y = d tanh(xi) + o`. Bounded by construction, zero velocity and acceleration at both ends.
/// The fallback planner of the node (`planner = "min_jerk"`).
#[derive(Debug, Clone, Copy, Default)]
pub struct MinJerkExogenous;

impl Planner for MinJerkExogenous {
    fn name(&self) -> &'static str {
        "min_jerk"
    }

    /// Ignores `coupling` (no dynamical system to couple).
    fn plan(
        &mut self,
        req: &PlanRequest<'_>,
        _coupling: &mut dyn Coupling,
    ) -> Result<Plan, String> {
        let n = req.limits.n_dofs();
        let times = sample_times(req.duration_s, req.dt_s);
        let lim = req.limits;
        let xi = |q: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|i| atanh_capped((q[i] - lim.centre(i)) / lim.half_range(i)))
                .collect()
        };
        let (x0, xg) = (xi(req.start), xi(req.goal));
        let t_end = req.duration_s;
        let mut plan = Plan {
            n_dofs: n,
            ..Default::default()
        };
        for &t in &times {
            let r = (t / t_end).clamp(0.0, 1.0);
            let s = r * r * r * (10.0 - 15.0 * r + 6.0 * r * r);
            let ds = 30.0 * r * r * (1.0 - r) * (1.0 - r) / t_end;
            let dds = 60.0 * r * (1.0 - r) * (1.0 - 2.0 * r) / (t_end * t_end);
            for i in 0..n {
                let dx = xg[i] - x0[i];
                let k = to_joint(
                    lim.centre(i),
                    lim.half_range(i),
                    x0[i] + dx * s,
                    dx * ds,
                    dx * dds,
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

/// Builds the link coupling term (Eq. 8-12) of the online mode from the latest link distances.
pub trait LinkCouplingSource {
    /// The coupling for these distances and obstacles, or `None` when this build cannot compute
    /// one (no kinematics).
    fn coupling(
        &mut self,
        distances: &[super::validate::LinkDistanceSample],
        obstacles: &Obstacles,
    ) -> Option<Box<dyn Coupling>>;

    /// The link coupling of plan mode, from distances of a link model to `obstacles`
    /// (`None`: no model, or no obstacles).
    fn plan_coupling(&mut self, obstacles: &Obstacles) -> Option<Box<dyn Coupling>> {
        let _ = obstacles;
        None
    }

    /// Whether [`Self::plan_coupling`] has a link model to use.
    fn has_link_model(&self) -> bool {
        false
    }

    /// Facts about a planned trajectory for the status (`positions` row-major, `n` DoFs):
    /// end-effector position at the end, smallest link-obstacle distance of the link model.
    fn report(
        &mut self,
        positions: &[f64],
        n: usize,
        obstacles: &Obstacles,
    ) -> Vec<(String, String)> {
        let _ = (positions, n, obstacles);
        Vec::new()
    }
}

/// No link coupling (until the kinematics module supplies the link Jacobians).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoLinkCoupling;

impl LinkCouplingSource for NoLinkCoupling {
    fn coupling(
        &mut self,
        _: &[super::validate::LinkDistanceSample],
        _: &Obstacles,
    ) -> Option<Box<dyn Coupling>> {
        None
    }
}

/// Solves a Cartesian end-effector goal (world frame [m]) for a joint goal inside `limits`.
pub trait GoalSolver {
    /// Joint goal (length `n_dofs`) reaching `point` from `start`, or why not.
    fn solve(
        &mut self,
        point: [f64; 3],
        start: &[f64],
        limits: &Limits,
    ) -> Result<Vec<f64>, String>;
}

/// The robot's kinematic model as the node uses it: the chain of the active joints, the end
/// effector and the coupling strengths of `config/robot.toml`.
#[derive(Clone)]
pub struct Kinematics {
    chain: std::sync::Arc<cdmp::Chain>,
    end_effector_name: String,
    end_effector: cdmp::LinkId,
    coupling: cdmp::CouplingConfig,
    capsules: Vec<cdmp::coupling::LinkCapsule>,
    field_factor: f64,
}

impl Kinematics {
    /// Loads the robot config and its URDF; the chain's joints must be `joints`, in order.
    pub fn load(
        robot_toml: &std::path::Path,
        joints: &[String],
        capsules: &[super::config::CapsuleSection],
        field_factor: f64,
    ) -> anyhow::Result<Self> {
        use anyhow::Context as _;
        let cfg = cdmp::RobotConfig::from_file(robot_toml)
            .with_context(|| format!("kinematics.robot = {}", robot_toml.display()))?;
        // config/robot.toml sits in <repo>/config: paths in it are relative to <repo>
        let root = robot_toml
            .canonicalize()
            .ok()
            .and_then(|p| p.parent().and_then(|d| d.parent()).map(|d| d.to_path_buf()))
            .unwrap_or_else(|| std::path::PathBuf::from("."));
        let (_, chain) = cfg
            .load_chain(&root)
            .with_context(|| format!("loading the URDF of {}", robot_toml.display()))?;
        let names: Vec<&str> = chain.joint_names();
        if names != joints.iter().map(String::as_str).collect::<Vec<_>>() {
            anyhow::bail!(
                "the active joints of {} ({names:?}) differ from joints.names ({joints:?})",
                robot_toml.display()
            );
        }
        let end_effector = chain
            .link(&cfg.robot.end_effector)
            .with_context(|| format!("robot.end_effector = '{}'", cfg.robot.end_effector))?;
        let home = cfg.active_home();
        let capsules = capsules
            .iter()
            .enumerate()
            .map(|(i, c)| {
                cdmp::coupling::LinkCapsule::between_frames(
                    &chain, &home, &c.link, &c.from, &c.to, c.radius_m,
                )
                .with_context(|| format!("kinematics.capsules[{i}] (link '{}')", c.link))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(Self {
            chain: std::sync::Arc::new(chain),
            end_effector_name: cfg.robot.end_effector.clone(),
            end_effector,
            coupling: cfg.coupling,
            capsules,
            field_factor,
        })
    }

    /// The IK solver of Cartesian goals.
    pub fn ik(&self, tolerance: f64) -> IkSolver {
        IkSolver {
            kin: self.clone(),
            opts: cdmp::kinematics::IkOptions {
                tolerance,
                ..Default::default()
            },
        }
    }
}

/// IK of the end effector with the core's kinematics: a joint goal strictly inside the active
/// limits, searched from the measured start (posture preference).
pub struct IkSolver {
    kin: Kinematics,
    opts: cdmp::kinematics::IkOptions,
}

/// The link coupling of Eq. 8-12 from measured link distances (the bridge's
/// `/cdmp/link_distances`), with the constant field of `[coupling]` in `config/robot.toml`.
impl LinkCouplingSource for Kinematics {
    fn coupling(
        &mut self,
        distances: &[super::validate::LinkDistanceSample],
        _obstacles: &Obstacles,
    ) -> Option<Box<dyn Coupling>> {
        let measured: Vec<cdmp::coupling::LinkDistance> = distances
            .iter()
            .map(|d| cdmp::coupling::LinkDistance {
                link_name: d.link.clone(),
                obstacle_id: d.obstacle.clone(),
                distance: d.distance,
                point_on_link: d.point_on_link,
                point_on_link_local: d.point_on_link_local,
                point_on_obstacle: [0.0; 3],
                normal: d.normal,
            })
            .collect();
        let term = cdmp::coupling::LinkCoupling::new(
            self.chain.clone(),
            &self.end_effector_name,
            measured,
            self.coupling.link_potential(self.field_factor),
        )
        .ok()?;
        Some(Box::new(term))
    }

    fn has_link_model(&self) -> bool {
        !self.capsules.is_empty()
    }

    /// Capsules of the config against the obstacles as boxes (spheres and cylinders by their
    /// bounding boxes).
    fn plan_coupling(&mut self, obstacles: &Obstacles) -> Option<Box<dyn Coupling>> {
        if self.capsules.is_empty() || obstacles.is_empty() {
            return None;
        }
        let source = cdmp::coupling::ModelLinkDistances {
            capsules: self.capsules.clone(),
            obstacles: boxes(obstacles),
        };
        let term = cdmp::coupling::LinkCoupling::new(
            self.chain.clone(),
            &self.end_effector_name,
            source,
            self.coupling.link_potential(self.field_factor),
        )
        .ok()?;
        Some(Box::new(term))
    }

    fn report(
        &mut self,
        positions: &[f64],
        n: usize,
        obstacles: &Obstacles,
    ) -> Vec<(String, String)> {
        let mut out = Vec::new();
        if n == 0 || positions.len() < n {
            return out;
        }
        let last = &positions[positions.len() - n..];
        if let Ok(frames) = self.chain.forward(last) {
            let p = self
                .chain
                .link_pose(&frames, self.end_effector)
                .translation
                .vector;
            out.push((
                "ee_final".into(),
                format!("[{:.4}, {:.4}, {:.4}]", p.x, p.y, p.z),
            ));
        }
        if self.capsules.is_empty() || obstacles.is_empty() {
            return out;
        }
        let boxes = boxes(obstacles);
        let mut d = cdmp::coupling::LinkDistance::default();
        let (mut min_all, mut at_end) = (f64::INFINITY, f64::INFINITY);
        let rows = positions.len() / n;
        for (k, q) in positions.chunks_exact(n).enumerate() {
            let Ok(frames) = self.chain.forward(q) else {
                continue;
            };
            for c in &self.capsules {
                for (id, b) in &boxes {
                    cdmp::coupling::ModelLinkDistances::distance(
                        &self.chain,
                        &frames,
                        c,
                        id,
                        b,
                        &mut d,
                    );
                    min_all = min_all.min(d.distance);
                    if k + 1 == rows {
                        at_end = at_end.min(d.distance);
                    }
                }
            }
        }
        out.push(("link_distance_min_m".into(), format!("{min_all:.4}")));
        out.push(("link_distance_final_m".into(), format!("{at_end:.4}")));
        out
    }
}

/// The obstacles as boxes for the link model: spheres and cylinders by their bounding boxes.
fn boxes(obstacles: &Obstacles) -> Vec<(String, cdmp::kinematics::BoxObstacle)> {
    obstacles
        .iter()
        .filter_map(|(id, o)| {
            let half = match o.shape {
                super::validate::Shape::Box { size } => size.map(|v| 0.5 * v),
                super::validate::Shape::Sphere { radius } => [radius; 3],
                super::validate::Shape::Cylinder { radius, height } => {
                    [radius, radius, 0.5 * height]
                }
            };
            let [x, y, z, w] = o.orientation;
            let pose = nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(o.position[0], o.position[1], o.position[2]),
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
            );
            cdmp::kinematics::BoxObstacle::new(pose, nalgebra::Vector3::from(half))
                .ok()
                .map(|b| (id.clone(), b))
        })
        .collect()
}

impl GoalSolver for IkSolver {
    fn solve(
        &mut self,
        point: [f64; 3],
        start: &[f64],
        limits: &Limits,
    ) -> Result<Vec<f64>, String> {
        let target = nalgebra::Point3::new(point[0], point[1], point[2]);
        cdmp::kinematics::solve_position(
            &self.kin.chain,
            limits,
            self.kin.end_effector,
            &nalgebra::Point3::origin(),
            &target,
            start,
            &self.opts,
        )
        .map(|s| s.q)
        .map_err(|e| e.to_string())
    }
}

/// The solver used until the kinematics module (branch `kin`) is wired in: refuses, saying so.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoKinematics;

impl GoalSolver for NoKinematics {
    fn solve(&mut self, _: [f64; 3], _: &[f64], _: &Limits) -> Result<Vec<f64>, String> {
        Err("Cartesian goals need the kinematics module (IK), which this build does not include yet".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdmp::NoCoupling;

    #[test]
    fn plans_integrate_at_most_at_1ms() {
        assert_eq!(substeps(0.01), 10);
        assert_eq!(substeps(0.001), 1);
        assert_eq!(substeps(0.0005), 1);
        assert_eq!(substeps(0.0025), 3);
    }

    #[test]
    fn min_jerk_is_bounded_and_ends_at_rest() {
        let lim = Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).expect("valid");
        let obstacles = Obstacles::new();
        let req = PlanRequest {
            start: &[0.0, 0.1],
            goal: &[0.999, 1.99],
            limits: &lim,
            duration_s: 2.0,
            dt_s: 0.01,
            obstacles: &obstacles,
        };
        let p = MinJerkExogenous.plan(&req, &mut NoCoupling).expect("plans");
        assert_eq!(p.times.len(), 201);
        assert_eq!(*p.times.last().expect("non-empty"), 2.0);
        let last = p.positions.len() - 2;
        assert!((p.positions[last] - 0.999).abs() < 1e-9);
        assert!((p.positions[last + 1] - 1.99).abs() < 1e-9);
        assert!(p.velocities[last].abs() < 1e-12 && p.accelerations[last].abs() < 1e-9);
        for (k, q) in p.positions.iter().enumerate() {
            assert!(lim.contains(k % 2, *q), "sample {k}: {q}");
        }
    }

    #[test]
    fn cdmp_planner_reaches_the_goal_inside_the_limits() {
        let lim = Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).expect("valid");
        let obstacles = Obstacles::new();
        let req = PlanRequest {
            start: &[0.0, 0.1],
            goal: &[0.99, 1.99],
            limits: &lim,
            duration_s: 2.0,
            dt_s: 0.01,
            obstacles: &obstacles,
        };
        let p = CdmpPlanner::new(20)
            .plan(&req, &mut NoCoupling)
            .expect("plans");
        assert_eq!(p.times.len(), 201);
        let last = p.positions.len() - 2;
        assert!(
            (p.positions[last] - 0.99).abs() < 1e-3,
            "{}",
            p.positions[last]
        );
        assert!((p.positions[last + 1] - 1.99).abs() < 1e-3);
        assert!(p.velocities[last].abs() < 1e-2, "{}", p.velocities[last]);
        for (k, q) in p.positions.iter().enumerate() {
            assert!(lim.contains(k % 2, *q), "sample {k}: {q}");
        }
    }

    #[test]
    fn cached_planner_matches_the_exogenous_min_jerk() {
        let lim = Limits::new(vec![-1.0, 0.0], vec![1.0, 2.0]).expect("valid");
        let obstacles = Obstacles::new();
        let mut cached = CdmpCachedPlanner::new(20);
        for (start, goal) in [([0.0, 0.1], [0.99, 1.99]), ([0.5, 1.5], [-0.9, 0.2])] {
            let req = PlanRequest {
                start: &start,
                goal: &goal,
                limits: &lim,
                duration_s: 2.0,
                dt_s: 0.01,
                obstacles: &obstacles,
            };
            let a = cached.plan(&req, &mut NoCoupling).expect("plans");
            let b = MinJerkExogenous.plan(&req, &mut NoCoupling).expect("plans");
            let err = a
                .positions
                .iter()
                .zip(&b.positions)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-2, "{err}"); // the DMP reproduces the demonstration to ~1e-3 of its amplitude
            assert!(a
                .positions
                .iter()
                .enumerate()
                .all(|(k, q)| lim.contains(k % 2, *q)));
        }
    }

    #[test]
    fn sample_times_end_exactly() {
        let t = sample_times(2.0, 0.001);
        assert_eq!(t.len(), 2001);
        assert_eq!(t[2000], 2.0);
        assert!(t.windows(2).all(|w| w[1] > w[0]));
    }
}
