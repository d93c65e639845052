//! The robot arm as planning sees it: Cartesian goals through IK strictly inside the limits, and
//! the link coupling of Eq. 8-12 from measured or modelled link-obstacle distances.

use std::sync::Arc;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::obstacles::{obstacle_boxes, Obstacles};
use crate::coupling::{
    LinkCapsule, LinkCoupling, LinkDistance, ModelLinkDistances, PredictedLinkDistances,
};
use crate::kinematics::{solve_position, IkOptions};
use crate::{
    CdmpError, Chain, Coupling, CouplingConfig, KinematicLimits, Limits, LinkId, Result,
    RobotConfig, Trajectory,
};

/// A link modelled as a capsule between the origins of two frames (`[[kinematics.capsules]]`
/// of the node config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapsuleSpec {
    /// The link the capsule belongs to (its points are expressed in this link's frame).
    pub link: String,
    /// Frame at one end of the segment.
    pub from: String,
    /// Frame at the other end.
    pub to: String,
    /// Radius [m].
    pub radius_m: f64,
}

/// Solves a Cartesian end-effector goal (world frame [m]) for a joint goal inside `limits`.
pub trait GoalSolver {
    /// Joint goal (length `n_dofs`) reaching `point` from `start`, or why not.
    fn solve(&mut self, point: [f64; 3], start: &[f64], limits: &Limits) -> Result<Vec<f64>>;
}

/// Measured link distances (a simulator's or a sensor's) and what is known of the state they
/// were measured at.
#[derive(Debug, Clone, Copy)]
pub struct MeasuredDistances<'a> {
    /// The measurements.
    pub distances: &'a [LinkDistance],
    /// The joint positions at the instant of the measurement, when known (same stamp).
    pub joint_positions: Option<&'a [f64]>,
    /// Carry the distances to the integrated configuration to first order
    /// ([`PredictedLinkDistances`]); `false`: use them as measured (stale by the loop's latency).
    pub predict: bool,
    /// [`LinkCoupling::normal_damping`] of the term [1/s] (0: the paper's field).
    pub normal_damping: f64,
    /// [`LinkCoupling::damping_margin`] [m].
    pub damping_margin: f64,
}

/// Builds link coupling terms (Eq. 8-12).
pub trait LinkCouplingSource {
    /// The coupling for `measured` distances, or `None` when this source has no kinematics to
    /// map them.
    fn coupling(&mut self, measured: MeasuredDistances<'_>) -> Option<Box<dyn Coupling + Send>>;

    /// The link coupling of plan mode, from distances of a link model to `obstacles`
    /// (`None`: no model, or no obstacles).
    fn plan_coupling(&mut self, obstacles: &Obstacles) -> Option<Box<dyn Coupling + Send>> {
        let _ = obstacles;
        None
    }

    /// Whether [`Self::plan_coupling`] has a link model to use.
    fn has_link_model(&self) -> bool {
        false
    }

    /// Facts about a planned trajectory for a status report.
    fn report(&mut self, trajectory: &Trajectory, obstacles: &Obstacles) -> PlanReport {
        let _ = (trajectory, obstacles);
        PlanReport::default()
    }
}

/// Facts about a planned trajectory (for the node's status).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanReport {
    /// End-effector position at the last sample [m, world].
    pub ee_final: Option<[f64; 3]>,
    /// Smallest link-obstacle distance of the link model along the trajectory [m].
    pub link_distance_min_m: Option<f64>,
    /// ... at the last sample [m].
    pub link_distance_final_m: Option<f64>,
}

/// No link coupling (a robot without a kinematic model).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoLinkCoupling;

impl LinkCouplingSource for NoLinkCoupling {
    fn coupling(&mut self, _: MeasuredDistances<'_>) -> Option<Box<dyn Coupling + Send>> {
        None
    }
}

/// The robot's kinematic model as planning uses it: the chain of the active joints, the end
/// effector, the coupling strengths of the robot config and the capsule models of links.
#[derive(Clone)]
pub struct ArmModel {
    chain: Arc<Chain>,
    end_effector_name: String,
    end_effector: LinkId,
    coupling: CouplingConfig,
    capsules: Vec<LinkCapsule>,
    field_factor: f64,
    kinematic: Option<KinematicLimits>,
}

