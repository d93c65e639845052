//! `/cdmp/learn` (cdmp_msgs/srv/LearnPI2) and `/cdmp/learning_progress` in the node: a learning
//! run goes to a thread of its own (with its own DDS participant and bridge clients), so the node
//! keeps serving while it learns; the thread reports progress and the final reply through a
//! channel that the node's main loop selects on.
//!
//! One run at a time (for the service and its action form, [`super::action`]): a request while
//! one runs is refused at once. A request whose skill file (`<skill_dir>/skill_<task>_seed<S>.json`,
//! `..._from_<skill>.json` with `from_skill`) holds fewer updates of the same task and seed
//! resumes it (a retry after a failure continues from the last saved update).
//!
//! The skill library ([`super::library`]): `from_skill` names the initial policy, and the learned
//! skill goes back to the library (stored by the node's main loop when the run ends).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{anyhow, Result};
use ros2_client::RmwRequestId;

use super::action::{ActionEvent, LearnAction};
use super::evaluator::BridgeEvaluator;
use super::library::{best_policy, initial_policy, library_skill, run_skill_path, LibraryLink};
use super::{build_task, skill, LearnConfig, RosBridges};
use crate::ros::convert::joint_trajectory;
use crate::ros::msgs::{
    Header, JointTrajectory, LearnPI2Request, LearnPI2Response, LearningProgress, Time,
};
use crate::skills::library::{Library, SkillFile};
use cdmp::learning::{parse_noise_mode, LearnRequest, Skill, TaskKind};

/// What the learning thread tells the node.
pub enum Event {
    /// After every update.
    Progress(LearningProgress),
    /// The reply to the request `id` (`None`: the action's goal), with the full learned
    /// trajectory, and that trajectory again for the latched `learned_trajectory` topic
    /// (`state::Topics::learned_trajectory`). The last field is the learned skill for the
    /// library (after a run that finished or was stopped after an update).
    Done(
        Option<RmwRequestId>,
        Box<LearnPI2Response>,
        Option<Box<JointTrajectory>>,
        Option<Box<SkillFile>>,
    ),
}

/// The learning side of the node.
pub struct LearnService {
    cfg: LearnConfig,
    root: PathBuf,
    domain: u16,
    /// Why learning is off (no config found).
    missing: Option<String>,
    busy: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    tx: tokio::sync::mpsc::UnboundedSender<Event>,
    /// Events for the main loop.
    pub rx: tokio::sync::mpsc::UnboundedReceiver<Event>,
    thread: Option<JoinHandle<()>>,
    /// The action form (`~/learn_pi2`), once the node has created it.
    pub action: Option<LearnAction>,
}

/// The next thing for the node's main loop: an event of the learning thread, or of the action.
pub enum Next {
    /// Progress or the end of a run.
    Run(Event),
    /// A goal or a cancel of the action.
    Action(ActionEvent),
}

fn now_stamp() -> Time {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Time {
        sec: d.as_secs() as i32,
        nanosec: d.subsec_nanos(),
    }
}

fn failure(message: String) -> LearnPI2Response {
    LearnPI2Response {
        success: false,
        message,
        first_success_rollout: -1,
        ..Default::default()
    }
}

/// The learned trajectory of a skill as a JointTrajectory.
pub fn skill_trajectory(s: &Skill) -> JointTrajectory {
    let n = s.joint_names.len().max(1);
    let k = s.learned_positions.len() / n;
    let times: Vec<f64> = (0..k).map(|i| i as f64 * s.learned_dt).collect();
    let zeros = vec![0.0; s.learned_positions.len()];
    let vel = if s.learned_velocities.len() == s.learned_positions.len() {
        &s.learned_velocities
    } else {
        &zeros
    };
    let acc = if s.learned_accelerations.len() == s.learned_positions.len() {
        &s.learned_accelerations
    } else {
        &zeros
    };
    joint_trajectory(&s.joint_names, &times, &s.learned_positions, vel, acc)
}

/// The reply of a finished run.
pub fn response_of(s: &Skill, path: &Path) -> LearnPI2Response {
    LearnPI2Response {
        success: true,
        message: format!(
            "{} updates of {} rollouts; final policy {}",
            s.updates_done,
            s.rollouts_per_update,
            if s.eval_success.last().copied().unwrap_or(false) {
                "drops the ball in the cup"
            } else {
                "misses the cup"
            }
        ),
        rollout_costs: s.rollout_costs.clone(),
        eval_costs: s.eval_costs.clone(),
        first_success_rollout: s.first_success_rollout.map_or(-1, |f| f as i32),
        trajectory: skill_trajectory(s),
        skill_file: path.display().to_string(),
        library_skill: String::new(),
    }
}

