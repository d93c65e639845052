//! `cdmp reach-model`: the reaching task with link avoidance (paper IV-B, Fig. 4a-b) on the
//! kinematic model alone, no simulator. The computation is `cdmp::tasks::reach`; this shell
//! parses the arguments (the goal from `[reaching] goal_ee` of `config/scenes.toml` by default),
//! plots and writes.
//!
//! Writes `reach_model_distance.png`, `reach_model_strong_field.png`, `table.md` (paper next to
//! ours) and `summary.json`.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Result};
use cdmp::tasks::reach::{self, BoardSpec, ReachOutcome, ReachScene, ReachSettings, ReachSummary};
use cdmp::{Chain, RobotConfig, Trajectory};

use crate::cli::plot::{self, Series};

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
    /// End-effector goal [m] (default: `[reaching] goal_ee` of the scenes file).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
    pub goal: Option<Vec<f64>>,
    /// Scenes file with the `[reaching]` goal (`config/scenes.toml` beside the robot config).
    #[arg(long)]
    pub scenes: Option<PathBuf>,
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

/// The task's settings from the arguments.
fn settings(args: &ReachArgs, goal: [f64; 3]) -> Result<ReachSettings> {
    let board = match &args.board {
        None => None,
        Some(b) if b.len() == 10 => Some(BoardSpec {
            centre: [b[0], b[1], b[2]],
            orientation: [b[3], b[4], b[5], b[6]],
            size: [b[7], b[8], b[9]],
        }),
        Some(_) => bail!("--board takes 10 finite numbers (centre, quaternion x y z w, size)"),
    };
    Ok(ReachSettings {
        goal,
        penetration: args.penetration,
        radius: args.radius,
        duration: args.duration,
        settle: args.settle,
        strength: args.strength,
        influence: args.influence,
        strong_factor: args.strong_factor,
        dt: args.dt,
        board,
    })
}

/// The goal: `--goal`, else `[reaching] goal_ee` of `--scenes` (default: scenes.toml beside the
/// robot config).
fn goal(args: &ReachArgs, config_path: &std::path::Path) -> Result<[f64; 3]> {
    if let Some(g) = &args.goal {
        return match g.as_slice() {
            [x, y, z] => Ok([*x, *y, *z]),
            _ => bail!("--goal takes 3 numbers"),
        };
    }
    let scenes = args.scenes.clone().unwrap_or_else(|| {
        config_path
            .parent()
            .map(|d| d.join("scenes.toml"))
            .unwrap_or_else(|| crate::paths::default_config("scenes.toml"))
    });
    Ok(crate::paths::load(&scenes, ReachScene::parse)?.goal_ee)
}

/// `reach_model_distance.png` and `reach_model_strong_field.png`.
fn plots(args: &ReachArgs, chain: &Chain, r: &ReachOutcome) -> Result<()> {
    let summary = &r.summary;
    let (limits, with) = (&r.limits, &r.with);
    let (strong_cdmp, strong_dmp) = (&r.strong_cdmp, &r.strong_dmp);
    let strong_factor = summary.strong_factor;
    let (d_without, d_with, d_strong) = (&r.distance_without, &r.distance_with, &r.distance_strong);
    let t = &with.times;
    let cm = |v: &[f64]| v.iter().map(|d| d * 100.0).collect::<Vec<_>>();
    let zero = vec![0.0; t.len()];
    plot::lines(
        &args.out.join("reach_model_distance.png"),
        "Reaching with link avoidance (model only): upper arm to board",
        "time [s]",
        "signed distance [cm]",
        &[
            Series::line("CDMP, no coupling", t, &cm(d_without), plot::BLUE, 2),
            Series::line("CDMP, link coupling (Eq. 12)", t, &cm(d_with), plot::RED, 2),
            Series::line(
                "CDMP, field x strong_factor",
                t,
                &cm(d_strong),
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
    Ok(())
}

/// `table.md`: the paper's numbers next to ours.
fn table(args: &ReachArgs, summary: &ReachSummary) -> Result<()> {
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
    Ok(())
}

/// `trajectories.json` (with `--dump-trajectories`): the four rollouts every `--dump-dt`.
fn dump(args: &ReachArgs, r: &ReachOutcome) -> Result<()> {
    let summary = &r.summary;
    let (limits, with, without) = (&r.limits, &r.with, &r.without);
    let (strong_cdmp, strong_dmp) = (&r.strong_cdmp, &r.strong_dmp);
    let strong_factor = summary.strong_factor;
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
            "v_max": r.kinematic.as_ref().map(|k| k.v_max().to_vec()),
            "a_max": r.kinematic.as_ref().map(|k| k.a_max().to_vec()),
            "strong_factor": strong_factor,
            "without": dump(without),
            "with": dump(with),
            "strong_cdmp": dump(strong_cdmp),
            "strong_dmp": dump(strong_dmp),
        });
        plot::write_atomic(
            &args.out.join("trajectories.json"),
            &serde_json::to_string(&all)?,
        )?;
    }
    Ok(())
}

/// Runs `cdmp reach-model`.
pub fn run(args: &ReachArgs) -> Result<()> {
    let config_path = args
        .config
        .clone()
        .unwrap_or_else(|| crate::paths::default_config("robot.toml"));
    let cfg = crate::paths::load(&config_path, RobotConfig::from_toml_str)?;
    let root = crate::paths::repo_root_of(&config_path);
    let urdf = args
        .urdf
        .clone()
        .unwrap_or_else(|| crate::paths::urdf_of(&cfg, &root));
    let model = crate::paths::load(&urdf, cdmp::RobotModel::from_urdf_str)?;
    let chain = Arc::new(Chain::new(&model, &cfg.chain_spec())?);
    let settings = settings(args, goal(args, &config_path)?)?;
    std::fs::create_dir_all(&args.out)?;
    let r = reach::run(&cfg, chain.clone(), &settings)?;
    plots(args, &chain, &r)?;
    table(args, &r.summary)?;
    dump(args, &r)?;
    let summary = &r.summary;

    let json = serde_json::to_string_pretty(summary)?;
    plot::write_atomic(&args.out.join("summary.json"), &json)?;
    println!("{json}");
    Ok(())
}