impl ArmModel {
    /// The model of `cfg`'s arm on its loaded `chain`, whose joints must be `joints` in order;
    /// link fields scaled by `field_factor`.
    ///
    /// # Errors
    /// [`CdmpError::InvalidModel`] when the chain's joints differ from `joints`;
    /// [`CdmpError::UnknownName`] for an unknown end effector or capsule frame.
    pub fn new(
        cfg: &RobotConfig,
        chain: Chain,
        joints: &[String],
        capsules: &[CapsuleSpec],
        field_factor: f64,
    ) -> Result<Self> {
        let names: Vec<&str> = chain.joint_names();
        if names != joints.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(CdmpError::InvalidModel {
                source_name: "robot config".into(),
                reason: format!(
                    "the active joints of the chain ({names:?}) differ from joints.names ({joints:?})"
                ),
            });
        }
        let end_effector = chain.link(&cfg.robot.end_effector)?;
        let kinematic = cfg.active_kinematic_limits(&chain)?;
        let home = cfg.active_home();
        let capsules = capsules
            .iter()
            .enumerate()
            .map(|(i, c)| {
                LinkCapsule::between_frames(&chain, &home, &c.link, &c.from, &c.to, c.radius_m)
                    .map_err(|e| CdmpError::InvalidModel {
                        source_name: format!("kinematics.capsules[{i}] (link '{}')", c.link),
                        reason: e.to_string(),
                    })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            chain: Arc::new(chain),
            end_effector_name: cfg.robot.end_effector.clone(),
            end_effector,
            coupling: cfg.coupling,
            capsules,
            field_factor,
            kinematic,
        })
    }

    /// The same model with link fields scaled by `factor` (finite, >= 0) instead.
    ///
    /// # Errors
    /// [`CdmpError::InvalidParameter`] for a negative or non-finite factor.
    pub fn with_field_factor(mut self, factor: f64) -> Result<Self> {
        if !(factor.is_finite() && factor >= 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: "link_field_factor".into(),
                value: factor,
                reason: "must be finite and >= 0".into(),
            });
        }
        self.field_factor = factor;
        Ok(self)
    }

    /// The velocity and acceleration limits of the robot config's `[kinematic_limits]`.
    pub fn kinematic_limits(&self) -> Option<&KinematicLimits> {
        self.kinematic.as_ref()
    }

    /// The chain of the active joints.
    pub fn chain(&self) -> &Arc<Chain> {
        &self.chain
    }

    /// The IK solver of Cartesian goals with a position `tolerance` [m].
    pub fn ik(&self, tolerance: f64) -> IkSolver {
        IkSolver {
            arm: self.clone(),
            opts: IkOptions {
                tolerance,
                ..Default::default()
            },
        }
    }

    /// The end-effector position [m, world] at joint positions `q`.
    pub fn end_effector_position(&self, q: &[f64]) -> Result<[f64; 3]> {
        let frames = self.chain.forward(q)?;
        let p = self
            .chain
            .link_pose(&frames, self.end_effector)
            .translation
            .vector;
        Ok([p.x, p.y, p.z])
    }

    fn link_coupling<S>(&self, source: S, damping: (f64, f64)) -> Option<Box<dyn Coupling + Send>>
    where
        S: crate::coupling::LinkDistanceSource + Send + 'static,
    {
        let term = LinkCoupling::new(
            self.chain.clone(),
            &self.end_effector_name,
            source,
            self.coupling.link_potential(self.field_factor),
        )
        .ok()?
        .with_normal_damping(damping.0, damping.1);
        Some(Box::new(term))
    }
}

/// The link coupling of Eq. 8-12 from measured link distances (a simulator's, carried to the
/// integrated configuration when asked), or from the
/// capsule model against the obstacles, with the constant field of `[coupling]` in the robot
/// config.
impl LinkCouplingSource for ArmModel {
    fn coupling(&mut self, measured: MeasuredDistances<'_>) -> Option<Box<dyn Coupling + Send>> {
        if measured.predict {
            let source = PredictedLinkDistances::new(
                &self.chain,
                measured.distances.to_vec(),
                measured.joint_positions,
            );
            self.link_coupling(source, (measured.normal_damping, measured.damping_margin))
        } else {
            let damping = (measured.normal_damping, measured.damping_margin);
            self.link_coupling(measured.distances.to_vec(), damping)
        }
    }

    fn has_link_model(&self) -> bool {
        !self.capsules.is_empty()
    }

    /// Capsules of the config against the obstacles as boxes (spheres and cylinders by their
    /// bounding boxes).
    fn plan_coupling(&mut self, obstacles: &Obstacles) -> Option<Box<dyn Coupling + Send>> {
        if self.capsules.is_empty() || obstacles.is_empty() {
            return None;
        }
        self.link_coupling(
            ModelLinkDistances {
                capsules: self.capsules.clone(),
                obstacles: obstacle_boxes(obstacles),
            },
            (0.0, 0.0),
        )
    }

    fn report(&mut self, trajectory: &Trajectory, obstacles: &Obstacles) -> PlanReport {
        let mut out = PlanReport::default();
        let n = trajectory.n_dofs;
        if n == 0 || trajectory.positions.len() < n {
            return out;
        }
        let last = &trajectory.positions[trajectory.positions.len() - n..];
        out.ee_final = self.end_effector_position(last).ok();
        if self.capsules.is_empty() || obstacles.is_empty() {
            return out;
        }
        let boxes = obstacle_boxes(obstacles);
        let mut d = LinkDistance::default();
        let (mut min_all, mut at_end) = (f64::INFINITY, f64::INFINITY);
        let rows = trajectory.positions.len() / n;
        for (k, q) in trajectory.positions.chunks_exact(n).enumerate() {
            let Ok(frames) = self.chain.forward(q) else {
                continue;
            };
            for c in &self.capsules {
                for (id, b) in &boxes {
                    ModelLinkDistances::distance(&self.chain, &frames, c, id, b, &mut d);
                    min_all = min_all.min(d.distance);
                    if k + 1 == rows {
                        at_end = at_end.min(d.distance);
                    }
                }
            }
        }
        out.link_distance_min_m = Some(min_all);
        out.link_distance_final_m = Some(at_end);
        out
    }
}

/// IK of the end effector: a joint goal strictly inside the active limits, searched from the
/// measured start (posture preference).
pub struct IkSolver {
    arm: ArmModel,
    opts: IkOptions,
}

impl GoalSolver for IkSolver {
    fn solve(&mut self, point: [f64; 3], start: &[f64], limits: &Limits) -> Result<Vec<f64>> {
        let target = Point3::new(point[0], point[1], point[2]);
        solve_position(
            &self.arm.chain,
            limits,
            self.arm.end_effector,
            &Point3::origin(),
            &target,
            start,
            &self.opts,
        )
        .map(|s| s.q)
    }
}
