//! `cdmp reach-model`: the reaching task with link avoidance (paper IV-B, Fig. 4a-b) on the
//! kinematic model alone, no simulator.
//!
//! 1. The end-effector goal (0.350, 0.091, 0.853) m is solved to a joint goal inside the limits.
//! 2. A CDMP imitates a minimum-jerk joint path from home to that goal.
//! 3. A board (thin box) is placed at the final pose of the upper-arm link so that the upper arm's
//!    capsule model penetrates it by `--penetration` (paper: 1.37 cm).
//! 4. Rollouts: without coupling (the final pose collides), with the link coupling of Eq. 12 and
//!    the constant field (clear, end effector still near the goal), and with the field
//!    `strong_factor` times stronger for a CDMP and for a plain DMP (only the DMP leaves the
//!    limits).
//!
//! Writes `reach_model_distance.png`, `reach_model_strong_field.png`, `table.md` (paper next to
//! ours) and `summary.json`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use cdmp::coupling::{DistancePotential, LinkCapsule, LinkCoupling, ModelLinkDistances};
use cdmp::kinematics::{solve_position, BoxObstacle, Chain, Damping, IkOptions};
use cdmp::{DmpConfig, Limits, NoCoupling, Primitive, RobotConfig, RolloutOptions, Trajectory};
use nalgebra::{
    Isometry3, Matrix3, Point3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3,
};
use serde::Serialize;

use crate::plot::{self, Series};

/// Arguments of `cdmp reach-model`.
#[derive(clap::Args, Debug, Clone)]
pub struct ReachArgs {
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Robot config (`config/robot.toml` of the repository by default).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// URDF to load instead of the configured one.
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// End-effector goal [m].
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true, default_values_t = [0.350, 0.091, 0.853])]
    pub goal: Vec<f64>,
    /// Penetration of the upper arm into the board at the uncoupled final pose [m].
    #[arg(long, default_value_t = 0.0137)]
    pub penetration: f64,
    /// Radius of the capsule model of the upper arm [m].
    #[arg(long, default_value_t = 0.03)]
    pub radius: f64,
    /// Duration of the motion [s].
    #[arg(long, default_value_t = 2.0)]
    pub duration: f64,
    /// Extra time after the motion, to let it settle [s].
    #[arg(long, default_value_t = 1.0)]
    pub settle: f64,
    /// Strength of the constant link field [m/s^2] (default: `[coupling] link_strength`).
    #[arg(long)]
    pub strength: Option<f64>,
    /// Influence distance of the link field [m] (default: `[coupling] link_influence_m`).
    #[arg(long)]
    pub influence: Option<f64>,
    /// Factor of the "very strong" field (default: `[coupling] strong_factor`).
    #[arg(long)]
    pub strong_factor: Option<f64>,
    /// Integration step [s].
    #[arg(long, default_value_t = 1e-3)]
    pub dt: f64,
    /// Use this board instead of placing one: centre (3) [m], orientation quaternion x y z w (4)
    /// and full extents (3) [m] (as visualization_msgs/Marker.scale; its thinnest axis is the
    /// normal), e.g. the `[[reaching.obstacles]]` board of config/scenes.toml.
    #[arg(long, num_args = 10, allow_negative_numbers = true,
          value_names = ["CX", "CY", "CZ", "QX", "QY", "QZ", "QW", "SX", "SY", "SZ"])]
    pub board: Option<Vec<f64>>,
    /// Also write `trajectories.json`: the four rollouts (no coupling, coupling, strong-field
    /// CDMP and plain DMP) every `--dump-dt`, for executing them in the simulator.
    #[arg(long)]
    pub dump_trajectories: bool,
    /// Period of the samples in `trajectories.json` [s] (a multiple of `--dt`).
    #[arg(long, default_value_t = 0.01)]
    pub dump_dt: f64,
}

#[derive(Serialize)]
struct Summary {
    goal_m: [f64; 3],
    ik_q_rad: Vec<f64>,
    ik_residual_m: f64,
    joints: Vec<String>,
    board_centre_m: [f64; 3],
    board_half_extents_m: [f64; 3],
    board_normal: [f64; 3],
    capsule_radius_m: f64,
    link_strength_m_s2: f64,
    link_influence_m: f64,
    strong_factor: f64,
    duration_s: f64,
    /// Link-board distance at the final pose without coupling [m] (paper: -0.0137).
    distance_without_m: f64,
    /// ... with the link coupling [m] (paper: +0.0103).
    distance_with_m: f64,
    /// Smallest distance along the coupled motion after the field first acts [m].
    min_distance_with_m: f64,
    /// Final end-effector position with coupling [m] (paper: (0.354, 0.083, 0.848)).
    ee_final_with_m: [f64; 3],
    /// |final end effector - goal| with coupling [m].
    ee_error_m: f64,
    /// ... without coupling [m].
    ee_error_without_m: f64,
    /// Samples outside the limits, field x strong_factor, CDMP.
    strong_field_cdmp_violations: usize,
    /// Samples outside the limits, field x strong_factor, plain DMP.
    strong_field_dmp_violations: usize,
    /// Largest excursion beyond a limit of the plain DMP [rad].
    strong_field_dmp_max_excess_rad: f64,
    /// Largest |q - limit| margin left by the CDMP (smallest distance to a limit) [rad].
    strong_field_cdmp_min_margin_rad: f64,
    n_samples: usize,
}

