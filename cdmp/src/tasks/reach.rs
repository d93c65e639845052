//! Reaching with link avoidance (paper IV-B, Fig. 4a-b) on the kinematic model alone.
//!
//! 1. The end-effector goal (`[reaching] goal_ee` of `config/scenes.toml`) is solved to a joint
//!    goal strictly inside the limits ([`crate::kinematics::solve_position`], from home).
//! 2. A CDMP imitates a minimum-jerk joint path from home to that goal; a plain DMP imitates the
//!    same path.
//! 3. A board (thin box, the scene's 12 x 12 x 1 cm) is placed at the final pose of the upper-arm
//!    link by the project's one placement rule ([`place_board`], shared with the simulator's
//!    `sim_bridge.scenegen`) so that the upper arm's capsule model penetrates it by `penetration`
//!    (paper: 1.37 cm), or a given board is used.
//! 4. Rollouts: without coupling (the final pose collides), with the link coupling of Eq. 12 and
//!    the constant field (clear, end effector still near the goal), and with the field
//!    `strong_factor` times stronger for a CDMP and for a plain DMP (only the DMP leaves the
//!    limits).

use std::sync::Arc;

use nalgebra::{
    Isometry3, Matrix3, Point3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3,
};
use serde::{Deserialize, Serialize};

use crate::coupling::{DistancePotential, LinkCapsule, LinkCoupling, ModelLinkDistances};
use crate::kinematics::{solve_position, BoxObstacle, Damping, IkOptions};
use crate::{
    CdmpError, Chain, DmpConfig, KinematicLimits, Limits, LinkId, NoCoupling, Primitive, Result,
    RobotConfig, RolloutOptions, Trajectory,
};

/// The `[reaching]` scene of `config/scenes.toml` as the reaching task reads it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ReachScene {
    /// End-effector goal [m, world].
    pub goal_ee: [f64; 3],
}

#[derive(Deserialize)]
struct ScenesFile {
    reaching: ReachScene,
}

impl ReachScene {
    /// Parses the `[reaching]` table of a scenes file's text.
    ///
    /// # Errors
    /// [`CdmpError::InvalidModel`] naming `source_name` when the text is not a scenes file with a
    /// `[reaching]` table and a finite `goal_ee`.
    pub fn parse(text: &str, source_name: &str) -> Result<Self> {
        let f: ScenesFile = toml::from_str(text).map_err(|e| CdmpError::InvalidModel {
            source_name: source_name.to_string(),
            reason: e.to_string(),
        })?;
        crate::check_finite("reaching.goal_ee", &f.reaching.goal_ee)?;
        Ok(f.reaching)
    }
}

/// A board given from outside: centre [m], orientation quaternion `(x, y, z, w)` and full extents
/// [m] (as `visualization_msgs/Marker.scale`; its thinnest axis is the normal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardSpec {
    /// Centre [m, world].
    pub centre: [f64; 3],
    /// Orientation `(x, y, z, w)`.
    pub orientation: [f64; 4],
    /// Full extents [m].
    pub size: [f64; 3],
}

/// Settings of the reaching task.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachSettings {
    /// End-effector goal [m].
    pub goal: [f64; 3],
    /// Penetration of the upper arm into the board at the uncoupled final pose [m].
    pub penetration: f64,
    /// Radius of the capsule model of the upper arm [m].
    pub radius: f64,
    /// Duration of the motion [s].
    pub duration: f64,
    /// Extra time after the motion, to let it settle [s].
    pub settle: f64,
    /// Strength of the constant link field [m/s^2] (`None`: `[coupling] link_strength`).
    pub strength: Option<f64>,
    /// Influence distance of the link field [m] (`None`: `[coupling] link_influence_m`).
    pub influence: Option<f64>,
    /// Factor of the "very strong" field (`None`: `[coupling] strong_factor`).
    pub strong_factor: Option<f64>,
    /// Integration step [s].
    pub dt: f64,
    /// A given board instead of the placed one.
    pub board: Option<BoardSpec>,
}

impl ReachSettings {
    /// The paper's set-up for the goal `goal`: 1.37 cm penetration, capsule of 3 cm, 2 s + 1 s,
    /// fields of the robot config, 1 ms steps, a placed board.
    pub fn paper(goal: [f64; 3]) -> Self {
        Self {
            goal,
            penetration: 0.0137,
            radius: 0.03,
            duration: 2.0,
            settle: 1.0,
            strength: None,
            influence: None,
            strong_factor: None,
            dt: 1e-3,
            board: None,
        }
    }
}

