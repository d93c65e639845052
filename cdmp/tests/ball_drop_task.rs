//! The ball-drop task construction (pure) and PI² on its kinematic stand-in.

mod common;

use std::sync::Arc;

use cdmp::pi2::{ball_drop_cost, Rollout, RolloutCost};
use cdmp::tasks::ball_drop::{BallDropScene, BallDropSettings, BallDropTask};

fn task(settings: &BallDropSettings) -> cdmp::Result<BallDropTask> {
    let cfg = common::robot_config();
    let (_, chain) = common::load_chain(&cfg)?;
    let scenes = common::repo_root().join("config/scenes.toml");
    let scene = BallDropScene::from_toml_str(&common::read(&scenes), "config/scenes.toml")?;
    BallDropTask::build(&cfg, Arc::new(chain), &scene, settings)
}

/// Eq. 40-41 on the kinematic stand-in: joint accelerations as measured, no torques, the
/// outcome of [`BallDropTask::model_outcome`].
fn model_cost(t: &BallDropTask, r: &Rollout) -> cdmp::Result<RolloutCost> {
    let tr = &r.trajectory;
    let (x, ok) = t.model_outcome(tr)?;
    let nd = tr.n_dofs;
    let qdd: Vec<f64> = (0..tr.len())
        .map(|k| {
            tr.accelerations[k * nd..(k + 1) * nd]
                .iter()
                .map(|a| a * a)
                .sum()
        })
        .collect();
    let zeros = vec![0.0; tr.len()];
    let (w, dt) = (&t.settings.weights, t.settings.dt);
    Ok(ball_drop_cost(w, &zeros, &qdd, r.theta_norm_sq, dt, x, ok))
}

#[test]
fn limits_wrong_estimate_and_policy_inside_limits() {
    let s = BallDropSettings::default();
    let t = task(&s).expect("task builds");
    let tp = t
        .joint_names
        .iter()
        .position(|n| n == "torso_pitch")
        .unwrap();
    assert_eq!((t.limits.lower()[tp], t.limits.upper()[tp]), (-0.27, 0.32));
    // the other joints keep the URDF limits, exactly (robot.toml [limits] may only narrow them)
    let el = t.joint_names.iter().position(|n| n == "l_elbow").unwrap();
    assert_eq!(
        (t.limits.lower()[el], t.limits.upper()[el]),
        (0.2617993877991494, 1.8500490071139892)
    );
    // the estimate is 10 cm off the real cup, and the initial policy misses the real cup
    let off: f64 = t
        .cup_estimate
        .iter()
        .zip(&t.cup.position)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    assert!((off - 0.10).abs() < 1e-12, "{off}");
    assert!((t.goal_ee[2] - (t.cup_estimate[2] + s.release_height)).abs() < 2e-3);
    for i in 0..t.start.len() {
        assert!(
            t.limits.contains(i, t.start[i]),
            "start of {}",
            t.joint_names[i]
        );
        assert!(
            t.limits.contains(i, t.goal[i]),
            "goal of {}",
            t.joint_names[i]
        );
    }
    let mut c = t.coupling().unwrap();
    let tr = t
        .primitive
        .rollout(&t.start, &t.goal, &t.rollout_options(), &mut c)
        .unwrap();
    assert_eq!(tr.len(), t.n_samples());
    assert_eq!(t.limit_violations(&tr), 0);
    let (_, hit) = t.model_outcome(&tr).unwrap();
    assert!(!hit, "the initial policy must miss the real cup");
    assert!(t.board.is_some());
}

#[test]
fn bad_settings_name_the_field() {
    let s = BallDropSettings {
        torso_pitch_bounds: [0.3, -0.3],
        ..Default::default()
    };
    let e = task(&s).unwrap_err().to_string();
    assert!(e.contains("torso_pitch_bounds"), "{e}");
    let s = BallDropSettings {
        dt: -1.0,
        ..Default::default()
    };
    let e = task(&s).unwrap_err().to_string();
    assert!(e.contains("ball_drop.dt") && e.contains("-1"), "{e}");
    let bad = "[ball_drop]\nstart_ee = [0, 0, 0]\n";
    let e = BallDropScene::from_toml_str(bad, "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.toml") && e.contains("start"), "{e}");
}

#[test]
fn reply_to_cost_uses_the_paper_weights() {
    let t = task(&BallDropSettings::default()).unwrap();
    let n = 251; // 2.5 s at 10 ms
    let c = t.cost_from_reply(
        0.01,
        &vec![100.0; n],
        &vec![1.0; n],
        0.0,
        [0.312, 0.19, 0.79],
        true,
    );
    assert_eq!(c.per_step.len(), t.n_samples());
    let expected = (1e-3 * 100.0 + 1e-2 * 1.0) * 0.01 * n as f64 + 1.0;
    assert!(
        (c.total() - expected).abs() < 1e-9,
        "{} vs {expected}",
        c.total()
    );
    let miss = t.cost_from_reply(
        0.01,
        &vec![0.0; n],
        &vec![0.0; n],
        0.0,
        [0.312, 0.19, 0.79],
        false,
    );
    assert!((miss.total() - 101.0).abs() < 1e-9);
}

