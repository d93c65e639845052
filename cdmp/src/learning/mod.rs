//! The PI² learning session: a task, an evaluator of rollouts (a simulator, a model), a request
//! (updates, rollouts per update, noise, seed), resume from a saved [`Skill`], a checkpoint after
//! every update through a caller-given [`Checkpoint`], and an [`Observer`] for progress and
//! stopping (the shape of argmin's `Executor` with observers).
//!
//! Pure: the session has no clock, no files and no threads; the caller's checkpoint writes the
//! skill wherever it likes (the node writes it atomically to a file) and may stamp the run's wall
//! time on it.

mod skill;

pub use skill::{RolloutRecord, Skill, FORMAT};

use serde::Serialize;

use crate::error::parse_name;
use crate::pi2::{NoiseMode, Pi2Config, Rollout, RolloutEvaluator};
use crate::tasks::ball_drop::BallDropTask;
use crate::{CdmpError, Result};

/// The learning tasks, by name (`ball_drop`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TaskKind {
    /// The ball drop of the paper (Sec. IV-C).
    BallDrop,
}

impl TaskKind {
    /// Every task.
    pub const ALL: [TaskKind; 1] = [TaskKind::BallDrop];

    /// The task's name (`"ball_drop"`).
    pub fn name(self) -> &'static str {
        match self {
            Self::BallDrop => "ball_drop",
        }
    }
}

impl std::fmt::Display for TaskKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TaskKind {
    type Err = CdmpError;

    fn from_str(s: &str) -> Result<Self> {
        parse_name(s, &Self::ALL.map(|k| (k.name(), k)), |names| {
            format!("task (known tasks: {})", names.join(", "))
        })
    }
}

/// Parses a noise mode (`""`: none given, `per_rollout`, `per_step`).
///
/// # Errors
/// [`CdmpError::UnknownName`] for another string.
pub fn parse_noise_mode(s: &str) -> Result<Option<NoiseMode>> {
    let s = s.trim();
    if s.is_empty() {
        return Ok(None);
    }
    let table = [
        ("per_rollout", NoiseMode::PerRollout),
        ("per_step", NoiseMode::PerStep),
    ];
    parse_name(s, &table, |_| {
        "noise_mode (use 'per_rollout' or 'per_step')".into()
    })
    .map(Some)
}

/// What a learning run is asked to do (the LearnPI2 request or the CLI's arguments).
#[derive(Debug, Clone, PartialEq)]
pub struct LearnRequest {
    /// The task.
    pub task: TaskKind,
    /// Updates in total (including those of a resumed skill).
    pub updates: usize,
    /// Rollouts per update (K).
    pub rollouts: usize,
    /// Initial goal-noise std in exogenous space (the shape noise is scaled alike); `None` =
    /// the task's.
    pub noise_std: Option<f64>,
    /// Decay per update; `None` = the task's.
    pub noise_decay: Option<f64>,
    /// Noise mode; `None` = the task's.
    pub noise_mode: Option<NoiseMode>,
    /// Seed.
    pub seed: u64,
}

fn invalid(field: &str, value: f64, reason: &str) -> CdmpError {
    CdmpError::InvalidParameter {
        field: field.into(),
        value,
        reason: reason.into(),
    }
}

