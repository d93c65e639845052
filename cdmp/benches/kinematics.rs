//! criterion benchmarks of the kinematics and the coupling terms on the iCub (torso + left arm,
//! 7 joints, raw URDF of the icub-models wheel in `.venv`): FK, FK + end-effector Jacobian,
//! one evaluation of the end-effector (Eq. 7) and link (Eq. 12) terms, and one 2000-step
//! (1 ms) CDMP rollout with the link coupling against a board.

use std::path::PathBuf;
use std::sync::Arc;

use cdmp::coupling::{
    BoardField, CartesianField, DistancePotential, EndEffectorCoupling, LinkCapsule, LinkCoupling,
    ModelLinkDistances,
};
use cdmp::kinematics::{solve_position, BoxObstacle, IkOptions};
use cdmp::{
    Chain, Coupling, CouplingInput, DmpConfig, Primitive, RobotConfig, RobotModel, RolloutOptions,
};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry3, Matrix3xX, Point3, Vector3};
use std::hint::black_box;

/// The text of the file at `path` (the library reads no files).
fn read(path: &std::path::Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn setup() -> (RobotConfig, PathBuf, Arc<Chain>) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let robot_toml = root.join("config/robot.toml");
    let cfg = RobotConfig::from_toml_str(&read(&robot_toml), "config/robot.toml").expect("config");
    let urdf = std::env::var_os("CDMP_ICUB_URDF")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            root.join(".venv/share/iCub/robots")
                .join(&cfg.robot.model)
                .join("model.urdf")
        });
    let model = RobotModel::from_urdf_str(&read(&urdf), "URDF").expect("URDF");
    let chain = Arc::new(Chain::new(&model, &cfg.chain_spec()).expect("chain"));
    (cfg, urdf, chain)
}

fn benches(c: &mut Criterion) {
    let (cfg, urdf, chain) = setup();
    let n = chain.n_dofs();
    let ee = chain.link(&cfg.robot.end_effector).unwrap();
    let q: Vec<f64> = chain.home().iter().map(|v| v + 0.1).collect();
    let dq = vec![0.0; n];
    let mut frames = chain.frames();
    let mut jac = Matrix3xX::zeros(n);

    let mut g = c.benchmark_group("kinematics");
    g.sample_size(10);
    g.bench_function("load_icub_urdf", |b| {
        b.iter(|| {
            let text = std::fs::read_to_string(black_box(&urdf)).unwrap();
            black_box(RobotModel::from_urdf_str(&text, "URDF").unwrap())
        })
    });
    g.finish();

    c.bench_function("kinematics/fk_7dof", |b| {
        b.iter(|| chain.update(black_box(&q), &mut frames).unwrap())
    });
    c.bench_function("kinematics/fk_plus_ee_jacobian_7dof", |b| {
        b.iter(|| {
            chain.update(black_box(&q), &mut frames).unwrap();
            chain.point_jacobian(&frames, ee, &Point3::origin(), &mut jac);
            black_box(&jac);
        })
    });

    // the reaching task: IK goal, board across the upper arm at the final pose
    let limits = cfg.active_limits(&chain).unwrap();
    let home = cfg.active_home();
    let sol = solve_position(
        &chain,
        &limits,
        ee,
        &Point3::origin(),
        &Point3::new(0.350, 0.091, 0.853),
        &home,
        &IkOptions::default(),
    )
    .unwrap();
    c.bench_function("kinematics/ik_paper_point", |b| {
        b.iter(|| {
            black_box(
                solve_position(
                    &chain,
                    &limits,
                    ee,
                    &Point3::origin(),
                    &Point3::new(0.350, 0.091, 0.853),
                    &home,
                    &IkOptions::default(),
                )
                .unwrap(),
            )
        })
    });
    let capsule = LinkCapsule::between_frames(
        &chain,
        &sol.q,
        "l_upper_arm",
        "l_shoulder_3",
        "l_elbow_1",
        0.03,
    )
    .unwrap();
    let f = chain.forward(&sol.q).unwrap();
    let pose = chain.link_pose(&f, capsule.link);
    let mid = pose * Point3::from((capsule.a.coords + capsule.b.coords) * 0.5);
    let board = BoxObstacle::new(
        Isometry3::translation(mid.x, mid.y + 0.03 - 0.0137 + 0.004, mid.z),
        Vector3::new(0.15, 0.004, 0.15),
    )
    .unwrap();
    let src = ModelLinkDistances {
        capsules: vec![capsule],
        obstacles: vec![("board/0".into(), board)],
    };
    let potential = DistancePotential::Constant {
        strength: 3.0,
        influence: 0.05,
    };
    let mut link =
        LinkCoupling::new(chain.clone(), &cfg.robot.end_effector, src, potential).unwrap();
    let mut ddq = vec![0.0; n];
    let input = CouplingInput {
        t: 0.0,
        s: 1.0,
        q: &sol.q,
        dq: &dq,
    };
    link.joint_acceleration(&input, &mut ddq);
    assert!(
        ddq.iter().any(|&v| v != 0.0),
        "the field must act in the benchmark"
    );
    c.bench_function("coupling/link_eq12_capsule_box", |b| {
        b.iter(|| link.joint_acceleration(black_box(&input), &mut ddq))
    });
    let mut ee_term = EndEffectorCoupling::new(
        chain.clone(),
        &cfg.robot.end_effector,
        vec![CartesianField::Board(BoardField {
            surface_z: 0.9,
            edge_y: 0.0,
            side: 1.0,
            goal_z: 0.8,
            beta_y: 0.5,
            beta_z: 0.05,
            alpha: 1.0,
            min_gap: 1e-3,
            max_acceleration: 100.0,
        })],
    )
    .unwrap();
    c.bench_function("coupling/end_effector_eq7_board", |b| {
        b.iter(|| ee_term.joint_acceleration(black_box(&input), &mut ddq))
    });

    let prim = Primitive::min_jerk(
        &DmpConfig::default(),
        &home,
        &sol.q,
        2.0,
        Some(limits.clone()),
    )
    .unwrap();
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(2.0),
        tau: Some(2.0),
    };
    let mut g = c.benchmark_group("rollout");
    g.sample_size(20);
    g.bench_function("cdmp_7dof_2000_steps_link_coupled", |b| {
        b.iter(|| black_box(prim.rollout(&home, &sol.q, &opts, &mut link).unwrap()))
    });
    g.bench_function("cdmp_7dof_2000_steps_uncoupled", |b| {
        b.iter(|| {
            black_box(
                prim.rollout(&home, &sol.q, &opts, &mut cdmp::NoCoupling)
                    .unwrap(),
            )
        })
    });
    g.finish();
}

criterion_group!(kin, benches);
criterion_main!(kin);