/// The numbers of the reaching task (`summary.json` of `cdmp reach-model`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReachSummary {
    /// End-effector goal [m].
    pub goal_m: [f64; 3],
    /// Joint goal from IK [rad].
    pub ik_q_rad: Vec<f64>,
    /// IK residual [m].
    pub ik_residual_m: f64,
    /// Active joints.
    pub joints: Vec<String>,
    /// Board centre [m].
    pub board_centre_m: [f64; 3],
    /// Board half extents [m].
    pub board_half_extents_m: [f64; 3],
    /// Board normal (towards the arm).
    pub board_normal: [f64; 3],
    /// Capsule radius [m].
    pub capsule_radius_m: f64,
    /// Link field strength [m/s^2].
    pub link_strength_m_s2: f64,
    /// Link field influence distance [m].
    pub link_influence_m: f64,
    /// Factor of the strong field.
    pub strong_factor: f64,
    /// Duration of the rollouts [s].
    pub duration_s: f64,
    /// Link-board distance at the final pose without coupling [m] (paper: -0.0137).
    pub distance_without_m: f64,
    /// ... with the link coupling [m] (paper: +0.0103).
    pub distance_with_m: f64,
    /// Smallest distance along the coupled motion after the field first acts [m].
    pub min_distance_with_m: f64,
    /// Final end-effector position with coupling [m] (paper: (0.354, 0.083, 0.848)).
    pub ee_final_with_m: [f64; 3],
    /// |final end effector - goal| with coupling [m].
    pub ee_error_m: f64,
    /// ... without coupling [m].
    pub ee_error_without_m: f64,
    /// Samples outside the limits, field x strong_factor, CDMP.
    pub strong_field_cdmp_violations: usize,
    /// Samples outside the limits, field x strong_factor, plain DMP.
    pub strong_field_dmp_violations: usize,
    /// Largest excursion beyond a limit of the plain DMP [rad].
    pub strong_field_dmp_max_excess_rad: f64,
    /// Smallest distance to a limit left by the CDMP [rad].
    pub strong_field_cdmp_min_margin_rad: f64,
    /// Samples per rollout.
    pub n_samples: usize,
    /// Largest `|dq| / v_max` of the strong-field CDMP (`None` without kinematic limits; <= 1).
    pub strong_field_max_velocity_ratio: Option<f64>,
    /// Largest `|ddq| / a_max` of the strong-field CDMP (`None` without kinematic limits).
    pub strong_field_max_acceleration_ratio: Option<f64>,
    /// Integration steps of the strong-field CDMP that the kinematic limits changed.
    pub strong_field_limited_steps: u64,
    /// Largest `|dq| / v_max` of the strong-field plain DMP (the unbounded control).
    pub strong_field_dmp_max_velocity_ratio: Option<f64>,
}

/// Everything the reaching task computes: the summary, the four rollouts and the distances.
#[derive(Debug, Clone)]
pub struct ReachOutcome {
    /// The numbers.
    pub summary: ReachSummary,
    /// Active CDMP limits.
    pub limits: Limits,
    /// CDMP without coupling.
    pub without: Trajectory,
    /// CDMP with the link coupling.
    pub with: Trajectory,
    /// CDMP with the field x `strong_factor`.
    pub strong_cdmp: Trajectory,
    /// Plain DMP with the field x `strong_factor`.
    pub strong_dmp: Trajectory,
    /// Link-board distance along `without` [m].
    pub distance_without: Vec<f64>,
    /// ... along `with` [m].
    pub distance_with: Vec<f64>,
    /// ... along `strong_cdmp` [m].
    pub distance_strong: Vec<f64>,
    /// The velocity and acceleration limits of the CDMP, if any.
    pub kinematic: Option<KinematicLimits>,
}

/// Largest `|v| / v_max` and `|a| / a_max` along `tr`.
pub fn kinematic_ratios(tr: &Trajectory, k: &KinematicLimits) -> (f64, f64) {
    let n = tr.n_dofs.max(1);
    let (mut rv, mut ra) = (0.0f64, 0.0f64);
    for (j, (v, a)) in tr.velocities.iter().zip(&tr.accelerations).enumerate() {
        rv = rv.max(v.abs() / k.v_max()[j % n]);
        ra = ra.max(a.abs() / k.a_max()[j % n]);
    }
    (rv, ra)
}

/// The board of the reaching task and the upper-arm capsule it is placed against.
#[derive(Debug, Clone)]
pub struct PlacedBoard {
    /// The board.
    pub board: BoxObstacle,
    /// Centre [m].
    pub centre: Point3<f64>,
    /// Half extents [m].
    pub half: Vector3<f64>,
    /// Unit normal from the board towards the arm.
    pub normal: Vector3<f64>,
}

