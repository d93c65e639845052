//! `/cdmp/learn` (cdmp_msgs/srv/LearnPI2) and `/cdmp/learning_progress` in the node: a learning
//! run goes to a thread of its own (with its own DDS participant and bridge clients), so the node
//! keeps serving while it learns; the thread reports progress and the final reply through a
//! channel that the node's main loop selects on.
//!
//! One run at a time: a request while one runs is refused at once. A request whose skill file
//! (`<skill_dir>/skill_<task>_seed<S>.json`) holds fewer updates of the same task and seed
//! resumes it (a retry after a failure continues from the last saved update).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{anyhow, Result};
use ros2_client::RmwRequestId;

use super::evaluator::BridgeEvaluator;
use super::{build_task, skill, skill_path, LearnConfig, RosBridges};
use crate::ros::convert::joint_trajectory;
use crate::ros::msgs::{
    Header, JointTrajectory, LearnPI2Request, LearnPI2Response, LearningProgress, Time,
};
use cdmp::learning::{parse_noise_mode, LearnRequest, Skill, TaskKind};

/// The full learned trajectory of the last run (latched: reliable, transient local), relative
/// to the node's namespace (`state::Topics::learned_trajectory` is the resolved name).
pub const LEARNED_TOPIC: &str = "learned_trajectory";

/// Largest serialized LearnPI2 reply [bytes]. ros2-client 0.12 / RustDDS 0.15 service replies
/// that need DATA_FRAG fragmentation (above ~1.4 KB) never reach rmw_fastrtps (rclpy) clients
/// (measured here: a 2 KB reply is lost, 0.3 KB arrives), so the reply carries what fits in one
/// datagram: the cost histories, and the learned trajectory decimated to as many points as fit
/// (at least its first and last); the full trajectory goes out on [`LEARNED_TOPIC`] and into the
/// skill file.
pub const REPLY_BUDGET: usize = 1300;

/// Conservative CDR size of a string.
fn cdr_str(s: &str) -> usize {
    8 + s.len()
}

/// Conservative CDR size of a sequence of `n` f64.
fn cdr_f64s(n: usize) -> usize {
    8 + 8 * n
}

/// Conservative CDR size of a reply.
pub fn reply_size(r: &LearnPI2Response) -> usize {
    let t = &r.trajectory;
    let points: usize = t
        .points
        .iter()
        .map(|p| {
            cdr_f64s(p.positions.len())
                + cdr_f64s(p.velocities.len())
                + cdr_f64s(p.accelerations.len())
                + cdr_f64s(p.effort.len())
                + 8
        })
        .sum();
    8 + cdr_str(&r.message)
        + cdr_f64s(r.rollout_costs.len())
        + cdr_f64s(r.eval_costs.len())
        + 4
        + 16
        + cdr_str(&t.header.frame_id)
        + 4
        + t.joint_names.iter().map(|n| cdr_str(n)).sum::<usize>()
        + 4
        + points
        + cdr_str(&r.skill_file)
}

/// Shrinks `r` to at most `budget` bytes: the trajectory keeps positions only, decimated to the
/// points that fit (first and last always); when even the cost history does not fit, it keeps
/// its latest entries and the message says so.
pub fn fit_reply(r: &mut LearnPI2Response, budget: usize) {
    if reply_size(r) <= budget {
        return;
    }
    let full = std::mem::take(&mut r.trajectory.points);
    let n = full.len();
    r.message.push_str(&format!(
        " (trajectory decimated from {n} points, positions only; full: {LEARNED_TOPIC})"
    ));
    let mut shrunk: Vec<_> = full
        .into_iter()
        .map(|mut p| {
            p.velocities.clear();
            p.accelerations.clear();
            p.effort.clear();
            p
        })
        .collect();
    let per_point = shrunk
        .first()
        .map_or(0, |p| cdr_f64s(p.positions.len()) + 32);
    let base = reply_size(r);
    let room = budget.saturating_sub(base) / per_point.max(1);
    if n > 0 {
        let keep = room.clamp(2.min(n), n);
        let idx: Vec<usize> = if keep >= n {
            (0..n).collect()
        } else {
            (0..keep)
                .map(|i| (i * (n - 1) + (keep - 1) / 2) / (keep - 1).max(1))
                .collect()
        };
        let mut pts = Vec::with_capacity(idx.len());
        for (j, &i) in idx.iter().enumerate() {
            if j == 0 || i != idx[j - 1] {
                pts.push(std::mem::take(&mut shrunk[i]));
            }
        }
        r.trajectory.points = pts;
    }
    if reply_size(r) > budget && !r.rollout_costs.is_empty() {
        r.message
            .push_str(" (rollout_costs: the latest only; all in the skill file)");
    }
    while reply_size(r) > budget && !r.rollout_costs.is_empty() {
        let drop = (reply_size(r) - budget)
            .div_ceil(8)
            .min(r.rollout_costs.len());
        r.rollout_costs.drain(..drop);
    }
}

