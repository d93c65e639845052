//! `cdmp learn` and the learning job behind `/cdmp/learn`: PI² (shape and goal, exogenous space)
//! on the ball-drop task, with the K rollouts of every update executed concurrently on N sim
//! bridges (`<ns>/sim/execute_rollout`).
//!
//! * [`LearnConfig`]: `config/learn.toml` (paths, bridges, timeouts, the task's settings).
//! * [`learn`]: the loop, generic over the transport: one PI² update, then the skill file written
//!   atomically, then a progress report; stops between updates when asked.
//! * [`RosBridges`]: a DDS participant, a node and one service client per bridge namespace, with
//!   the spinner on a tokio runtime.

pub mod evaluator;
pub mod service;
pub mod skill;
pub mod transport;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context as _, Result};
use cdmp::learning::{run_session, Checkpoint, LearnRequest, Observer, Progress, Skill, TaskKind};
use cdmp::tasks::ball_drop::{BallDropScene, BallDropSettings, BallDropTask};
use cdmp::{CdmpError, RobotConfig};

use crate::paths;
use ros2_client::{Context, ContextOptions, Node, NodeName, NodeOptions};
use serde::{Deserialize, Serialize};

use cdmp::learning::RolloutRecord;
use evaluator::BridgeEvaluator;
use transport::{RosTransport, Transport};

/// `[learn]` of config/learn.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnSection {
    /// Robot config, relative to the repository root.
    pub robot: PathBuf,
    /// Scenes config, relative to the repository root.
    pub scenes: PathBuf,
    /// Bridge namespaces (`""` = none).
    pub bridges: Vec<String>,
    /// Per-request timeout [s]: a bridge that does not answer within it is retired.
    pub timeout_s: f64,
    /// How long to wait for the bridges' services at the start [s].
    pub connect_timeout_s: f64,
    /// Directory of the skill files of the node's `/cdmp/learn` (relative to the repository).
    pub skill_dir: PathBuf,
}

impl Default for LearnSection {
    fn default() -> Self {
        Self {
            robot: "config/robot.toml".into(),
            scenes: "config/scenes.toml".into(),
            bridges: vec![String::new()],
            timeout_s: 30.0,
            connect_timeout_s: 20.0,
            skill_dir: "build/skills".into(),
        }
    }
}

/// The whole of config/learn.toml.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnConfig {
    /// Paths, bridges, timeouts.
    pub learn: LearnSection,
    /// The ball-drop task.
    pub ball_drop: BallDropSettings,
}

impl LearnConfig {
    /// Reads and validates `path` (missing file: an error naming it).
    ///
    /// # Errors
    /// Unreadable file, unknown keys, bad values (named).
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_with(path, &[])
    }

    /// As [`LearnConfig::load`], with `overrides` (`KEY=VALUE`, `KEY` a dotted path such as
    /// `ball_drop.pi2.h`, `VALUE` a TOML value; a bare word is a string) applied before
    /// validation.
    ///
    /// # Errors
    /// As `load`; an override that is not `KEY=VALUE` or whose path crosses a non-table.
    pub fn load_with(path: &Path, overrides: &[String]) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the learning config {}", path.display()))?;
        let mut table: toml::Table =
            toml::from_str(&text).with_context(|| format!("learning config {}", path.display()))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let c: LearnConfig = table.try_into().with_context(|| {
            format!(
                "learning config {} (with --set {overrides:?})",
                path.display()
            )
        })?;
        c.validate()
            .with_context(|| format!("learning config {}", path.display()))?;
        Ok(c)
    }

    /// Checks the values.
    ///
    /// # Errors
    /// The first bad value, named.
    pub fn validate(&self) -> Result<()> {
        for (k, v) in [
            ("learn.timeout_s", self.learn.timeout_s),
            ("learn.connect_timeout_s", self.learn.connect_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
                bail!("{k} = {v} must be in (0, 3600] s");
            }
        }
        self.ball_drop.validate()?;
        Ok(())
    }
}

/// Sets `KEY=VALUE` (dotted `KEY`) in `table`.
fn apply_override(table: &mut toml::Table, o: &str) -> Result<()> {
    let (key, value) = o
        .split_once('=')
        .ok_or_else(|| anyhow!("--set '{o}': expected KEY=VALUE, e.g. ball_drop.pi2.h=5"))?;
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(value.into())),
        Err(_) => toml::Value::String(value.into()),
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("--set '{o}': the key '{key}' has an empty part");
    }
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        t = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| anyhow!("--set '{o}': '{p}' is not a table"))?;
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// The task named `name`, or an error naming the field, the value and the known tasks.
///
/// # Errors
/// An unknown name.
pub fn parse_task(name: &str) -> Result<TaskKind> {
    name.parse().map_err(|_| {
        anyhow!(
            "task = '{name}' is unknown; known tasks: {}",
            TaskKind::ALL.map(TaskKind::name).join(", ")
        )
    })
}

