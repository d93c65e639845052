//! The ball drop's options for deviation studies: the start posture with the torso pitch held
//! (`ball_drop.start_torso_pitch`: the hand at x0 exactly for any torso pitch in the paper's
//! learned range, the default unchanged) and exploration through the tanh bound alone
//! (`ball_drop.kinematic_limits = false`).

mod common;

use std::sync::Arc;

use cdmp::tasks::ball_drop::{BallDropScene, BallDropSettings, BallDropTask};
use nalgebra::Point3;

struct Setup {
    cfg: cdmp::RobotConfig,
    chain: Arc<cdmp::Chain>,
    scene: BallDropScene,
}

fn setup() -> Setup {
    let cfg = common::robot_config();
    let (_, chain) = common::load_chain(&cfg).expect("chain");
    let scenes = common::repo_root().join("config/scenes.toml");
    let scene =
        BallDropScene::from_toml_str(&common::read(&scenes), "config/scenes.toml").expect("scene");
    Setup {
        cfg,
        chain: Arc::new(chain),
        scene,
    }
}

fn build(s: &Setup, pitch: Option<f64>) -> cdmp::Result<BallDropTask> {
    let settings = BallDropSettings {
        start_torso_pitch: pitch,
        ..Default::default()
    };
    BallDropTask::build(&s.cfg, s.chain.clone(), &s.scene, &settings)
}

/// The end effector of the start posture of `t` [m].
fn start_ee(s: &Setup, t: &BallDropTask) -> [f64; 3] {
    let frames = s.chain.forward(&t.start).expect("fk");
    let ee = s.chain.link(&s.cfg.robot.end_effector).expect("ee");
    let p = s.chain.point_position(&frames, ee, &Point3::origin());
    [p.x, p.y, p.z]
}

#[test]
fn held_torso_pitch_starts_the_hand_at_x0() {
    let s = setup();
    let tp = s
        .cfg
        .robot
        .active_joints
        .iter()
        .position(|n| n == "torso_pitch")
        .unwrap();
    for pitch in [-0.25, 0.0, 0.25, 0.29] {
        let t = build(&s, Some(pitch)).unwrap_or_else(|e| panic!("pitch {pitch}: {e}"));
        assert!(
            (t.start[tp] - pitch).abs() <= 1.0001e-4,
            "pitch {pitch}: start torso pitch {}",
            t.start[tp]
        );
        let p = start_ee(&s, &t);
        let err: f64 = p
            .iter()
            .zip(&s.scene.start_ee)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        assert!(err < 1e-4, "pitch {pitch}: hand {p:?} is {err} m from x0");
        for i in 0..t.start.len() {
            assert!(t.limits.contains(i, t.start[i]), "pitch {pitch}, dof {i}");
        }
    }
}

#[test]
fn default_start_is_the_scene_posture() {
    let s = setup();
    let t = build(&s, None).unwrap();
    for (i, n) in s.cfg.robot.active_joints.iter().enumerate() {
        assert_eq!(t.start[i], s.scene.start[n], "{n}");
    }
}

#[test]
fn a_held_pitch_outside_the_bounds_is_named() {
    let s = setup();
    let e = build(&s, Some(0.4)).unwrap_err().to_string();
    assert!(
        e.contains("ball_drop.start_torso_pitch") && e.contains("0.4"),
        "{e}"
    );
}

#[test]
fn exploration_through_tanh_alone_is_an_option() {
    let s = setup();
    let braked = build(&s, None).unwrap();
    assert!(braked.primitive.kinematic_limits().is_some());
    let settings = BallDropSettings {
        kinematic_limits: false,
        ..Default::default()
    };
    let t = BallDropTask::build(&s.cfg, s.chain.clone(), &s.scene, &settings).unwrap();
    assert!(t.primitive.kinematic_limits().is_none());
    assert!(t.primitive.limits().is_some(), "still a CDMP");
}
