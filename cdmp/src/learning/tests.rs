//! Unit tests of the session's request handling.

use super::*;

#[test]
fn names_parse_and_bad_ones_are_named() {
    let e = parse_noise_mode("loud").unwrap_err().to_string();
    assert!(e.contains("noise_mode") && e.contains("'loud'"), "{e}");
    assert_eq!(parse_noise_mode("").unwrap(), None);
    assert_eq!(
        parse_noise_mode("per_step").unwrap(),
        Some(NoiseMode::PerStep)
    );
    let e = "juggle".parse::<TaskKind>().unwrap_err().to_string();
    assert!(e.contains("'juggle'") && e.contains("ball_drop"), "{e}");
    assert_eq!("ball_drop".parse::<TaskKind>().unwrap(), TaskKind::BallDrop);
}

#[test]
fn request_overrides_and_resume_decay() {
    let base = Pi2Config::default();
    let req = LearnRequest {
        task: TaskKind::BallDrop,
        updates: 4,
        rollouts: 3,
        noise_std: Some(base.goal_noise_std * 2.0),
        noise_decay: Some(0.5),
        noise_mode: Some(NoiseMode::PerStep),
        seed: 7,
    };
    let c = req.pi2_config(&base, 0).unwrap();
    assert_eq!(c.rollouts_per_update, 3);
    assert!((c.shape_noise_std - 2.0 * base.shape_noise_std).abs() < 1e-12);
    assert_eq!(c.noise_mode, NoiseMode::PerStep);
    assert_eq!(c.seed, 7);
    let r = req.pi2_config(&base, 2).unwrap();
    assert!((r.goal_noise_std - c.goal_noise_std * 0.25).abs() < 1e-12);
    assert_ne!(r.seed, 7);
    let bad = LearnRequest {
        rollouts: 1,
        ..req.clone()
    };
    assert!(bad
        .pi2_config(&base, 0)
        .unwrap_err()
        .to_string()
        .contains("rollouts_per_update = 1"));
    let bad = LearnRequest { updates: 0, ..req };
    assert!(bad.pi2_config(&base, 0).is_err());
}