/// Builds the task `task`; the config's relative paths are resolved
/// against `root`.
///
/// # Errors
/// Unknown task name, config and IK errors.
pub fn build_task(cfg: &LearnConfig, root: &Path, task: TaskKind) -> Result<BallDropTask> {
    let TaskKind::BallDrop = task;
    let robot_path = root.join(&cfg.learn.robot);
    let robot = paths::load(&robot_path, RobotConfig::from_toml_str)?;
    // the URDF path of robot.toml is relative to the repository holding robot.toml
    let (_, chain) = paths::load_chain(&robot, &paths::repo_root_of(&robot_path))?;
    let scene = paths::load(&root.join(&cfg.learn.scenes), BallDropScene::from_toml_str)?;
    Ok(BallDropTask::build(
        &robot,
        Arc::new(chain),
        &scene,
        &cfg.ball_drop,
    )?)
}

/// Saves the skill atomically to a file after every update, stamping the run's wall time
/// (that of a resumed skill plus this session's).
pub struct FileCheckpoint {
    path: PathBuf,
    started: Instant,
    wall0: Option<f64>,
}

impl FileCheckpoint {
    /// A checkpoint writing `path`.
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            started: Instant::now(),
            wall0: None,
        }
    }
}

impl Checkpoint for FileCheckpoint {
    fn save(&mut self, skill: &mut Skill) -> cdmp::Result<()> {
        let wall0 = *self.wall0.get_or_insert(skill.wall_time_s);
        skill.wall_time_s = wall0 + self.started.elapsed().as_secs_f64();
        skill::save(skill, &self.path).map_err(|e| CdmpError::InvalidModel {
            source_name: self.path.display().to_string(),
            reason: format!("{e:#}"),
        })
    }
}

/// Progress of one update with its wall time [s] (what the CLI prints and the node publishes).
pub struct Timed<'a> {
    /// The core's progress.
    pub progress: &'a Progress,
    /// Wall time of the update [s].
    pub wall_time_s: f64,
}

/// The session's observer: times every update, passes it on, stops when `stop` is set.
struct TimedObserver<'a> {
    stop: &'a AtomicBool,
    last: Instant,
    on_update: &'a mut dyn FnMut(&Timed<'_>),
}

impl Observer for TimedObserver<'_> {
    fn on_update(&mut self, progress: &Progress) {
        let wall_time_s = self.last.elapsed().as_secs_f64();
        self.last = Instant::now();
        (self.on_update)(&Timed {
            progress,
            wall_time_s,
        });
    }

    fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// Runs (or resumes from `resume`) a learning run over the bridges of `eval` with
/// [`cdmp::learning::run_session`], writing `skill_path` after every update and calling
/// `on_update` after each; stops between updates when `stop` is set.
///
/// # Errors
/// Bad request values, a failed update (the skill file then holds the last finished update,
/// and the error names every bridge's failure), a failed write.
pub fn learn<T: Transport>(
    task: &BallDropTask,
    eval: &mut BridgeEvaluator<T>,
    req: &LearnRequest,
    skill_path: &Path,
    resume: Option<Skill>,
    stop: &AtomicBool,
    on_update: &mut dyn FnMut(&Timed<'_>),
) -> Result<Skill> {
    let mut checkpoint = FileCheckpoint::new(skill_path);
    let mut observer = TimedObserver {
        stop,
        last: Instant::now(),
        on_update,
    };
    let resumed_at = resume.as_ref().map(|s| s.updates_done);
    let r = run_session(task, eval, req, resume, &mut checkpoint, &mut observer);
    r.map_err(|e| {
        let why = eval.error.take().unwrap_or_else(|| anyhow!("{e}"));
        let saved = skill::load(skill_path)
            .map(|s| s.updates_done)
            .unwrap_or(resumed_at.unwrap_or(0));
        if matches!(e, CdmpError::Unsupported { .. }) {
            return anyhow!(
                "learning stopped after {saved} of {} updates (skill saved in {})",
                req.updates,
                skill_path.display()
            );
        }
        why.context(format!(
            "update {} of {} failed; the skill file {} holds update {saved}",
            saved + 1,
            req.updates,
            skill_path.display()
        ))
    })
}

/// A DDS participant and node with one `ExecuteRollout` client per bridge namespace; the
/// spinner runs on a tokio runtime of its own until this is dropped.
pub struct RosBridges {
    /// The clients.
    pub transport: RosTransport,
    node: Node,
    runtime: tokio::runtime::Runtime,
    _context: Context,
}

impl RosBridges {
    /// Connects to the bridges `namespaces` on the domain `domain` as node `name`.
    ///
    /// # Errors
    /// DDS errors, bad names.
    pub fn new(domain: u16, name: &str, namespaces: &[String]) -> Result<Self> {
        let context = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|e| anyhow!("cannot create the DDS participant on domain {domain}: {e:?}"))?;
        let mut node = context
            .new_node(
                NodeName::new("/", name).map_err(|e| anyhow!("node name '{name}': {e:?}"))?,
                NodeOptions::new().enable_rosout(false),
            )
            .map_err(|e| anyhow!("cannot create the ROS node: {e:?}"))?;
        let transport = RosTransport::new(&mut node, namespaces)?;
        let spinner = node.spinner().map_err(|e| anyhow!("DDS: {e:?}"))?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("cdmp-learn-spin")
            .enable_all()
            .build()
            .context("cannot start the learner's tokio runtime")?;
        runtime.spawn(async move {
            if let Err(e) = spinner.spin().await {
                log::warn!("ros2 spinner of the learner stopped: {e:?}");
            }
        });
        Ok(Self {
            transport,
            node,
            runtime,
            _context: context,
        })
    }

    /// Waits for the bridges' services (at most `deadline`); returns which answered.
    pub fn wait(&self, deadline: Duration) -> Vec<bool> {
        self.runtime.block_on(self.transport.wait_for_bridges(
            &self.node,
            deadline,
            Duration::from_millis(500),
        ))
    }
}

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

