//! FK and point Jacobians against iDynTree (fixture from
//! `tests/fixtures/gen_kinematics_reference.py`): 310 random configurations inside the limits,
//! two chains (torso + left arm, 7 joints; torso + right arm + wrist, 10 joints).

mod common;

use std::collections::HashMap;

use cdmp::kinematics::{Chain, ChainSpec, RobotModel};
use nalgebra::{Matrix3xX, Point3};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    base_position: [f64; 3],
    base_yaw: f64,
    home: HashMap<String, f64>,
    chains: Vec<FixtureChain>,
}

#[derive(Deserialize)]
struct FixtureChain {
    name: String,
    active_joints: Vec<String>,
    samples: Vec<Sample>,
}

#[derive(Deserialize)]
struct Sample {
    q: Vec<f64>,
    frames: HashMap<String, FramePose>,
    points: Vec<PointRef>,
}

#[derive(Deserialize)]
struct FramePose {
    position: [f64; 3],
    rotation: [[f64; 3]; 3],
}

#[derive(Deserialize)]
struct PointRef {
    link: String,
    local: [f64; 3],
    world: [f64; 3],
    jacobian: Vec<Vec<f64>>,
}

const TOL: f64 = 1e-9;

fn fixture() -> Fixture {
    let path = common::repo_root().join("cdmp/tests/fixtures/kinematics_reference.json");
    let text = std::fs::read_to_string(&path).expect("fixture");
    serde_json::from_str(&text).expect("fixture parses")
}

fn check_against(model: &RobotModel, fx: &Fixture) -> (usize, f64, f64) {
    let (mut n_samples, mut worst_pos, mut worst_jac) = (0, 0.0f64, 0.0f64);
    for c in &fx.chains {
        let spec = ChainSpec::new(
            c.active_joints.clone(),
            fx.home.clone(),
            fx.base_position,
            fx.base_yaw,
        );
        let chain = Chain::new(model, &spec).expect("chain");
        let mut frames = chain.frames();
        let mut jac = Matrix3xX::zeros(chain.n_dofs());
        for (si, s) in c.samples.iter().enumerate() {
            chain.update(&s.q, &mut frames).expect("update");
            for (name, f) in &s.frames {
                let id = chain.link(name).expect("link");
                let pose = chain.link_pose(&frames, id);
                let rot = pose.rotation.to_rotation_matrix();
                for r in 0..3 {
                    let dp = (pose.translation.vector[r] - f.position[r]).abs();
                    worst_pos = worst_pos.max(dp);
                    assert!(
                        dp < TOL,
                        "{} sample {si} {name} position[{r}] off by {dp}",
                        c.name
                    );
                    for col in 0..3 {
                        let dr = (rot[(r, col)] - f.rotation[r][col]).abs();
                        assert!(
                            dr < TOL,
                            "{} sample {si} {name} R[{r},{col}] off by {dr}",
                            c.name
                        );
                    }
                }
            }
            for p in &s.points {
                let id = chain.link(&p.link).expect("link");
                let local = Point3::from(p.local);
                let w = chain.point_position(&frames, id, &local);
                for r in 0..3 {
                    let dp = (w[r] - p.world[r]).abs();
                    worst_pos = worst_pos.max(dp);
                    assert!(
                        dp < TOL,
                        "{} sample {si} point on {} off by {dp}",
                        c.name,
                        p.link
                    );
                }
                chain.point_jacobian(&frames, id, &local, &mut jac);
                for r in 0..3 {
                    for k in 0..chain.n_dofs() {
                        let dj = (jac[(r, k)] - p.jacobian[r][k]).abs();
                        worst_jac = worst_jac.max(dj);
                        assert!(
                            dj < TOL,
                            "{} sample {si} J of point on {} [{r},{k}] = {} vs {}",
                            c.name,
                            p.link,
                            jac[(r, k)],
                            p.jacobian[r][k]
                        );
                    }
                }
            }
            n_samples += 1;
        }
    }
    (n_samples, worst_pos, worst_jac)
}

#[test]
fn fk_and_jacobians_match_idyntree_on_the_raw_urdf() {
    let fx = fixture();
    let model = common::model_at(&common::raw_urdf());
    let (n, wp, wj) = check_against(&model, &fx);
    assert!(n >= 200, "only {n} configurations in the fixture");
    eprintln!("{n} configurations: worst position error {wp:e} m, worst Jacobian error {wj:e}");
}

/// The cleaned copy made by `python -m sim_bridge.model` has the same kinematics (checked when
/// it exists).
#[test]
fn cleaned_urdf_has_the_same_kinematics() {
    let cfg = common::robot_config();
    let root = common::repo_root();
    let clean = if cfg.robot.urdf.is_absolute() {
        cfg.robot.urdf.clone()
    } else {
        root.join(&cfg.robot.urdf)
    };
    if !clean.exists() {
        eprintln!(
            "skipped: {} not built (python -m sim_bridge.model)",
            clean.display()
        );
        return;
    }
    let fx = fixture();
    let model = common::model_at(&clean);
    let (n, wp, wj) = check_against(&model, &fx);
    eprintln!("cleaned URDF, {n} configurations: {wp:e} m, {wj:e}");
}