/// PI² with the kinematic stand-in: first success and final success over seeds (also the
/// tuning tool of the noise settings: `cargo test --release --test ball_drop_task -- --nocapture`).
#[test]
fn pi2_finds_the_cup_on_the_model() {
    let mut s = BallDropSettings::default();
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    if let Some(v) = env("BD_GOAL_STD") {
        s.pi2.goal_noise_std = v;
    }
    if let Some(v) = env("BD_SHAPE_STD") {
        s.pi2.shape_noise_std = v;
    }
    if let Some(v) = env("BD_DECAY") {
        s.pi2.noise_decay = v;
    }
    if let Some(v) = env("BD_OFFSET") {
        s.cup_estimate_offset[1] = -v;
    }
    let t = task(&s).unwrap();
    let mut firsts = Vec::new();
    let mut finals = 0;
    let seeds = env("BD_SEEDS").unwrap_or(6.0) as u64;
    let updates = env("BD_UPDATES").unwrap_or(15.0) as usize;
    for seed in 1..=seeds {
        let mut cfg = s.pi2.clone();
        cfg.seed = seed;
        let mut l = t.learner(cfg).unwrap();
        let mut coupling = t.coupling().unwrap();
        let mut n_roll = 0usize;
        let mut first = None;
        let mut eval = |rs: &[Rollout]| -> cdmp::Result<Vec<RolloutCost>> {
            rs.iter()
                .map(|r| {
                    assert_eq!(t.limit_violations(&r.trajectory), 0);
                    model_cost(&t, r)
                })
                .collect()
        };
        let mut last = false;
        for _ in 0..updates {
            let rep = l.next_iter_coupled(&mut eval, &mut coupling).unwrap();
            for ok in &rep.rollout_success {
                n_roll += 1;
                if *ok && first.is_none() {
                    first = Some(n_roll);
                }
            }
            last = rep.eval_success;
        }
        let tr = l.current_trajectory(&mut coupling).unwrap();
        println!(
            "seed {seed}: first success {first:?}, final eval success {last}, miss {:.3} m",
            t.miss_distance(tr.position(tr.len() - 1)).unwrap()
        );
        firsts.push(first);
        finals += last as usize;
    }
    println!("final success {finals}/{seeds}");
    // defaults: every seed succeeds within 15 updates (first successes 2-25 rollouts)
    assert!(firsts.iter().filter(|f| f.is_some()).count() >= seeds as usize - 1);
    assert!(finals >= seeds as usize - 1);
}

#[test]
fn initial_policy_is_the_imitated_straight_line_per_joint() {
    let s = BallDropSettings::default();
    let t = task(&s).unwrap();
    let mut c = t.coupling().unwrap();
    let tr = t
        .primitive
        .rollout(
            &t.start,
            &t.goal,
            &t.rollout_options(),
            &mut cdmp::NoCoupling,
        )
        .unwrap();
    // every joint follows its line start + (goal - start) t / T: the DMP starts at rest, so it
    // lags at first; from a quarter of the movement on it is within 15 % of the joint's travel
    for i in 0..t.start.len() {
        let travel = (t.goal[i] - t.start[i]).abs().max(1e-3);
        for k in 0..tr.len() {
            let u = tr.times[k] / s.duration;
            let line = t.start[i] + (t.goal[i] - t.start[i]) * u;
            let e = (tr.position(k)[i] - line).abs();
            if u >= 0.25 {
                assert!(
                    e < 0.15 * travel,
                    "{} at t = {}: {e} of {travel}",
                    t.joint_names[i],
                    tr.times[k]
                );
            }
        }
        assert!((tr.position(tr.len() - 1)[i] - t.goal[i]).abs() < 0.02 * travel + 1e-4);
    }
    // its parameters are small in state units (the g_N term is then a regulariser, not a wall)
    let l = t.learner(s.pi2.clone()).unwrap();
    assert!(l.theta_norm_sq() < 10.0, "{}", l.theta_norm_sq());
    // with the board coupling it still stays inside the limits
    let tr = t
        .primitive
        .rollout(&t.start, &t.goal, &t.rollout_options(), &mut c)
        .unwrap();
    assert_eq!(t.limit_violations(&tr), 0);
}