/// Full extents of the reaching board [m]: the board of `[[reaching.obstacles]]` in
/// `config/scenes.toml` (12 x 12 x 1 cm).
pub const BOARD_SIZE: [f64; 3] = [0.12, 0.12, 0.01];

/// Places the reaching board at the final pose `q_goal` of the upper arm's `capsule`, by the
/// project's one placement rule (also `sim_bridge.scenegen.reaching_board`, which applies it to
/// pybullet's link hull and generates the board of `config/scenes.toml`):
///
/// 1. the arm's axis is the capsule's segment at `q_goal`, its middle `mid` (and `mid_home` at
///    `home`);
/// 2. the board normal (from the board towards the arm) is the part of `mid_home - mid`
///    perpendicular to the axis: the arm moves into the board and collides at the end;
/// 3. the board frame has z along the normal and x along the axis, full extents
///    [`BOARD_SIZE`], centred on the normal through `mid`;
/// 4. it is moved along the normal until the link geometry (here the capsule) penetrates it by
///    `penetration`.
///
/// # Errors
/// Forward kinematics or box construction errors.
pub fn place_board(
    chain: &Chain,
    capsule: &LinkCapsule,
    q_goal: &[f64],
    home: &[f64],
    penetration: f64,
) -> Result<PlacedBoard> {
    let frames = chain.forward(q_goal)?;
    let pose = chain.link_pose(&frames, capsule.link);
    let (a, b) = (pose * capsule.a, pose * capsule.b);
    let axis = (b - a).normalize();
    let mid = Point3::from((a.coords + b.coords) * 0.5);
    let frames_home = chain.forward(home)?;
    let pose_home = chain.link_pose(&frames_home, capsule.link);
    let mid_home =
        Point3::from(((pose_home * capsule.a).coords + (pose_home * capsule.b).coords) * 0.5);
    let back = mid_home - mid;
    let back_perp = back - axis * axis.dot(&back);
    let normal = if back_perp.norm() > 1e-6 {
        back_perp.normalize()
    } else {
        axis.cross(&Vector3::z()).normalize()
    };
    let half = Vector3::from(BOARD_SIZE) * 0.5;
    let centre = mid - normal * (capsule.radius - penetration + half.z);
    // board frame: z along the normal, x along the arm axis
    let y_axis = normal.cross(&axis);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[axis, y_axis, normal]));
    let board = BoxObstacle::new(
        Isometry3::from_parts(
            Translation3::from(centre.coords),
            UnitQuaternion::from_rotation_matrix(&rot),
        ),
        half,
    )?;
    Ok(PlacedBoard {
        board,
        centre,
        half,
        normal,
    })
}

/// A given board, its normal along its thinnest axis, signed towards the capsule's middle at
/// `q_goal`.
fn given_board(
    chain: &Chain,
    capsule: &LinkCapsule,
    q_goal: &[f64],
    b: &BoardSpec,
) -> Result<PlacedBoard> {
    let all: Vec<f64> = b
        .centre
        .iter()
        .chain(&b.orientation)
        .chain(&b.size)
        .copied()
        .collect();
    crate::check_finite("board", &all)?;
    let frames = chain.forward(q_goal)?;
    let pose = chain.link_pose(&frames, capsule.link);
    let mid = Point3::from(((pose * capsule.a).coords + (pose * capsule.b).coords) * 0.5);
    let [x, y, z, w] = b.orientation;
    let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
    let half = Vector3::from(b.size) * 0.5;
    let axis_n = q * Vector3::ith(half.imin(), 1.0);
    let c = Point3::from(b.centre);
    let normal = if (mid - c).dot(&axis_n) >= 0.0 {
        axis_n
    } else {
        -axis_n
    };
    Ok(PlacedBoard {
        board: BoxObstacle::new(Isometry3::from_parts(Translation3::from(c.coords), q), half)?,
        centre: c,
        half,
        normal,
    })
}

/// Distance of the (single) capsule to the (single) board along a trajectory.
fn distances(chain: &Chain, src: &ModelLinkDistances, tr: &Trajectory) -> Result<Vec<f64>> {
    let mut frames = chain.frames();
    let mut d = Vec::with_capacity(tr.len());
    let mut out = crate::coupling::LinkDistance::default();
    let (cap, (id, board)) = (&src.capsules[0], &src.obstacles[0]);
    for k in 0..tr.len() {
        chain.update(tr.position(k), &mut frames)?;
        ModelLinkDistances::distance(chain, &frames, cap, id, board, &mut out);
        d.push(out.distance);
    }
    Ok(d)
}

