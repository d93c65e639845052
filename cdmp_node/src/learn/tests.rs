//! Tests of the learning job: a bridge made of the kinematic model, the config and its overrides.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use cdmp::learning::{LearnRequest, TaskKind};
use cdmp::tasks::ball_drop::BallDropTask;

use super::evaluator::BridgeEvaluator;
use super::transport::{self, Transport};
use super::{build_task, learn, skill, LearnConfig};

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
    ) -> std::result::Result<crate::ros::msgs::ExecuteRolloutResponse, transport::CallError> {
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
