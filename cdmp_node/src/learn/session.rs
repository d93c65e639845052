//! The learning loop over sim bridges ([`learn`]): [`cdmp::learning::run_session`] with the
//! skill file written atomically after every update ([`FileCheckpoint`]) and every update timed
//! for the progress reports ([`Timed`]).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{anyhow, Result};
use cdmp::learning::{run_session, Checkpoint, LearnRequest, Observer, Progress, Skill};
use cdmp::tasks::ball_drop::BallDropTask;
use cdmp::{CdmpError, Primitive};

use super::evaluator::BridgeEvaluator;
use super::skill;
use super::transport::Transport;

/// Saves the skill atomically to a file after every update, stamping the run's wall time
/// (that of a resumed skill plus this session's).
pub struct FileCheckpoint {
    path: PathBuf,
    started: Instant,
    wall0: Option<f64>,
    /// The policy after every update saved by this session: (updates done, learned primitive).
    policies: Vec<(usize, Primitive)>,
}

impl FileCheckpoint {
    /// A checkpoint writing `path`.
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            started: Instant::now(),
            wall0: None,
            policies: Vec::new(),
        }
    }
}

impl Checkpoint for FileCheckpoint {
    fn save(&mut self, skill: &mut Skill) -> cdmp::Result<()> {
        let wall0 = *self.wall0.get_or_insert(skill.wall_time_s);
        skill.wall_time_s = wall0 + self.started.elapsed().as_secs_f64();
        if self.policies.last().map(|p| p.0) != Some(skill.updates_done) {
            self.policies
                .push((skill.updates_done, skill.primitive.clone()));
        }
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
    let mut policies = Vec::new();
    learn_tracked(
        task,
        eval,
        req,
        skill_path,
        resume,
        stop,
        on_update,
        &mut policies,
    )
}

/// [`learn`], also keeping in `policies` the policy after every update of this session
/// (updates done, learned primitive), also when it fails or stops.
///
/// # Errors
/// As [`learn`].
#[allow(clippy::too_many_arguments)]
pub fn learn_tracked<T: Transport>(
    task: &BallDropTask,
    eval: &mut BridgeEvaluator<T>,
    req: &LearnRequest,
    skill_path: &Path,
    resume: Option<Skill>,
    stop: &AtomicBool,
    on_update: &mut dyn FnMut(&Timed<'_>),
    policies: &mut Vec<(usize, Primitive)>,
) -> Result<Skill> {
    let mut checkpoint = FileCheckpoint::new(skill_path);
    let mut observer = TimedObserver {
        stop,
        last: Instant::now(),
        on_update,
    };
    let resumed_at = resume.as_ref().map(|s| s.updates_done);
    let r = run_session(task, eval, req, resume, &mut checkpoint, &mut observer);
    *policies = std::mem::take(&mut checkpoint.policies);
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
