//! The Rust half of the Python package's parity tests: the fixtures in `tests/fixtures/` that
//! the Python tests (`cdmp_py/tests/test_py_*.py`) compare against.
//!
//! * `pi2_reference.json`: a PI² session of the core (seeded, costs per sample computed here the
//!   way the Python test computes them); `test_py_pi2.py` runs the same session through
//!   `cdmp.Pi2` and must reproduce every rollout, weight and goal bit for bit.
//! * `skill_node.json`: a `cdmp.skill` file as the node writes it (`Skill::to_json`, what
//!   `cdmp_node`'s `learn::skill::save` stores) holding the session's learned primitive;
//!   `test_py_json.py` loads it with `cdmp.Primitive.load`.
//! * `python_primitive.json`: written by the Python side (`test_py_json.py`); read here by the
//!   core's loaders, which must give the rollout Python computed.
//!
//! A fixture that no longer matches fails the test; `CDMP_REGEN_FIXTURES=1 cargo test -p
//! cdmp_py --test fixtures` rewrites the two Rust-made ones after an intended change.

use std::path::PathBuf;

use cdmp::learning::{Skill, FORMAT};
use cdmp::pi2::{Pi2, Pi2Config, RolloutCost};
use cdmp::{DmpConfig, Limits, NoCoupling, Primitive, RolloutOptions, Trajectory};
use serde_json::{json, Value};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("fixtures")
        .join(name)
}

/// Compares `value` with the checked-in fixture `name` (or rewrites it when asked).
fn check_or_write(name: &str, value: &Value) {
    let path = fixture(name);
    if std::env::var("CDMP_REGEN_FIXTURES").as_deref() == Ok("1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, serde_json::to_string_pretty(value).unwrap() + "\n").unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (CDMP_REGEN_FIXTURES=1 writes it)", path.display()));
    let stored: Value = serde_json::from_str(&text).unwrap();
    assert!(
        stored == *value,
        "{} differs from what the core computes now; after an intended change rewrite it with \
         CDMP_REGEN_FIXTURES=1 cargo test -p cdmp_py --test fixtures",
        path.display()
    );
}

/// Per-sample cost `sum_i (y_i - target_i)^2`, summed in DoF order from 0 (the Python test adds
/// the same products in the same order, so the costs are the same bits).
fn cost(tr: &Trajectory, target: &[f64]) -> RolloutCost {
    let per_step = tr
        .positions
        .chunks_exact(tr.n_dofs)
        .map(|y| {
            let mut c = 0.0;
            for (v, t) in y.iter().zip(target) {
                let d = v - t;
                c += d * d;
            }
            c
        })
        .collect();
    RolloutCost {
        per_step,
        terminal: 0.0,
        success: false,
    }
}