/// What the learning thread tells the node.
pub enum Event {
    /// After every update.
    Progress(LearningProgress),
    /// The reply to the request `id` (fitted to [`REPLY_BUDGET`]) and the full learned
    /// trajectory (for [`LEARNED_TOPIC`]).
    Done(
        RmwRequestId,
        Box<LearnPI2Response>,
        Option<Box<JointTrajectory>>,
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
    pub fn on_request(
        &mut self,
        id: RmwRequestId,
        r: &LearnPI2Request,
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
        self.busy.store(true, Ordering::SeqCst);
        let (cfg, root, domain) = (self.cfg.clone(), self.root.clone(), self.domain);
        let (busy, stop, tx) = (self.busy.clone(), self.stop.clone(), self.tx.clone());
        let spawned = std::thread::Builder::new()
            .name("cdmp-learn".into())
            .spawn(move || {
                let (mut resp, full) = match run_job(&cfg, &root, domain, &req, &stop, &tx) {
                    Ok(r) => {
                        let full = r.trajectory.clone();
                        (r, Some(Box::new(full)))
                    }
                    Err(e) => (failure(format!("{e:#}")), None),
                };
                fit_reply(&mut resp, REPLY_BUDGET);
                busy.store(false, Ordering::SeqCst);
                let _ = tx.send(Event::Done(id, Box::new(resp), full));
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
    stop: &AtomicBool,
    tx: &tokio::sync::mpsc::UnboundedSender<Event>,
) -> Result<LearnPI2Response> {
    let task = Arc::new(build_task(cfg, root, req.task)?);
    let dir = root.join(&cfg.learn.skill_dir);
    let path = skill_path(&dir, req.task, req.seed);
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
    let skill = super::learn(&task, &mut eval, req, &path, resume, stop, &mut on_update)?;
    let r = response_of(&skill, &path);
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::JointTrajectoryPoint;

    fn reply(n_points: usize, n_costs: usize) -> LearnPI2Response {
        let names: Vec<String> = (0..7).map(|i| format!("joint_number_{i}")).collect();
        LearnPI2Response {
            success: true,
            message: "12 updates of 5 rollouts; final policy drops the ball in the cup".into(),
            rollout_costs: (0..n_costs).map(|i| i as f64).collect(),
            eval_costs: vec![1.0; 12],
            first_success_rollout: 3,
            trajectory: JointTrajectory {
                joint_names: names,
                points: (0..n_points)
                    .map(|k| JointTrajectoryPoint {
                        positions: vec![k as f64; 7],
                        velocities: vec![0.0; 7],
                        accelerations: vec![0.0; 7],
                        ..Default::default()
                    })
                    .collect(),
                ..Default::default()
            },
            skill_file: "/work/results/ball_drop/skills/skill_ball_drop_seed1.json".into(),
        }
    }

    #[test]
    fn replies_fit_one_datagram_keeping_the_ends() {
        let mut r = reply(201, 60);
        assert!(reply_size(&r) > 10_000);
        fit_reply(&mut r, REPLY_BUDGET);
        assert!(reply_size(&r) <= REPLY_BUDGET, "{}", reply_size(&r));
        assert_eq!(r.rollout_costs.len(), 60);
        let p = &r.trajectory.points;
        assert!(p.len() >= 2);
        assert_eq!(p[0].positions[0], 0.0);
        assert_eq!(p[p.len() - 1].positions[0], 200.0);
        assert!(p.iter().all(|q| q.velocities.is_empty()));
        assert!(r.message.contains("from 201 points"));
        // a long history keeps its latest entries
        let mut r = reply(201, 1000);
        fit_reply(&mut r, REPLY_BUDGET);
        assert!(reply_size(&r) <= REPLY_BUDGET);
        assert_eq!(r.rollout_costs.last(), Some(&999.0));
        assert!(r.message.contains("the latest only"));
        // a small reply is untouched
        let mut r = reply(3, 6);
        let before = r.clone();
        fit_reply(&mut r, 100_000);
        assert_eq!(r, before);
    }
}