/// The skill file of `task` and `seed` in `dir`.
pub fn skill_path(dir: &Path, task: TaskKind, seed: u64) -> PathBuf {
    dir.join(format!("skill_{task}_seed{seed}.json"))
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The ball-drop task of the repository's config.
    pub fn task() -> BallDropTask {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let cfg = LearnConfig::load(&root.join("config/learn.toml")).expect("config/learn.toml");
        build_task(&cfg, &root, TaskKind::BallDrop).expect("task")
    }

    /// A bridge made of the kinematic model: the ball lands where the model says; it dies
    /// (transport error) after `die_after` calls.
    struct ModelBridge {
        task: Arc<BallDropTask>,
        die_after: usize,
        calls: std::cell::Cell<usize>,
    }

    impl Transport for ModelBridge {
        fn n_bridges(&self) -> usize {
            1
        }
        fn name(&self, _: usize) -> String {
            "model".into()
        }
        async fn call(
            &self,
            _: usize,
            req: &crate::ros::msgs::ExecuteRolloutRequest,
        ) -> std::result::Result<crate::ros::msgs::ExecuteRolloutResponse, transport::CallError>
        {
            let k = self.calls.get();
            self.calls.set(k + 1);
            if k >= self.die_after {
                return Err(transport::CallError::Transport("bridge gone".into()));
            }
            let q = &req.trajectory.points.last().expect("points").positions;
            let x = self.task.end_effector(q).expect("fk");
            let tr = cdmp::Trajectory {
                n_dofs: q.len(),
                times: vec![0.0],
                positions: q.clone(),
                velocities: vec![0.0; q.len()],
                accelerations: vec![0.0; q.len()],
                ..Default::default()
            };
            let (_, ok) = self.task.model_outcome(&tr).expect("model");
            Ok(crate::ros::msgs::ExecuteRolloutResponse {
                success: true,
                dt: 0.01,
                torque_sq: vec![1.0; 251],
                qdd_sq: vec![1.0; 251],
                ee_path: vec![crate::ros::msgs::Point {
                    x: x[0],
                    y: x[1],
                    z: x[2],
                }],
                task_success: ok,
                ..Default::default()
            })
        }
    }

    fn model_eval(task: &Arc<BallDropTask>, die_after: usize) -> BridgeEvaluator<ModelBridge> {
        let bridge = ModelBridge {
            task: task.clone(),
            die_after,
            calls: std::cell::Cell::new(0),
        };
        BridgeEvaluator::new(bridge, vec![true], task.clone(), Duration::from_secs(5))
    }

    #[test]
    fn a_dead_bridge_fails_the_update_and_the_saved_skill_resumes() {
        let task = Arc::new(task());
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("skill.json");
        let req = LearnRequest {
            task: TaskKind::BallDrop,
            updates: 3,
            rollouts: 3,
            noise_std: None,
            noise_decay: None,
            noise_mode: None,
            seed: 2,
        };
        let stop = AtomicBool::new(false);
        let mut seen = Vec::new();
        // the initial policy (1 call), update 1 (3 calls), update 2 with the evaluation of
        // update 1 in its batch (1 + 3 calls), then the bridge dies in update 3's batch
        let mut eval = model_eval(&task, 9);
        let e = learn(&task, &mut eval, &req, &path, None, &stop, &mut |p| {
            seen.push(p.progress.update)
        })
        .unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("update 3 of 3 failed"), "{msg}");
        assert!(msg.contains("holds update 2"), "{msg}");
        assert!(
            msg.contains("no live sim bridge left") && msg.contains("bridge gone"),
            "{msg}"
        );
        // progress is reported with the evaluation: update 2's was pending
        assert_eq!(seen, [1]);
        let saved = skill::load(&path).unwrap();
        assert_eq!(saved.updates_done, 2);
        assert_eq!(saved.rollout_costs.len(), 6);
        assert_eq!(saved.eval_costs.len(), 1);
        // the initial policy is charged like every later one (Theta in the learner's units):
        // its cost is of the size of the updates' noise-free costs, not g_N |w|^2 of raw weights
        let init = saved.initial_eval.as_ref().expect("initial eval");
        assert!(
            (init.cost - saved.eval_costs[0]).abs() < 200.0,
            "{} vs {}",
            init.cost,
            saved.eval_costs[0]
        );
        // every exploratory trajectory was inside the limits (checked before sending) and is
        // kept in the record (Fig. 5)
        assert!(saved.records.iter().all(|r| r.sent_limit_violations == 0
            && r.sent_max_excess_rad == 0.0
            && r.positions.len() == task.n_samples() * task.start.len()));
        // resumed with a live bridge: the history is kept and the run completes
        let mut eval = model_eval(&task, usize::MAX);
        let done = learn(
            &task,
            &mut eval,
            &req,
            &path,
            Some(saved.clone()),
            &stop,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(done.updates_done, 3);
        assert_eq!(done.eval_costs.len(), 3);
        assert_eq!(done.rollout_costs[..6], saved.rollout_costs[..]);
        assert_eq!(skill::load(&path).unwrap().updates_done, 3);
        // a stop request ends the run between updates, the skill saved
        stop.store(true, Ordering::Relaxed);
        let more = LearnRequest { updates: 4, ..req };
        let mut eval = model_eval(&task, usize::MAX);
        let e = learn(
            &task,
            &mut eval,
            &more,
            &path,
            Some(done),
            &stop,
            &mut |_| {},
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("stopped after 3 of 4 updates"),
            "{e}"
        );
    }

    #[test]
    fn config_errors_name_the_key() {
        let c: std::result::Result<LearnConfig, _> = toml::from_str("[learn]\ntimeout = 3\n");
        assert!(c.unwrap_err().to_string().contains("timeout"));
        let mut c = LearnConfig::default();
        c.learn.timeout_s = -1.0;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("learn.timeout_s = -1"));
    }

    #[test]
    fn set_overrides_apply_before_validation_and_name_bad_values() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let path = root.join("config/learn.toml");
        let c = LearnConfig::load_with(
            &path,
            &[
                "ball_drop.policy=dmp".into(),
                "ball_drop.pi2.h=5".into(),
                "ball_drop.start_offset.torso_pitch=0.05".into(),
                "ball_drop.parameter_cost=\"noise_free\"".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.ball_drop.policy, cdmp::tasks::ball_drop::PolicyKind::Dmp);
        assert_eq!(c.ball_drop.pi2.h, 5.0);
        assert_eq!(c.ball_drop.start_offset.get("torso_pitch"), Some(&0.05));
        assert_eq!(
            c.ball_drop.parameter_cost,
            cdmp::tasks::ball_drop::ParameterCost::NoiseFree
        );
        let e = |o: &str| {
            format!(
                "{:#}",
                LearnConfig::load_with(&path, &[o.to_string()]).unwrap_err()
            )
        };
        assert!(
            e("ball_drop.pi2.h=-1").contains("pi2.h"),
            "{}",
            e("ball_drop.pi2.h=-1")
        );
        assert!(e("no_equals_sign").contains("expected KEY=VALUE"));
        assert!(e("ball_drop.policy=plain").contains("plain"));
        assert!(e("ball_drop.pi2.h.x=1").contains("'h' is not a table"));
        assert!(e("ball_drop.nonsense=1").contains("nonsense"));
        let bad_joint = e("ball_drop.start_offset.torso_pitch=2");
        assert!(
            bad_joint.contains("start_offset.torso_pitch"),
            "{bad_joint}"
        );
    }
}