/// The session both languages run (`test_py_pi2.py` reads these settings from the fixture).
fn session() -> Value {
    json!({
        "start": [0.1, -0.2],
        "goal": [0.6, 0.3],
        "duration": 1.0,
        "n_basis": 10,
        "limits": [[-0.3, -0.5], [0.8, 0.5]],
        "target": [0.7, -0.1],
        "shape_std": 50.0,
        "goal_std": 0.1,
        "rollouts": 5,
        "seed": 7,
        "noise_decay": 0.9,
        "dt": 0.01,
        "updates": 3,
    })
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn pi2_reference_and_node_skill_file() {
    let s = session();
    let (start, goal, target) = (
        floats(&s["start"]),
        floats(&s["goal"]),
        floats(&s["target"]),
    );
    let limits = Limits::new(floats(&s["limits"][0]), floats(&s["limits"][1])).unwrap();
    let cfg = DmpConfig::with_basis(s["n_basis"].as_u64().unwrap() as usize);
    let p = Primitive::min_jerk(&cfg, &start, &goal, 1.0, Some(limits.clone())).unwrap();
    let pcfg = Pi2Config {
        rollouts_per_update: 5,
        shape_noise_std: 50.0,
        goal_noise_std: 0.1,
        noise_decay: 0.9,
        seed: 7,
        ..Pi2Config::default()
    };
    let opts = RolloutOptions {
        dt: 0.01,
        duration: None,
        tau: None,
    };
    let mut pi2 = Pi2::new(pcfg, p.clone(), &start, &goal, opts).unwrap();
    let mut updates = Vec::new();
    let mut all_costs = Vec::new();
    for _ in 0..3 {
        let batch = pi2.explore(&mut NoCoupling, false).unwrap();
        let rollouts: Vec<Vec<f64>> = batch
            .rollouts()
            .iter()
            .map(|r| r.trajectory.positions.clone())
            .collect();
        for r in batch.rollouts() {
            assert_eq!(r.trajectory.limit_violations(&limits), 0);
        }
        let costs: Vec<RolloutCost> = batch
            .rollouts()
            .iter()
            .map(|r| cost(&r.trajectory, &target))
            .collect();
        let (report, _) = pi2.apply(batch, costs).unwrap();
        all_costs.extend(report.rollout_costs.iter().copied());
        updates.push(json!({
            "rollout_positions": rollouts,
            "rollout_costs": report.rollout_costs,
            "weights": pi2.policy().weights(),
            "goal": pi2.goal(),
        }));
    }
    let learned = pi2.learned_primitive().unwrap();
    let final_tr = pi2.current_trajectory(&mut NoCoupling).unwrap();
    check_or_write(
        "pi2_reference.json",
        &json!({
            "session": s,
            "primitive": serde_json::from_str::<Value>(&p.to_json()).unwrap(),
            "updates": updates,
        }),
    );
    // the node's learning-run file format (cdmp_node::learn::skill::save writes Skill::to_json)
    let n = learned.n_dofs();
    let skill = Skill {
        format: FORMAT.into(),
        version: 1,
        task: "ball_drop".into(),
        seed: 7,
        updates_done: 3,
        updates_total: 3,
        rollouts_per_update: 5,
        joint_names: vec!["j0".into(), "j1".into()],
        start: start.clone(),
        goal: pi2.goal(),
        primitive: learned,
        rollout_costs: all_costs.clone(),
        rollout_success: vec![false; all_costs.len()],
        eval_costs: vec![cost(&final_tr, &target).per_step.iter().sum(); 3],
        eval_success: vec![false; 3],
        first_success_rollout: None,
        next_noise_std: [50.0 * 0.9f64.powi(3), 0.1 * 0.9f64.powi(3)],
        initial_eval: None,
        records: Vec::new(),
        learned_positions: final_tr.positions.clone(),
        learned_velocities: final_tr.velocities.clone(),
        learned_accelerations: final_tr.accelerations.clone(),
        initial_positions: vec![0.0; final_tr.len() * n],
        learned_dt: 0.01,
        wall_time_s: 0.0,
    };
    let text = skill.to_json().unwrap();
    assert!(Skill::from_json(&text, "skill").is_ok());
    check_or_write("skill_node.json", &serde_json::from_str(&text).unwrap());
}

#[test]
fn a_primitive_written_by_python_loads_in_the_core() {
    let path = fixture("python_primitive.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (CDMP_REGEN_FIXTURES=1 pytest cdmp_py/tests/test_py_json.py writes it)",
            path.display()
        )
    });
    let f: Value = serde_json::from_str(&text).unwrap();
    let doc = serde_json::to_string(&f["primitive"]).unwrap();
    let p = Primitive::from_json(&doc).unwrap();
    let opts = RolloutOptions {
        dt: f["dt"].as_f64().unwrap(),
        duration: None,
        tau: None,
    };
    let tr = p
        .rollout(
            &floats(&f["start"]),
            &floats(&f["goal"]),
            &opts,
            &mut NoCoupling,
        )
        .unwrap();
    let limits = p.limits().expect("a CDMP");
    assert_eq!(tr.limit_violations(limits), 0);
    let k = p
        .kinematic_limits()
        .expect("with velocity and acceleration limits");
    assert_eq!(tr.kinematic_violations(k), 0);
    // the same bits as the rollout Python computed
    assert_eq!(tr.positions, floats(&f["positions"]));
    assert_eq!(tr.velocities, floats(&f["velocities"]));
    // and inside a node skill file, the node's loader reads it
    let mut skill: Value =
        serde_json::from_str(&std::fs::read_to_string(fixture("skill_node.json")).unwrap())
            .unwrap();
    skill["primitive"] = f["primitive"].clone();
    skill["start"] = f["start"].clone();
    skill["goal"] = f["goal"].clone();
    let s = Skill::from_json(&skill.to_string(), "skill with the Python primitive").unwrap();
    assert_eq!(s.primitive, p);
}
