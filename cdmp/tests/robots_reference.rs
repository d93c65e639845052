//! The Franka Panda and the KUKA iiwa (config/robots/*.toml, the URDFs of pybullet_data): FK of
//! the end effector and the monitored links and the end effector's Jacobian against pybullet's
//! (fixtures `sim_bridge/tests/data/kinematics_reference_{panda,iiwa}.json`, written by
//! `python -m sim_bridge.reference --config config/robots/<robot>.toml`). pybullet reports link
//! frames in single precision: the tolerance is 2e-6 m.

mod common;

use std::collections::HashMap;

use nalgebra::{Matrix3xX, Point3};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    end_effector: String,
    active_joints: Vec<String>,
    samples: Vec<Sample>,
}

#[derive(Deserialize)]
struct Sample {
    q: Vec<f64>,
    ee_position: [f64; 3],
    ee_jacobian: Vec<Vec<f64>>,
    links: HashMap<String, LinkPose>,
}

#[derive(Deserialize)]
struct LinkPose {
    position: [f64; 3],
}

fn check(robot: &str) {
    let root = common::repo_root();
    let cfg = common::robot_config_at(format!("config/robots/{robot}.toml"));
    let (_, chain) = common::load_chain(&cfg).unwrap_or_else(|e| {
        panic!("{robot}: {e} (the prepared URDF is made by `python -m sim_bridge.robots`, launch_scripts/setup.sh)")
    });
    let text = std::fs::read_to_string(root.join(format!(
        "sim_bridge/tests/data/kinematics_reference_{robot}.json"
    )))
    .expect("fixture");
    let fx: Fixture = serde_json::from_str(&text).expect("fixture parses");
    assert_eq!(fx.active_joints, cfg.robot.active_joints);
    let ee = chain.link(&fx.end_effector).expect("end effector");
    let mut frames = chain.frames();
    let mut jac = Matrix3xX::zeros(chain.n_dofs());
    let (mut worst_p, mut worst_j) = (0.0f64, 0.0f64);
    assert!(fx.samples.len() >= 10);
    for (si, s) in fx.samples.iter().enumerate() {
        chain.update(&s.q, &mut frames).expect("update");
        let p = chain.point_position(&frames, ee, &Point3::origin());
        for r in 0..3 {
            worst_p = worst_p.max((p[r] - s.ee_position[r]).abs());
        }
        chain.point_jacobian(&frames, ee, &Point3::origin(), &mut jac);
        for r in 0..3 {
            for k in 0..chain.n_dofs() {
                worst_j = worst_j.max((jac[(r, k)] - s.ee_jacobian[r][k]).abs());
            }
        }
        for (name, l) in &s.links {
            let id = chain.link(name).expect("link");
            let w = chain.point_position(&frames, id, &Point3::origin());
            for r in 0..3 {
                let d = (w[r] - l.position[r]).abs();
                worst_p = worst_p.max(d);
                assert!(d < 2e-6, "{robot} sample {si} {name}[{r}] off by {d}");
            }
        }
    }
    eprintln!(
        "{robot}: {} configurations, worst position error {worst_p:e} m, worst Jacobian error {worst_j:e}",
        fx.samples.len()
    );
    assert!(worst_p < 2e-6, "{robot}: end effector off by {worst_p} m");
    assert!(worst_j < 1e-5, "{robot}: Jacobian off by {worst_j}");
}

#[test]
fn panda_kinematics_match_pybullet() {
    check("panda");
}

#[test]
fn iiwa_kinematics_match_pybullet() {
    check("iiwa");
}