impl LearnService {
    /// Loads and validates the learning config at node start: `explicit` (`--learn-config`)
    /// must load; without it, `learn.toml` beside the node config, else the repository's
    /// config/learn.toml; when neither exists the node runs without learning and `/cdmp/learn`
    /// refuses every request, naming the files it looked for.
    ///
    /// # Errors
    /// A bad config (named), or an explicit one that cannot be read.
    pub fn new(explicit: Option<&Path>, node_config: &Path, domain: u16) -> Result<Self> {
        let (cfg, root, missing) = match explicit {
            Some(p) => (
                Some(LearnConfig::load(p)?),
                crate::paths::repo_root_of(p),
                None,
            ),
            None => {
                let beside = node_config
                    .parent()
                    .unwrap_or(Path::new("."))
                    .join("learn.toml");
                let repo = crate::paths::default_config("learn.toml");
                let found = [beside.clone(), repo.clone()]
                    .into_iter()
                    .find(|p| p.exists());
                match found {
                    Some(p) => (Some(LearnConfig::load(&p)?), crate::paths::repo_root_of(&p), None),
                    None => (
                        None,
                        PathBuf::from("."),
                        Some(format!(
                            "learning is not configured: neither {} nor {} exists (start the node with --learn-config)",
                            beside.display(),
                            repo.display()
                        )),
                    ),
                }
            }
        };
        if let Some(m) = &missing {
            log::warn!("{m}");
        }
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        Ok(Self {
            cfg: cfg.unwrap_or_default(),
            root,
            domain,
            missing,
            busy: Arc::new(AtomicBool::new(false)),
            stop: Arc::new(AtomicBool::new(false)),
            tx,
            rx,
            thread: None,
            action: None,
        })
    }

    fn parse(&self, r: &LearnPI2Request) -> Result<LearnRequest> {
        let task = if r.task.trim().is_empty() {
            TaskKind::BallDrop
        } else {
            super::parse_task(r.task.trim())?
        };
        let rollouts = if r.rollouts_per_update == 0 {
            self.cfg.ball_drop.pi2.rollouts_per_update
        } else {
            r.rollouts_per_update as usize
        };
        let req = LearnRequest {
            task,
            updates: r.updates as usize,
            rollouts,
            noise_std: (r.noise_std != 0.0).then_some(r.noise_std),
            noise_decay: (r.noise_decay != 0.0).then_some(r.noise_decay),
            noise_mode: parse_noise_mode(&r.noise_mode)?,
            seed: r.seed,
        };
        req.pi2_config(&self.cfg.ball_drop.pi2, 0)?;
        Ok(req)
    }

    /// Handles one request: `Some(reply)` at once when it is refused (bad values, busy), `None`
    /// when a learning thread was started (its reply comes as [`Event::Done`]).
    /// `library` is the node's skill library: `from_skill` is looked up there and the learned
    /// skill is named against it ([`super::library::link`]).
    pub fn on_request(
        &mut self,
        id: Option<RmwRequestId>,
        r: &LearnPI2Request,
        library: &Library,
    ) -> Option<LearnPI2Response> {
        if let Some(m) = &self.missing {
            return Some(failure(m.clone()));
        }
        if self.busy.load(Ordering::SeqCst) {
            return Some(failure(
                "a learning run is in progress: one at a time (watch /cdmp/learning_progress)"
                    .into(),
            ));
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let req = match self.parse(r) {
            Ok(q) => q,
            Err(e) => return Some(failure(format!("LearnPI2 request refused: {e:#}"))),
        };
        let link = match super::library::link(r, req.task, library) {
            Ok(l) => l,
            Err(e) => return Some(failure(format!("LearnPI2 request refused: {e}"))),
        };
        self.busy.store(true, Ordering::SeqCst);
        self.stop.store(false, Ordering::SeqCst);
        let (cfg, root, domain) = (self.cfg.clone(), self.root.clone(), self.domain);
        let (busy, stop, tx) = (self.busy.clone(), self.stop.clone(), self.tx.clone());
        let spawned = std::thread::Builder::new()
            .name("cdmp-learn".into())
            .spawn(move || {
                let (resp, full, learned) =
                    match run_job(&cfg, &root, domain, &req, &link, &stop, &tx) {
                        Ok((r, file)) => {
                            let full = r.trajectory.clone();
                            (r, Some(Box::new(full)), Some(Box::new(file)))
                        }
                        Err(e) => (failure(format!("{e:#}")), None, None),
                    };
                busy.store(false, Ordering::SeqCst);
                let _ = tx.send(Event::Done(id, Box::new(resp), full, learned));
            });
        match spawned {
            Ok(h) => {
                self.thread = Some(h);
                None
            }
            Err(e) => {
                self.busy.store(false, Ordering::SeqCst);
                Some(failure(format!("cannot start the learning thread: {e}")))
            }
        }
    }

    /// The next event of the learning thread or of the action (cancel-safe).
    pub async fn next(&mut self) -> Next {
        let action = async {
            match self.action.as_mut() {
                Some(a) => a.next().await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            Some(ev) = self.rx.recv() => Next::Run(ev),
            ev = action => Next::Action(ev),
        }
    }

    /// Handles an action event: a goal starts a run (or is refused), a cancel stops it after the
    /// update in flight.
    pub async fn on_action(&mut self, ev: ActionEvent, library: &Library) {
        if let Some(mut a) = self.action.take() {
            a.handle(ev, self, library).await;
            self.action = Some(a);
        }
    }

    /// Asks a running job to stop after its update in flight (its reply then carries what was
    /// learned until then).
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// Asks a running job to stop after its update in flight and waits up to `wait` for it.
    pub fn shutdown(&mut self, wait: Duration) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let t0 = std::time::Instant::now();
            while !t.is_finished() && t0.elapsed() < wait {
                std::thread::sleep(Duration::from_millis(20));
            }
            if t.is_finished() {
                let _ = t.join();
            } else {
                log::warn!("the learning thread did not stop within {wait:?}");
            }
        }
    }
}