/// The repository root: the parent of the `config` directory holding `config_path`.
fn repo_root_of(config_path: &Path) -> PathBuf {
    config_path
        .canonicalize()
        .ok()
        .and_then(|p| p.parent().and_then(Path::parent).map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

fn default_config() -> PathBuf {
    let here = PathBuf::from("config/robot.toml");
    if here.exists() {
        return here;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/robot.toml")
}

/// Distance of the upper-arm capsule to the board along a trajectory.
fn distances(chain: &Chain, src: &ModelLinkDistances, tr: &Trajectory) -> Result<Vec<f64>> {
    let mut frames = chain.frames();
    let mut d = Vec::with_capacity(tr.len());
    let mut out = cdmp::coupling::LinkDistance::default();
    let (cap, (id, board)) = (&src.capsules[0], &src.obstacles[0]);
    for k in 0..tr.len() {
        chain.update(tr.position(k), &mut frames)?;
        ModelLinkDistances::distance(chain, &frames, cap, id, board, &mut out);
        d.push(out.distance);
    }
    Ok(d)
}

fn ee_path(chain: &Chain, ee: cdmp::LinkId, tr: &Trajectory) -> Result<Vec<Vector3<f64>>> {
    let mut frames = chain.frames();
    let mut p = Vec::with_capacity(tr.len());
    for k in 0..tr.len() {
        chain.update(tr.position(k), &mut frames)?;
        p.push(chain.link_pose(&frames, ee).translation.vector);
    }
    Ok(p)
}

fn excess(limits: &Limits, tr: &Trajectory) -> (f64, f64) {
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

pub fn run(args: &ReachArgs) -> Result<()> {
    let config_path = args.config.clone().unwrap_or_else(default_config);
    let cfg = RobotConfig::from_file(&config_path)?;
    let root = repo_root_of(&config_path);
    let urdf = args.urdf.clone().unwrap_or_else(|| cfg.urdf_path(&root));
    let model = cdmp::RobotModel::from_urdf_file(&urdf)?;
    let chain = Arc::new(Chain::new(&model, &cfg.chain_spec())?);
    let limits = cfg.active_limits(&chain)?;
    let home = cfg.active_home();
    let ee = chain.link(&cfg.robot.end_effector)?;
    if args.goal.len() != 3 {
        bail!("--goal takes 3 numbers");
    }
    let goal = Point3::new(args.goal[0], args.goal[1], args.goal[2]);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;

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
    let cdmp_prim = Primitive::min_jerk(
        &dmp_cfg,
        &home,
        &q_goal,
        args.duration,
        Some(limits.clone()),
    )?;
    let dmp_prim = Primitive::min_jerk(&dmp_cfg, &home, &q_goal, args.duration, None)?;
    let opts = RolloutOptions {
        dt: args.dt,
        duration: Some(args.duration + args.settle),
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
        args.radius,
    )?;
    let frames = chain.forward(&q_goal)?;
    let pose = chain.link_pose(&frames, capsule.link);
    let a = pose * capsule.a;
    let b = pose * capsule.b;
    let axis = (b - a).normalize();
    let mid = Point3::from((a.coords + b.coords) * 0.5);
    // normal from the board to the arm: the board lies across the path of the upper arm, i.e.
    // the normal points from the final towards the initial position of the arm's middle
    // (perpendicular to the arm's axis); the arm moves into the board and collides at the end.
    let frames_home = chain.forward(&home)?;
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
    let half = Vector3::new(0.15, 0.15, 0.004);
    let centre = mid - normal * (args.radius - args.penetration + half.z);
    // board frame: z along the normal, x along the arm axis
    let x_axis = axis;
    let z_axis = normal;
    let y_axis = z_axis.cross(&x_axis);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_axis, y_axis, z_axis]));
    let (board, centre, half, normal) = match &args.board {
        None => (
            BoxObstacle::new(
                Isometry3::from_parts(
                    Translation3::from(centre.coords),
                    UnitQuaternion::from_rotation_matrix(&rot),
                ),
                half,
            )?,
            centre,
            half,
            normal,
        ),
        Some(b) => {
            if b.len() != 10 || b.iter().any(|v| !v.is_finite()) {
                bail!("--board takes 10 finite numbers (centre, quaternion x y z w, size)");
            }
            let q = UnitQuaternion::from_quaternion(Quaternion::new(b[6], b[3], b[4], b[5]));
            let half = Vector3::new(b[7], b[8], b[9]) * 0.5;
            let thin = half.imin(); // index of the thinnest axis
            let axis_n = q * Vector3::ith(thin, 1.0);
            // the normal's sign: towards the arm
            let c = Point3::new(b[0], b[1], b[2]);
            let n = if (mid - c).dot(&axis_n) >= 0.0 {
                axis_n
            } else {
                -axis_n
            };
            (
                BoxObstacle::new(Isometry3::from_parts(Translation3::from(c.coords), q), half)?,
                c,
                half,
                n,
            )
        }
    };
    let src = ModelLinkDistances {
        capsules: vec![capsule],
        obstacles: vec![("board/0".into(), board)],
    };

    // 4. rollouts
    let strength = args.strength.unwrap_or(cfg.coupling.link_strength);
    let influence = args.influence.unwrap_or(cfg.coupling.link_influence_m);
    let potential = DistancePotential::Constant {
        strength,
        influence,
    };
    let without = cdmp_prim.rollout(&home, &q_goal, &opts, &mut NoCoupling)?;
    let mut link = LinkCoupling::new(
        chain.clone(),
        &cfg.robot.end_effector,
        src.clone(),
        potential,
    )?;
    link.damping = Damping::default();
    let with = cdmp_prim.rollout(&home, &q_goal, &opts, &mut link)?;
    let strong_factor = args.strong_factor.unwrap_or(cfg.coupling.strong_factor);
    if !(strong_factor.is_finite() && strong_factor >= 0.0) {
        bail!("--strong-factor = {strong_factor} must be finite and >= 0");
    }
    let strong = potential.scaled(strong_factor);
    let mut link_strong =
        LinkCoupling::new(chain.clone(), &cfg.robot.end_effector, src.clone(), strong)?;
    let strong_cdmp = cdmp_prim.rollout(&home, &q_goal, &opts, &mut link_strong)?;
    let mut link_strong_dmp =
        LinkCoupling::new(chain.clone(), &cfg.robot.end_effector, src.clone(), strong)?;
    let strong_dmp = dmp_prim.rollout(&home, &q_goal, &opts, &mut link_strong_dmp)?;

    let d_without = distances(&chain, &src, &without)?;
    let d_with = distances(&chain, &src, &with)?;
    let d_strong = distances(&chain, &src, &strong_cdmp)?;
    let ee_with = ee_path(&chain, ee, &with)?;
    let ee_without = ee_path(&chain, ee, &without)?;
    let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
    let first_active = d_with.iter().position(|&d| d < influence).unwrap_or(0);
    let min_with = d_with[first_active..]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let ee_final = ee_with.last().copied().unwrap_or_else(Vector3::zeros);
    let (dmp_excess, _) = excess(&limits, &strong_dmp);
    let (_, cdmp_margin) = excess(&limits, &strong_cdmp);
    let summary = Summary {
        goal_m: [goal.x, goal.y, goal.z],
        ik_q_rad: q_goal.clone(),
        ik_residual_m: sol.residual_m,
        joints: chain.joint_names().iter().map(|s| s.to_string()).collect(),
        board_centre_m: [centre.x, centre.y, centre.z],
        board_half_extents_m: half.into(),
        board_normal: normal.into(),
        capsule_radius_m: args.radius,
        link_strength_m_s2: strength,
        link_influence_m: influence,
        strong_factor,
        duration_s: args.duration + args.settle,
        distance_without_m: last(&d_without),
        distance_with_m: last(&d_with),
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
    };

    // plots
    let t = &with.times;
    let cm = |v: &[f64]| v.iter().map(|d| d * 100.0).collect::<Vec<_>>();
    let zero = vec![0.0; t.len()];
    plot::lines(
        &args.out.join("reach_model_distance.png"),
        "Reaching with link avoidance (model only): upper arm to board",
        "time [s]",
        "signed distance [cm]",
        &[
            Series::line("CDMP, no coupling", t, &cm(&d_without), plot::BLUE, 2),
            Series::line(
                "CDMP, link coupling (Eq. 12)",
                t,
                &cm(&d_with),
                plot::RED,
                2,
            ),
            Series::line(
                "CDMP, field x strong_factor",
                t,
                &cm(&d_strong),
                plot::LIGHT_RED,
                1,
            ),
            Series::dashed("contact", t, &zero, plot::BLACK),
        ],
    )?;
    // the joint the plain DMP pushes furthest beyond its limits
    let n = chain.n_dofs();
    let worst = (0..n)
        .max_by(|&i, &j| {
            let e = |i: usize| {
                let (lo, hi) = strong_dmp.dof_range(i);
                (limits.lower()[i] - lo).max(hi - limits.upper()[i])
            };
            e(i).total_cmp(&e(j))
        })
        .unwrap_or(0);
    let name = chain.joint_names()[worst].to_string();
    let lo = vec![limits.lower()[worst]; t.len()];
    let hi = vec![limits.upper()[worst]; t.len()];
    plot::lines(
        &args.out.join("reach_model_strong_field.png"),
        &format!(
            "Field x{}: {name} of a plain DMP and of a CDMP",
            strong_factor
        ),
        "time [s]",
        &format!("{name} [rad]"),
        &[
            Series::line(
                "DMP",
                &strong_dmp.times,
                &strong_dmp.dof_positions(worst),
                plot::BLUE,
                2,
            ),
            Series::line(
                "CDMP",
                &strong_cdmp.times,
                &strong_cdmp.dof_positions(worst),
                plot::RED,
                2,
            ),
            Series::dashed("lower limit", t, &lo, plot::GREY),
            Series::dashed("upper limit", t, &hi, plot::BLACK),
        ],
    )?;
    let table = format!(
        "# Reaching with link avoidance (Fig. 4a-b), kinematic model only\n\n\
         | quantity | paper | cdmp reach-model |\n|---|---|---|\n\
         | upper arm to board, no coupling | -1.37 cm | {:+.2} cm |\n\
         | upper arm to board, link coupling | +1.03 cm | {:+.2} cm |\n\
         | final end effector, link coupling | (0.354, 0.083, 0.848) m | ({:.3}, {:.3}, {:.3}) m |\n\
         | end-effector error, link coupling | 1.02 cm (from the two points) | {:.2} cm |\n\
         | samples outside the limits, field x{}: CDMP | 0 (bounded) | {} |\n\
         | samples outside the limits, field x{}: DMP | > 0 (unbounded) | {} of {} |\n\n\
         {}\n",
        100.0 * summary.distance_without_m,
        100.0 * summary.distance_with_m,
        summary.ee_final_with_m[0],
        summary.ee_final_with_m[1],
        summary.ee_final_with_m[2],
        100.0 * summary.ee_error_m,
        summary.strong_factor,
        summary.strong_field_cdmp_violations,
        summary.strong_factor,
        summary.strong_field_dmp_violations,
        summary.n_samples,
        match &args.board {
            None => format!(
                "The board is placed so that the capsule model of the upper arm (radius {} m) \
                 penetrates it by {} m at the uncoupled final pose (the paper's figure); the \
                 paper measured distances in pybullet on the link meshes.",
                args.radius, args.penetration
            ),
            Some(b) => format!(
                "The board was given (--board {b:?}); the upper arm is a capsule of radius {} m.",
                args.radius
            ),
        },
    );
    plot::write_atomic(&args.out.join("table.md"), &table)?;
    if args.dump_trajectories {
        let stride = ((args.dump_dt / args.dt).round() as usize).max(1);
        let dump = |tr: &Trajectory| {
            let n = tr.n_dofs;
            let rows = |v: &[f64]| -> Vec<Vec<f64>> {
                (0..tr.len())
                    .step_by(stride)
                    .map(|k| v[k * n..(k + 1) * n].to_vec())
                    .collect()
            };
            serde_json::json!({
                "times": (0..tr.len()).step_by(stride).map(|k| tr.times[k]).collect::<Vec<_>>(),
                "positions": rows(&tr.positions),
                "velocities": rows(&tr.velocities),
                "accelerations": rows(&tr.accelerations),
            })
        };
        let all = serde_json::json!({
            "joints": summary.joints,
            "lower": limits.lower(),
            "upper": limits.upper(),
            "strong_factor": strong_factor,
            "without": dump(&without),
            "with": dump(&with),
            "strong_cdmp": dump(&strong_cdmp),
            "strong_dmp": dump(&strong_dmp),
        });
        plot::write_atomic(
            &args.out.join("trajectories.json"),
            &serde_json::to_string(&all)?,
        )?;
    }
    let json = serde_json::to_string_pretty(&summary)?;
    plot::write_atomic(&args.out.join("summary.json"), &json)?;
    println!("{json}");
    Ok(())
}
