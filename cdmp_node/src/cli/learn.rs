//! `cdmp learn`: PI² learning of a task's shape and goal over sim bridges, with a progress bar on
//! stderr and the run's summary as the last line of stdout.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context as _, Result};
use cdmp::learning::{LearnRequest, RolloutRecord};
use serde::Serialize;

use crate::learn::evaluator::BridgeEvaluator;
use crate::learn::{
    build_task, learn, parse_task, skill, skill_path, transport, LearnConfig, RosBridges, Timed,
};

/// Arguments of `cdmp learn`.
#[derive(Debug, Clone, clap::Args)]
pub struct LearnArgs {
    /// Task name.
    #[arg(long, default_value = "ball_drop")]
    pub task: String,
    /// Number of PI² updates.
    #[arg(long, default_value_t = 10)]
    pub updates: usize,
    /// Rollouts per update (K).
    #[arg(long, default_value_t = 5)]
    pub rollouts: usize,
    /// Seed of the run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Bridge namespaces, comma separated (default: `[learn] bridges` of the config).
    #[arg(long, value_delimiter = ',')]
    pub bridges: Option<Vec<String>>,
    /// Output directory (the skill file is `DIR/skill_<task>_seed<S>.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// Continue from the skill file in `--out` (same task and seed).
    #[arg(long)]
    pub resume: bool,
    /// Learning config (config/learn.toml of the repository by default).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Per-request timeout [s] (default: `[learn] timeout_s`).
    #[arg(long)]
    pub timeout: Option<f64>,
    /// Initial goal-noise std in exogenous space (default: the config's).
    #[arg(long)]
    pub noise_std: Option<f64>,
    /// Noise decay per update (default: the config's).
    #[arg(long)]
    pub noise_decay: Option<f64>,
    /// Error of the cup estimate [m] (default: `[ball_drop] cup_estimate_offset`).
    #[arg(long, num_args = 3, value_names = ["DX", "DY", "DZ"], allow_negative_numbers = true)]
    pub cup_offset: Option<Vec<f64>>,
    /// Override one value of the learning config, `KEY=VALUE` with a dotted key (repeatable):
    /// `--set ball_drop.policy=dmp` (the plain-DMP control), `--set ball_drop.pi2.h=5`,
    /// `--set ball_drop.start_offset.torso_pitch=0.1`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

/// Records of one run as the summary needs them (printed as the last line of `cdmp learn`).
#[derive(Debug, Serialize)]
struct RunLine<'a> {
    skill_file: String,
    first_success_rollout: Option<usize>,
    final_eval_success: bool,
    final_eval_cost: f64,
    wall_time_s: f64,
    records: &'a [RolloutRecord],
}

/// `cdmp learn`.
pub fn run(args: &LearnArgs) -> Result<()> {
    let config_path = args
        .config
        .clone()
        .unwrap_or_else(|| crate::paths::default_config("learn.toml"));
    let mut cfg = LearnConfig::load_with(&config_path, &args.overrides)?;
    if let Some(o) = &args.cup_offset {
        if o.len() != 3 {
            bail!("--cup-offset takes 3 numbers, got {}", o.len());
        }
        cfg.ball_drop.cup_estimate_offset = [o[0], o[1], o[2]];
    }
    let root = crate::paths::repo_root_of(&config_path);
    let kind = parse_task(&args.task)?;
    let task = Arc::new(build_task(&cfg, &root, kind)?);
    let bridges = args
        .bridges
        .clone()
        .unwrap_or_else(|| cfg.learn.bridges.clone());
    if bridges.is_empty() {
        bail!("--bridges: no bridge namespace given");
    }
    let timeout = args.timeout.unwrap_or(cfg.learn.timeout_s);
    if !(timeout.is_finite() && timeout > 0.0) {
        bail!("--timeout = {timeout} must be finite and > 0");
    }
    let req = LearnRequest {
        task: kind,
        updates: args.updates,
        rollouts: args.rollouts,
        noise_std: args.noise_std,
        noise_decay: args.noise_decay,
        noise_mode: None,
        seed: args.seed,
    };
    req.pi2_config(&task.settings.pi2, 0)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let path = skill_path(&args.out, kind, args.seed);
    let resume = if args.resume && path.exists() {
        Some(skill::load(&path)?)
    } else {
        None
    };
    let domain = crate::ros::domain_id()?;
    let ros = RosBridges::new(
        domain,
        &format!("cdmp_learn_{}", std::process::id()),
        &bridges,
    )?;
    let alive = ros.wait(Duration::from_secs_f64(cfg.learn.connect_timeout_s));
    for (ns, ok) in bridges.iter().zip(&alive) {
        if !ok {
            log::warn!(
                "bridge '{ns}' ({}) did not appear within {} s: not used",
                transport::service_name(ns),
                cfg.learn.connect_timeout_s
            );
        }
    }
    if !alive.iter().any(|&a| a) {
        bail!(
            "none of the bridges {bridges:?} answered within {} s on ROS_DOMAIN_ID {domain}",
            cfg.learn.connect_timeout_s
        );
    }
    eprintln!(
        "cdmp learn: task {} seed {} | {} updates x {} rollouts | bridges {:?} ({} live) | skill {}",
        req.task,
        req.seed,
        req.updates,
        req.rollouts,
        bridges,
        alive.iter().filter(|&&a| a).count(),
        path.display()
    );
    let mut eval = BridgeEvaluator::new(
        ros.transport,
        alive,
        task.clone(),
        Duration::from_secs_f64(timeout),
    );
    let stop = AtomicBool::new(false);
    let width = 30usize;
    let mut on_update = |t: &Timed<'_>| {
        let p = t.progress;
        let done = width * p.update / p.updates_total.max(1);
        eprintln!(
            "[{}{}] {:>3}/{} | rollouts {:>4} | cost {:8.2} +- {:7.2} (min {:8.2}) | eval {:8.2} {} | hits {}/{} | first {} | {:.1} s",
            "#".repeat(done),
            "-".repeat(width - done),
            p.update,
            p.updates_total,
            p.rollouts_done,
            p.cost_mean,
            p.cost_std,
            p.cost_min,
            p.eval_cost,
            if p.eval_success { "in cup" } else { "missed" },
            p.successes,
            req.rollouts,
            p.first_success.map_or("-".to_string(), |f| f.to_string()),
            t.wall_time_s
        );
    };
    let skill = learn(&task, &mut eval, &req, &path, resume, &stop, &mut on_update)?;
    let line = RunLine {
        skill_file: path.display().to_string(),
        first_success_rollout: skill.first_success_rollout,
        final_eval_success: skill.eval_success.last().copied().unwrap_or(false),
        final_eval_cost: skill.eval_costs.last().copied().unwrap_or(f64::NAN),
        wall_time_s: skill.wall_time_s,
        records: &[],
    };
    println!("{}", serde_json::to_string(&line)?);
    Ok(())
}