impl LearnRequest {
    /// The PI² settings of this request over `base`, for a run that has done `updates_done`
    /// updates already (the noise decayed as many times; a seed of its own).
    ///
    /// # Errors
    /// [`CdmpError::InvalidParameter`] naming the bad value.
    pub fn pi2_config(&self, base: &Pi2Config, updates_done: usize) -> Result<Pi2Config> {
        if self.updates == 0 || self.updates > 100_000 {
            return Err(invalid(
                "updates",
                self.updates as f64,
                "must be in 1..=100000",
            ));
        }
        if !(2..=1000).contains(&self.rollouts) {
            return Err(invalid(
                "rollouts_per_update",
                self.rollouts as f64,
                "must be in 2..=1000",
            ));
        }
        let mut c = base.clone();
        c.rollouts_per_update = self.rollouts;
        if let Some(s) = self.noise_std {
            if !(s.is_finite() && s > 0.0 && s < 10.0) {
                return Err(invalid("noise_std", s, "must be in (0, 10)"));
            }
            let ratio = s / base.goal_noise_std.max(1e-12);
            c.goal_noise_std = s;
            c.shape_noise_std = base.shape_noise_std * ratio;
        }
        if let Some(d) = self.noise_decay {
            if !(d > 0.0 && d <= 1.0) {
                return Err(invalid("noise_decay", d, "must be in (0, 1]"));
            }
            c.noise_decay = d;
        }
        if let Some(m) = self.noise_mode {
            c.noise_mode = m;
        }
        let decay = c.noise_decay.powi(updates_done as i32);
        c.shape_noise_std *= decay;
        c.goal_noise_std *= decay;
        // a resumed run draws fresh noise: another stream of the same seed
        c.seed = self
            .seed
            .wrapping_add((updates_done as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        c.validate()?;
        Ok(c)
    }

    fn decay(&self, task: &BallDropTask) -> f64 {
        self.noise_decay.unwrap_or(task.settings.pi2.noise_decay)
    }
}

/// Progress after one update.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Progress {
    /// 1-based update index.
    pub update: usize,
    /// Updates in total.
    pub updates_total: usize,
    /// Exploratory rollouts so far.
    pub rollouts_done: usize,
    /// Mean cost of this update's rollouts.
    pub cost_mean: f64,
    /// Their std.
    pub cost_std: f64,
    /// Their minimum.
    pub cost_min: f64,
    /// Noise-free cost after the update.
    pub eval_cost: f64,
    /// Its outcome.
    pub eval_success: bool,
    /// Goal noise std of the update.
    pub noise_std: f64,
    /// Successes among this update's rollouts.
    pub successes: usize,
    /// First successful rollout so far.
    pub first_success: Option<usize>,
}

/// Mean and (population) standard deviation; NaN for an empty slice.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

/// Where the session saves the skill after every update (and may stamp run metadata such as
/// the wall time on it before saving).
pub trait Checkpoint {
    /// Saves `skill`; an error ends the session.
    ///
    /// # Errors
    /// The sink's (e.g. an I/O error naming the file).
    fn save(&mut self, skill: &mut Skill) -> Result<()>;
}

/// Watches a session: progress after every update, and whether to stop before the next one.
pub trait Observer {
    /// Called after every update (after the checkpoint).
    fn on_update(&mut self, progress: &Progress);