fn run_job(
    cfg: &LearnConfig,
    root: &Path,
    domain: u16,
    req: &LearnRequest,
    link: &LibraryLink,
    stop: &AtomicBool,
    tx: &tokio::sync::mpsc::UnboundedSender<Event>,
) -> Result<(LearnPI2Response, SkillFile)> {
    let mut task = build_task(cfg, root, req.task)?;
    if let Some((name, s)) = &link.from {
        let p =
            initial_policy(name, s, &task).map_err(|e| anyhow!("LearnPI2 request refused: {e}"))?;
        task.goal = p.goal().to_vec();
        task.primitive = p;
    }
    let task = Arc::new(task);
    let dir = root.join(&cfg.learn.skill_dir);
    let from = link.from.as_ref().map(|f| f.0.as_str());
    let path = run_skill_path(&dir, req.task, req.seed, from);
    let resume = match skill::load(&path) {
        Ok(s)
            if s.task == req.task.name() && s.seed == req.seed && s.updates_done < req.updates =>
        {
            log::info!(
                "/cdmp/learn: resuming {} at update {}",
                path.display(),
                s.updates_done
            );
            Some(s)
        }
        _ => None,
    };
    let bridges = cfg.learn.bridges.clone();
    let ros = RosBridges::new(
        domain,
        &format!("cdmp_learner_{}", std::process::id()),
        &bridges,
    )?;
    let alive = ros.wait(Duration::from_secs_f64(cfg.learn.connect_timeout_s));
    if !alive.iter().any(|&a| a) {
        return Err(anyhow!(
            "none of the sim bridges {:?} answered within {} s (ROS_DOMAIN_ID {domain})",
            bridges
                .iter()
                .map(|b| super::transport::service_name(b))
                .collect::<Vec<_>>(),
            cfg.learn.connect_timeout_s
        ));
    }
    let mut eval = BridgeEvaluator::new(
        ros.transport,
        alive,
        task.clone(),
        Duration::from_secs_f64(cfg.learn.timeout_s),
    );
    let mut on_update = |t: &super::Timed<'_>| {
        let p = t.progress;
        let msg = LearningProgress {
            header: Header {
                stamp: now_stamp(),
                frame_id: String::new(),
            },
            task: req.task.name().into(),
            seed: req.seed,
            update: p.update as u32,
            updates_total: p.updates_total as u32,
            rollouts_done: p.rollouts_done as u32,
            cost_mean: p.cost_mean,
            cost_std: p.cost_std,
            cost_min: p.cost_min,
            eval_cost: p.eval_cost,
            eval_success: p.eval_success,
            noise_std: p.noise_std,
        };
        let _ = tx.send(Event::Progress(msg));
    };
    let mut policies = Vec::new();
    let done = super::learn_tracked(
        &task,
        &mut eval,
        req,
        &path,
        resume,
        stop,
        &mut on_update,
        &mut policies,
    );
    let skill = match done {
        Ok(s) => s,
        // stopped between two updates: what was learned until then (the saved skill, resumable)
        // and, for the library, the best-evaluated policy of this session
        Err(e) if stop.load(Ordering::SeqCst) => match skill::load(&path) {
            Ok(s) if s.updates_done > 0 && s.task == req.task.name() && s.seed == req.seed => {
                let mut r = response_of(&s, &path);
                r.success = false;
                r.message = format!("{e:#}");
                let mut file = library_skill(&s, &link.name);
                if let Some((u, c, p)) = best_policy(&s, &policies) {
                    r.message +=
                        &format!("; kept the policy of update {u} (evaluation cost {c:.4})");
                    file.primitive = p.clone();
                }
                return Ok((r, file));
            }
            _ => return Err(e),
        },
        Err(e) => return Err(e),
    };
    let r = response_of(&skill, &path);
    Ok((r, library_skill(&skill, &link.name)))
}