#[test]
fn the_plain_dmp_control_is_unbounded_with_the_same_noise_near_the_start() {
    use cdmp::tasks::ball_drop::PolicyKind;
    let s = BallDropSettings {
        policy: PolicyKind::Dmp,
        ..Default::default()
    };
    let t = task(&s).unwrap();
    assert!(t.primitive.limits().is_none() && t.primitive.kinematic_limits().is_none());
    let cfg = t.pi2_config(s.pi2.clone());
    assert_eq!(cfg.dof_noise_scale.len(), t.start.len());
    for (i, k) in cfg.dof_noise_scale.iter().enumerate() {
        // dq/dxi of the CDMP at the start: h (1 - u^2), u the start's place in the range
        let (c, h) = (t.limits.centre(i), t.limits.half_range(i));
        let u = (t.start[i] - c) / h;
        assert!((k - h * (1.0 - u * u)).abs() < 1e-12 && *k > 0.0);
    }
    // the CDMP keeps its own units
    let cdmp_task = task(&BallDropSettings::default()).unwrap();
    assert!(cdmp_task
        .pi2_config(s.pi2.clone())
        .dof_noise_scale
        .is_empty());
    // max_excess / samples_outside on hand-made rows
    let tp = t
        .joint_names
        .iter()
        .position(|n| n == "torso_pitch")
        .unwrap();
    let mut row = t.start.clone();
    row[tp] = -0.30;
    let mut rows = t.start.clone();
    rows.extend_from_slice(&row);
    assert_eq!(t.samples_outside(&rows), 1);
    assert!((t.max_excess(&rows) - 0.03).abs() < 1e-12);
}

/// Seeded: PI² exploration with huge per-step and per-rollout noise, every parameter-cost
/// mode, never leaves the limits (position, velocity, acceleration) with the CDMP, while the
/// plain-DMP control under the same noise does.
#[test]
fn exploration_with_any_noise_stays_inside_the_limits_only_with_the_cdmp() {
    use cdmp::pi2::NoiseMode;
    use cdmp::tasks::ball_drop::{ParameterCost, PolicyKind};
    let mut outside_dmp = 0;
    for (case, (sigma, goal_sigma, mode, pc)) in [
        (0.05, 0.1, NoiseMode::PerStep, ParameterCost::ControlCost),
        (5.0, 3.0, NoiseMode::PerStep, ParameterCost::NoiseFree),
        (50.0, 0.5, NoiseMode::PerRollout, ParameterCost::Noisy),
        (1e3, 20.0, NoiseMode::PerStep, ParameterCost::ControlCost),
    ]
    .into_iter()
    .enumerate()
    {
        for policy in [PolicyKind::Cdmp, PolicyKind::Dmp] {
            let mut s = BallDropSettings {
                policy,
                parameter_cost: pc,
                ..Default::default()
            };
            s.pi2.shape_noise_std = sigma;
            s.pi2.goal_noise_std = goal_sigma;
            s.pi2.noise_mode = mode;
            s.pi2.seed = 100 + case as u64;
            let t = task(&s).unwrap();
            let mut l = t.learner(s.pi2.clone()).unwrap();
            let mut c = t.coupling().unwrap();
            let mut bad = 0;
            let mut eval = |rs: &[Rollout]| -> cdmp::Result<Vec<RolloutCost>> {
                rs.iter()
                    .map(|r| {
                        let tr = &r.trajectory;
                        assert!(tr.is_finite(), "case {case}: not finite");
                        bad += t.limit_violations(tr) + t.kinematic_violations(tr);
                        let (x, ok) = t.model_outcome(tr)?;
                        let z = vec![0.0; tr.len()];
                        Ok(ball_drop_cost(
                            &s.weights,
                            &z,
                            &z,
                            r.theta_norm_sq,
                            s.dt,
                            x,
                            ok,
                        ))
                    })
                    .collect()
            };
            for _ in 0..3 {
                l.next_iter_coupled(&mut eval, &mut c).unwrap();
            }
            match policy {
                PolicyKind::Cdmp => assert_eq!(bad, 0, "case {case}: CDMP left the limits"),
                PolicyKind::Dmp => outside_dmp += bad,
            }
        }
    }
    assert!(
        outside_dmp > 0,
        "the unbounded control must leave the limits under this noise"
    );
}