    /// Whether to stop before the next update (the skill is saved; the session then ends with
    /// an error saying where it stopped).
    fn stop_requested(&self) -> bool {
        false
    }
}

/// An evaluator that keeps a record of every rollout it executed (what the skill saves).
pub trait SessionEvaluator: RolloutEvaluator {
    /// Every executed rollout so far, in order.
    fn records(&self) -> &[RolloutRecord];
    /// Replaces the records (when resuming).
    fn set_records(&mut self, records: Vec<RolloutRecord>);
    /// Removes and returns the last record.
    fn pop_record(&mut self) -> Option<RolloutRecord>;
}

/// A new skill for `req` on `task` before the first update.
fn new_skill(
    task: &BallDropTask,
    req: &LearnRequest,
    cfg: &Pi2Config,
    learner: &crate::pi2::Pi2,
    initial: &crate::Trajectory,
    initial_eval: Option<RolloutRecord>,
) -> Result<Skill> {
    Ok(Skill {
        format: FORMAT.into(),
        version: 1,
        task: req.task.name().into(),
        seed: req.seed,
        updates_done: 0,
        updates_total: req.updates,
        rollouts_per_update: req.rollouts,
        joint_names: task.joint_names.clone(),
        start: task.start.clone(),
        goal: task.goal.clone(),
        primitive: learner.learned_primitive()?,
        rollout_costs: Vec::new(),
        rollout_success: Vec::new(),
        eval_costs: Vec::new(),
        eval_success: Vec::new(),
        first_success_rollout: None,
        next_noise_std: [cfg.shape_noise_std, cfg.goal_noise_std],
        initial_eval,
        records: Vec::new(),
        learned_positions: initial.positions.clone(),
        learned_velocities: initial.velocities.clone(),
        learned_accelerations: initial.accelerations.clone(),
        initial_positions: initial.positions.clone(),
        learned_dt: task.settings.dt,
        wall_time_s: 0.0,
    })
}

/// Checks that `s` continues `req` on `task`.
fn check_resume(s: &Skill, task: &BallDropTask, req: &LearnRequest) -> Result<()> {
    if s.task != req.task.name() || s.seed != req.seed {
        return Err(CdmpError::InvalidModel {
            source_name: "resumed skill".into(),
            reason: format!(
                "the skill is of task '{}' seed {}, the request of task '{}' seed {}",
                s.task, s.seed, req.task, req.seed
            ),
        });
    }
    if s.joint_names != task.joint_names {
        return Err(CdmpError::InvalidModel {
            source_name: "resumed skill".into(),
            reason: format!(
                "the skill's joints {:?} differ from the task's {:?}",
                s.joint_names, task.joint_names
            ),
        });
    }
    Ok(())
}

/// Runs (or resumes from `resume`) a learning run of `req` on `task`, saving the skill through
/// `checkpoint` after every update and telling `observer`; stops between updates when the
/// observer asks.
///
/// Without `resume`, the initial policy is executed once, noise-free (Fig. 4c), in the first
/// update's batch, which it does not feed (not at all when a stop is requested before the first
/// update, which saves nothing).
///
/// # Errors
/// Bad request values, a failed evaluation (the last checkpoint then holds the last finished
/// update), a failed checkpoint, a stop request ([`CdmpError::Unsupported`] saying where).
pub fn run_session<E: SessionEvaluator>(
    task: &BallDropTask,
    eval: &mut E,
    req: &LearnRequest,
    resume: Option<Skill>,
    checkpoint: &mut dyn Checkpoint,
    observer: &mut dyn Observer,
) -> Result<Skill> {
    let mut coupling = task.coupling()?;
    let initial = task.primitive.rollout(
        &task.start,
        &task.goal,
        &task.rollout_options(),
        &mut coupling,
    )?;
    // the initial policy's noise-free rollout (a fresh run): it does not feed any update, so it
    // runs in the first update's batch (one rollout slot fewer on N > 1 simulators)
    let (mut skill, mut learner, mut initial_rollout) = match resume {
        Some(s) => {
            check_resume(&s, task, req)?;
            let cfg = req.pi2_config(&task.settings.pi2, s.updates_done)?;
            let l = task.learner_from(cfg, s.primitive.clone())?;
            eval.set_records(s.records.clone());
            (s, l, None)
        }
        None => {
            let cfg = req.pi2_config(&task.settings.pi2, 0)?;
            let l = task.learner(cfg.clone())?;
            // |Theta|^2 in the learner's parameter units, as every later evaluation
            let r0 = Rollout {
                trajectory: initial.clone(),
                theta_norm_sq: l.theta_norm_sq(),
                exploratory: false,
            };
            let s = new_skill(task, req, &cfg, &l, &initial, None)?;
            (s, l, Some(r0))
        }
    };
    skill.updates_total = req.updates;
    let decay = req.decay(task);
    // The noise-free evaluation of update u runs in the batch of update u + 1 (it does not feed
    // it), so each update takes ceil((K + 1) / N) rollout slots on N simulators instead of
    // ceil(K / N) + 1. The skill saved after update u has its evaluation pending; it is filled in
    // at the next checkpoint (a resumed skill gets it in its first batch). The initial policy's
    // rollout joins the first batch the same way.
    let mut pending = skill.eval_costs.len() < skill.updates_done;
    let mut pending_noise = skill.next_noise_std[1] / decay;
    // one way out, after the last update or at a stop request between two updates: the
    // pending evaluation then runs alone
    let stopped = loop {
        if skill.updates_done >= req.updates {
            break false;
        }
        if observer.stop_requested() {
            break true;
        }
        let batch = learner.explore(&mut coupling, pending)?;
        let costs = match initial_rollout.take() {
            Some(r0) => {
                let mut all = Vec::with_capacity(batch.rollouts().len() + 1);
                all.push(r0);
                all.extend_from_slice(batch.rollouts());
                let mut costs = eval.evaluate(&all)?;
                costs.remove(0);
                // its record leaves the learning's (it is the skill's initial_eval)
                let mut records = eval.records().to_vec();
                let at = records.len() - all.len();
                skill.initial_eval = Some(records.remove(at));
                eval.set_records(records);
                costs
            }
            None => eval.evaluate(batch.rollouts())?,
        };
        let (rep, ev) = learner.apply(batch, costs)?;
        if let Some(ev) = ev {
            record_evaluation(
                &mut skill,
                eval,
                &ev,
                pending_noise,
                req,
                observer,
                checkpoint,
            )?;
        }
        for ok in &rep.rollout_success {
            if *ok && skill.first_success_rollout.is_none() {
                skill.first_success_rollout = Some(skill.rollout_costs.len() + 1);
            }
            skill.rollout_costs.push(0.0);
        }
        let n0 = skill.rollout_costs.len() - rep.rollout_costs.len();
        skill.rollout_costs[n0..].copy_from_slice(&rep.rollout_costs);
        skill.rollout_success.extend(&rep.rollout_success);
        skill.updates_done += 1;
        let tr = learner.current_trajectory(&mut coupling)?;
        skill.primitive = learner.learned_primitive()?;
        skill.goal = learner.goal();
        skill.learned_positions = tr.positions;
        skill.learned_velocities = tr.velocities;
        skill.learned_accelerations = tr.accelerations;
        skill.records = eval.records().to_vec();
        skill.next_noise_std = [rep.shape_noise_std * decay, rep.goal_noise_std * decay];
        checkpoint.save(&mut skill)?;
        pending = true;
        pending_noise = rep.goal_noise_std;
    };
    if pending {
        let ev = learner.evaluate_current(eval, &mut coupling)?;
        record_evaluation(
            &mut skill,
            eval,
            &ev,
            pending_noise,
            req,
            observer,
            checkpoint,
        )?;
    }
    if stopped {
        return Err(CdmpError::Unsupported {
            what: format!(
                "continuing after {} of {} updates",
                skill.updates_done, req.updates
            ),
            reason: "learning was stopped (the skill is saved)".into(),
        });
    }
    Ok(skill)
}

/// Completes the last update of `skill` with its noise-free evaluation `ev`, saves the skill and
/// reports the update's progress.
fn record_evaluation<E: SessionEvaluator>(
    skill: &mut Skill,
    eval: &E,
    ev: &crate::pi2::RolloutCost,
    noise_std: f64,
    req: &LearnRequest,
    observer: &mut dyn Observer,
    checkpoint: &mut dyn Checkpoint,
) -> Result<()> {
    skill.eval_costs.push(ev.total());
    skill.eval_success.push(ev.success);
    // the evaluation record is kept, the exploratory rollouts of a batch in flight are not yet
    let k = skill.rollouts_per_update;
    let u = skill.eval_costs.len();
    let records = eval.records();
    let done = records
        .iter()
        .rposition(|r| !r.exploratory)
        .map_or(records.len(), |i| i + 1);
    skill.records = records[..done].to_vec();
    checkpoint.save(skill)?;
    let costs = &skill.rollout_costs[(u - 1) * k..(u * k).min(skill.rollout_costs.len())];
    let successes = skill.rollout_success[(u - 1) * k..(u * k).min(skill.rollout_success.len())]
        .iter()
        .filter(|&&b| b)
        .count();
    let (m, s) = mean_std(costs);
    observer.on_update(&Progress {
        update: u,
        updates_total: req.updates,
        rollouts_done: u * k,
        cost_mean: m,
        cost_std: s,
        cost_min: costs.iter().copied().fold(f64::INFINITY, f64::min),
        eval_cost: ev.total(),
        eval_success: ev.success,
        noise_std,
        successes,
        first_success: skill.first_success_rollout,
    });
    Ok(())
}

#[cfg(test)]
mod tests;
