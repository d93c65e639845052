//! `cdmp reach-model` (issue 3): the reaching task with link avoidance on the model alone.

#[path = "../../cdmp/tests/common/mod.rs"]
mod common;

use std::process::Command;

#[test]
fn reach_model_avoids_the_board_and_stays_inside_the_limits() {
    let out = tempfile::tempdir().expect("tempdir");
    let root = common::repo_root();
    let status = Command::new(env!("CARGO_BIN_EXE_cdmp"))
        .arg("reach-model")
        .arg("--out")
        .arg(out.path())
        .arg("--config")
        .arg(root.join("config/robot.toml"))
        .arg("--urdf")
        .arg(common::raw_urdf())
        .output()
        .expect("run cdmp reach-model");
    assert!(
        status.status.success(),
        "cdmp reach-model failed: {}",
        String::from_utf8_lossy(&status.stderr)
    );
    let text = std::fs::read_to_string(out.path().join("summary.json")).expect("summary.json");
    let s: serde_json::Value = serde_json::from_str(&text).expect("summary parses");
    let f = |k: &str| {
        s[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing in {text}"))
    };
    let u = |k: &str| {
        s[k].as_u64()
            .unwrap_or_else(|| panic!("{k} missing in {text}"))
    };
    assert!(f("ik_residual_m") < 1e-3);
    assert!(
        f("distance_without_m") < 0.0,
        "no collision without coupling: {text}"
    );
    assert!(
        f("distance_with_m") > 0.0,
        "still colliding with coupling: {text}"
    );
    assert!(f("ee_error_m") < 0.01, "end effector off the goal: {text}");
    assert_eq!(u("strong_field_cdmp_violations"), 0, "{text}");
    assert!(u("strong_field_dmp_violations") > 0, "{text}");
    for png in ["reach_model_distance.png", "reach_model_strong_field.png"] {
        let meta = std::fs::metadata(out.path().join(png)).expect(png);
        assert!(meta.len() > 1000, "{png} is empty");
    }
    let table = std::fs::read_to_string(out.path().join("table.md")).expect("table.md");
    assert!(table.contains("-1.37 cm"), "{table}");
}