fn ee_path(chain: &Chain, ee: LinkId, tr: &Trajectory) -> Result<Vec<Vector3<f64>>> {
    let mut frames = chain.frames();
    let mut p = Vec::with_capacity(tr.len());
    for k in 0..tr.len() {
        chain.update(tr.position(k), &mut frames)?;
        p.push(chain.link_pose(&frames, ee).translation.vector);
    }
    Ok(p)
}

/// Largest excursion beyond a limit and smallest margin inside them along `tr` [rad].
pub fn limit_excess(limits: &Limits, tr: &Trajectory) -> (f64, f64) {
    let (mut worst_excess, mut min_margin) = (0.0f64, f64::INFINITY);
    for k in 0..tr.len() {
        for (i, &q) in tr.position(k).iter().enumerate() {
            let (l, u) = (limits.lower()[i], limits.upper()[i]);
            worst_excess = worst_excess.max(l - q).max(q - u);
            min_margin = min_margin.min(q - l).min(u - q);
        }
    }
    (worst_excess, min_margin)
}

fn check_settings(s: &ReachSettings) -> Result<()> {
    crate::check_finite("goal", &s.goal)?;
    let positive = [("radius", s.radius), ("duration", s.duration), ("dt", s.dt)];
    for (field, value) in positive {
        if !(value.is_finite() && value > 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: field.into(),
                value,
                reason: "must be finite and > 0".into(),
            });
        }
    }
    for (field, value) in [("settle", s.settle), ("penetration", s.penetration)] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: field.into(),
                value,
                reason: "must be finite and >= 0".into(),
            });
        }
    }
    Ok(())
}

/// Runs the reaching task on `chain` (the active joints of `cfg`).
///
/// # Errors
/// Invalid settings (named), an unreachable goal, or a kinematics error.
pub fn run(cfg: &RobotConfig, chain: Arc<Chain>, s: &ReachSettings) -> Result<ReachOutcome> {
    check_settings(s)?;
    let limits = cfg.active_limits(&chain)?;
    let home = cfg.active_home();
    let ee = chain.link(&cfg.robot.end_effector)?;
    let goal = Point3::from(s.goal);

    // 1. joint goal
    let sol = solve_position(
        &chain,
        &limits,
        ee,
        &Point3::origin(),
        &goal,
        &home,
        &IkOptions::default(),
    )?;
    let q_goal = sol.q.clone();

    // 2. primitives: the same minimum-jerk demonstration, bounded and plain
    let dmp_cfg = DmpConfig::default();
    // the CDMP respects the robot's velocity and acceleration limits too (robot config's
    // [kinematic_limits], if any); the plain DMP is the unbounded control
    let cdmp_prim =
        Primitive::min_jerk(&dmp_cfg, &home, &q_goal, s.duration, Some(limits.clone()))?
            .with_kinematic_limits(cfg.active_kinematic_limits(&chain)?)?;
    let dmp_prim = Primitive::min_jerk(&dmp_cfg, &home, &q_goal, s.duration, None)?;
    let opts = RolloutOptions {
        dt: s.dt,
        duration: Some(s.duration + s.settle),
        tau: None,
    };

    // 3. the board at the final pose of the upper arm
    let side = if cfg.robot.end_effector.starts_with("r_") {
        "r"
    } else {
        "l"
    };
    let capsule = LinkCapsule::between_frames(
        &chain,
        &q_goal,
        &format!("{side}_upper_arm"),
        &format!("{side}_shoulder_3"),
        &format!("{side}_elbow_1"),
        s.radius,
    )?;
    let placed = match &s.board {
        None => place_board(&chain, &capsule, &q_goal, &home, s.penetration)?,
        Some(b) => given_board(&chain, &capsule, &q_goal, b)?,
    };
    let src = ModelLinkDistances {
        capsules: vec![capsule],
        obstacles: vec![("board/0".into(), placed.board)],
    };

    // 4. rollouts
    let strength = s.strength.unwrap_or(cfg.coupling.link_strength);
    let influence = s.influence.unwrap_or(cfg.coupling.link_influence_m);
    let potential = DistancePotential::Constant {
        strength,
        influence,
    };
    let strong_factor = s.strong_factor.unwrap_or(cfg.coupling.strong_factor);
    if !(strong_factor.is_finite() && strong_factor >= 0.0) {
        return Err(CdmpError::InvalidParameter {
            field: "strong_factor".into(),
            value: strong_factor,
            reason: "must be finite and >= 0".into(),
        });
    }
    let link = |p: DistancePotential| {
        LinkCoupling::new(chain.clone(), &cfg.robot.end_effector, src.clone(), p)
    };
    let without = cdmp_prim.rollout(&home, &q_goal, &opts, &mut NoCoupling)?;
    let mut coupled = link(potential)?;
    coupled.damping = Damping::default();
    let with = cdmp_prim.rollout(&home, &q_goal, &opts, &mut coupled)?;
    let strong = potential.scaled(strong_factor);
    let strong_cdmp = cdmp_prim.rollout(&home, &q_goal, &opts, &mut link(strong)?)?;
    let strong_dmp = dmp_prim.rollout(&home, &q_goal, &opts, &mut link(strong)?)?;

    let ik = (sol.q, sol.residual_m);
    let fields = (strength, influence, strong_factor);
    let rollouts = [without, with, strong_cdmp, strong_dmp];
    outcome(cfg, &chain, &src, s, &placed, ik, fields, limits, rollouts)
}