/// The session overlaps each update's noise-free evaluation with the next update's exploration:
/// K + 1 rollouts per batch after the first, and exactly the same learning as evaluating after
/// every update (same costs, same evaluations, same learned weights).
#[test]
fn overlapped_evaluations_learn_exactly_the_same() {
    use cdmp::learning::{
        run_session, Checkpoint, LearnRequest, Observer, Progress, RolloutRecord, SessionEvaluator,
        Skill, TaskKind,
    };
    use cdmp::pi2::RolloutEvaluator;

    struct Model<'a> {
        t: &'a BallDropTask,
        records: Vec<RolloutRecord>,
        batches: Vec<usize>,
    }
    impl RolloutEvaluator for Model<'_> {
        fn evaluate(&mut self, rs: &[Rollout]) -> cdmp::Result<Vec<RolloutCost>> {
            self.batches.push(rs.len());
            rs.iter()
                .map(|r| {
                    let c = model_cost(self.t, r)?;
                    // the final end-effector position, for the record
                    let x = self.t.model_outcome(&r.trajectory)?.0;
                    self.records.push(RolloutRecord {
                        exploratory: r.exploratory,
                        cost: c.total(),
                        success: c.success,
                        sent_limit_violations: 0,
                        bridge_limit_violations: 0,
                        sent_max_excess_rad: 0.0,
                        measured_limit_violations: 0,
                        measured_max_excess_rad: 0.0,
                        positions: Vec::new(),
                        x_final: x,
                        ball_final: x,
                        wall_time: 0.0,
                    });
                    Ok(c)
                })
                .collect()
        }
    }
    impl SessionEvaluator for Model<'_> {
        fn records(&self) -> &[RolloutRecord] {
            &self.records
        }
        fn set_records(&mut self, r: Vec<RolloutRecord>) {
            self.records = r;
        }
        fn pop_record(&mut self) -> Option<RolloutRecord> {
            self.records.pop()
        }
    }
    struct Keep(Vec<Skill>);
    impl Checkpoint for Keep {
        fn save(&mut self, s: &mut Skill) -> cdmp::Result<()> {
            self.0.push(s.clone());
            Ok(())
        }
    }
    struct Seen(Vec<Progress>);
    impl Observer for Seen {
        fn on_update(&mut self, p: &Progress) {
            self.0.push(p.clone());
        }
    }
    let s = BallDropSettings::default();
    let t = task(&s).unwrap();
    let req = LearnRequest {
        task: TaskKind::BallDrop,
        updates: 4,
        rollouts: 5,
        noise_std: None,
        noise_decay: None,
        noise_mode: None,
        seed: 7,
    };
    let mut m = Model {
        t: &t,
        records: Vec::new(),
        batches: Vec::new(),
    };
    let (mut keep, mut seen) = (Keep(Vec::new()), Seen(Vec::new()));
    let skill = run_session(&t, &mut m, &req, None, &mut keep, &mut seen).unwrap();
    // the initial policy with update 1's exploration, then each update's evaluation with the
    // next one's exploration, the last evaluation alone
    assert_eq!(m.batches, [6, 6, 6, 6, 1]);
    assert_eq!(skill.eval_costs.len(), 4);
    // the initial policy's record is the skill's initial_eval, not one of the learning's; its
    // cost is that of the initial policy executed alone
    let init = skill.initial_eval.as_ref().expect("initial eval");
    assert!(!init.exploratory);
    assert_eq!(skill.records.len(), 4 * 5 + 4);
    let mut alone = Model {
        t: &t,
        records: Vec::new(),
        batches: Vec::new(),
    };
    let r0 = Rollout {
        trajectory: t
            .primitive
            .rollout(
                &t.start,
                &t.goal,
                &t.rollout_options(),
                &mut t.coupling().unwrap(),
            )
            .unwrap(),
        theta_norm_sq: t
            .learner(req.pi2_config(&t.settings.pi2, 0).unwrap())
            .unwrap()
            .theta_norm_sq(),
        exploratory: false,
    };
    alone.evaluate(std::slice::from_ref(&r0)).unwrap();
    assert_eq!(alone.records[0].cost, init.cost);
    // every checkpoint after update 1 has it
    assert!(keep.0.iter().all(|k| k.initial_eval.is_some()));
    assert_eq!(
        seen.0.iter().map(|p| p.update).collect::<Vec<_>>(),
        [1, 2, 3, 4]
    );
    // every checkpoint is loadable: its evaluation complete or one pending
    for k in &keep.0 {
        Skill::from_json(&k.to_json().unwrap(), "checkpoint").unwrap();
    }
    // the same run, evaluated after every update
    let cfg = req.pi2_config(&t.settings.pi2, 0).unwrap();
    let mut l = t.learner(cfg).unwrap();
    let mut c = t.coupling().unwrap();
    let mut m2 = Model {
        t: &t,
        records: Vec::new(),
        batches: Vec::new(),
    };
    let mut costs = Vec::new();
    let mut evals = Vec::new();
    for _ in 0..4 {
        let rep = l.next_iter_coupled(&mut m2, &mut c).unwrap();
        costs.extend(rep.rollout_costs);
        evals.push(rep.eval_cost);
    }
    assert_eq!(skill.rollout_costs, costs);
    assert_eq!(skill.eval_costs, evals);
    assert_eq!(skill.primitive.weights(), l.policy().weights());
    assert_eq!(skill.goal, l.goal());
}