/// The distances, end-effector errors and limit statistics of the four rollouts
/// (`[without, with, strong CDMP, strong DMP]`).
#[allow(clippy::too_many_arguments)]
fn outcome(
    cfg: &RobotConfig,
    chain: &Chain,
    src: &ModelLinkDistances,
    s: &ReachSettings,
    placed: &PlacedBoard,
    (q_goal, residual_m): (Vec<f64>, f64),
    (strength, influence, strong_factor): (f64, f64, f64),
    limits: Limits,
    [without, with, strong_cdmp, strong_dmp]: [Trajectory; 4],
) -> Result<ReachOutcome> {
    let ee = chain.link(&cfg.robot.end_effector)?;
    let goal = Point3::from(s.goal);
    let kin_limits = cfg.active_kinematic_limits(chain)?;
    let kin = kin_limits.as_ref();
    let distance_without = distances(chain, src, &without)?;
    let distance_with = distances(chain, src, &with)?;
    let distance_strong = distances(chain, src, &strong_cdmp)?;
    let ee_with = ee_path(chain, ee, &with)?;
    let ee_without = ee_path(chain, ee, &without)?;
    let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
    let first_active = distance_with
        .iter()
        .position(|&d| d < influence)
        .unwrap_or(0);
    let min_with = distance_with[first_active..]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let ee_final = ee_with.last().copied().unwrap_or_else(Vector3::zeros);
    let (dmp_excess, _) = limit_excess(&limits, &strong_dmp);
    let (_, cdmp_margin) = limit_excess(&limits, &strong_cdmp);
    let summary = ReachSummary {
        goal_m: s.goal,
        ik_q_rad: q_goal,
        ik_residual_m: residual_m,
        joints: chain.joint_names().iter().map(|s| s.to_string()).collect(),
        board_centre_m: placed.centre.coords.into(),
        board_half_extents_m: placed.half.into(),
        board_normal: placed.normal.into(),
        capsule_radius_m: s.radius,
        link_strength_m_s2: strength,
        link_influence_m: influence,
        strong_factor,
        duration_s: s.duration + s.settle,
        distance_without_m: last(&distance_without),
        distance_with_m: last(&distance_with),
        min_distance_with_m: min_with,
        ee_final_with_m: ee_final.into(),
        ee_error_m: (ee_final - goal.coords).norm(),
        ee_error_without_m: (ee_without.last().copied().unwrap_or_else(Vector3::zeros)
            - goal.coords)
            .norm(),
        strong_field_cdmp_violations: strong_cdmp.limit_violations(&limits),
        strong_field_dmp_violations: strong_dmp.limit_violations(&limits),
        strong_field_dmp_max_excess_rad: dmp_excess,
        strong_field_cdmp_min_margin_rad: cdmp_margin,
        n_samples: with.len(),
        strong_field_max_velocity_ratio: kin.map(|k| kinematic_ratios(&strong_cdmp, k).0),
        strong_field_max_acceleration_ratio: kin.map(|k| kinematic_ratios(&strong_cdmp, k).1),
        strong_field_limited_steps: strong_cdmp.bound_activity.limited_steps,
        strong_field_dmp_max_velocity_ratio: kin.map(|k| kinematic_ratios(&strong_dmp, k).0),
    };
    Ok(ReachOutcome {
        summary,
        limits,
        without,
        with,
        strong_cdmp,
        strong_dmp,
        distance_without,
        distance_with,
        distance_strong,
        kinematic: kin.cloned(),
    })
}
