//! Link distances on the iCub chain: the capsule-box distance, the model source, latency
//! compensation and normal damping of the link term, and the bound under absurd field strengths
//! (the coupling terms themselves: `kinematics_coupling.rs`).
#![allow(clippy::approx_constant)] // 0.318 m is the paper's cup, not 1/pi

mod common;

use std::sync::Arc;

use cdmp::coupling::{
    BoardField, CartesianField, DistancePotential, EndEffectorCoupling, LinkCapsule, LinkCoupling,
    LinkDistance, ModelLinkDistances,
};
use cdmp::kinematics::BoxObstacle;
use cdmp::Coupling;
use common::coupling::input;
use nalgebra::{Isometry3, Matrix3xX, Point3, Vector3};

/// The capsule-box distance against brute-force sampling of the segment.
#[test]
fn capsule_box_distance_matches_brute_force() {
    let obstacle = BoxObstacle::new(
        Isometry3::new(Vector3::new(0.3, 0.1, 0.8), Vector3::new(0.3, -0.2, 0.5)),
        Vector3::new(0.1, 0.2, 0.005),
    )
    .unwrap();
    let mut worst = 0.0f64;
    for k in 0..200 {
        let f = k as f64;
        let a = Point3::new(
            0.3 + 0.2 * (f * 0.7).sin(),
            0.1 + 0.2 * (f * 1.3).cos(),
            0.8 + 0.1 * (f * 0.9).sin(),
        );
        let b = Point3::new(
            0.3 + 0.2 * (f * 0.5).cos(),
            0.1 + 0.2 * (f * 1.1).sin(),
            0.8 + 0.1 * (f * 0.3).cos(),
        );
        let radius = 0.02;
        let cp = obstacle.closest_to_capsule(&a, &b, radius);
        let brute = (0..=20000)
            .map(|i| {
                let t = i as f64 / 20000.0;
                obstacle.signed_distance(&a.coords.lerp(&b.coords, t).into())
            })
            .fold(f64::INFINITY, f64::min)
            - radius;
        worst = worst.max((cp.distance - brute).abs());
        assert!(
            (cp.distance - brute).abs() < 1e-5,
            "{k}: {} vs {brute}",
            cp.distance
        );
        assert!((cp.normal.norm() - 1.0).abs() < 1e-12);
        // the point on the link is `radius` from the axis point, along -normal
        let back = obstacle.signed_distance(&cp.point_on_link);
        assert!(
            (back - cp.distance).abs() < 1e-6 || cp.distance < 0.0,
            "{back} vs {}",
            cp.distance
        );
    }
    eprintln!("worst capsule distance error vs sampling: {worst:e} m");
    assert!(BoxObstacle::new(Isometry3::identity(), Vector3::new(0.1, 0.0, 0.1)).is_err());
}

/// The model source fills LinkDistance like the bridge would.
#[test]
fn model_source_reports_the_upper_arm_against_a_box() {
    let (_m, chain) = common::icub_chain();
    let q = chain.home().to_vec();
    let capsule =
        LinkCapsule::between_frames(&chain, &q, "l_upper_arm", "l_shoulder_3", "l_elbow_1", 0.03)
            .unwrap();
    let frames = chain.forward(&q).unwrap();
    let mid = chain.link_pose(&frames, capsule.link)
        * Point3::from((capsule.a.coords + capsule.b.coords) * 0.5);
    let obstacle = BoxObstacle::new(
        Isometry3::translation(mid.x, mid.y, mid.z - 0.03 - 0.005 + 0.01),
        Vector3::new(0.2, 0.2, 0.005),
    )
    .unwrap();
    let mut src = ModelLinkDistances {
        capsules: vec![capsule],
        obstacles: vec![("board/0".into(), obstacle)],
    };
    let mut out = Vec::new();
    cdmp::coupling::LinkDistanceSource::link_distances(&mut src, &chain, &frames, &mut out);
    assert_eq!(out.len(), 1);
    let d = &out[0];
    assert_eq!(d.link_name, "l_upper_arm");
    assert!(d.distance < 0.0, "{d:?}");
    let id = chain.link("l_upper_arm").unwrap();
    let w = chain.point_position(&frames, id, &Point3::from(d.point_on_link_local));
    assert!((w.coords - Vector3::from(d.point_on_link)).norm() < 1e-12);
}

/// The bound is a guarantee: coupled CDMP rollouts with absurd field strengths stay inside the
/// limits and finite.
#[test]
fn absurd_field_strengths_keep_the_cdmp_inside_the_limits() {
    let cfg = common::robot_config();
    let (_m, chain) = common::icub_chain();
    let chain = Arc::new(chain);
    let limits = cfg.active_limits(&chain).unwrap();
    let home = cfg.active_home();
    let ee = chain.link(&cfg.robot.end_effector).unwrap();
    let goal = cdmp::kinematics::solve_position(
        &chain,
        &limits,
        ee,
        &Point3::origin(),
        &Point3::new(0.318, 0.113, 0.670),
        &home,
        &cdmp::kinematics::IkOptions::default(),
    )
    .unwrap()
    .q;
    let prim = cdmp::Primitive::min_jerk(
        &cdmp::DmpConfig::default(),
        &home,
        &goal,
        1.0,
        Some(limits.clone()),
    )
    .unwrap();
    let opts = cdmp::RolloutOptions {
        dt: 2e-3,
        duration: Some(1.5),
        tau: None,
    };
    let capsule =
        LinkCapsule::between_frames(&chain, &goal, "l_forearm", "l_elbow_1", "l_hand", 0.03)
            .unwrap();
    let f = chain.forward(&goal).unwrap();
    let c = chain.link_pose(&f, capsule.link) * capsule.b;
    let board = BoxObstacle::new(
        Isometry3::translation(c.x, c.y, c.z + 0.02),
        Vector3::new(0.2, 0.2, 0.01),
    )
    .unwrap();
    for strength in [1e3, 1e6, 1e9, 1e15] {
        let link = LinkCoupling::new(
            chain.clone(),
            &cfg.robot.end_effector,
            ModelLinkDistances {
                capsules: vec![capsule.clone()],
                obstacles: vec![("b".into(), board)],
            },
            DistancePotential::Constant {
                strength,
                influence: 0.1,
            },
        )
        .unwrap();
        let ee_term = EndEffectorCoupling::new(
            chain.clone(),
            &cfg.robot.end_effector,
            vec![CartesianField::Board(BoardField {
                surface_z: 0.75,
                edge_y: 0.05,
                side: 1.0,
                goal_z: 0.67,
                beta_y: strength,
                beta_z: strength,
                alpha: strength,
                min_gap: 1e-6,
                max_acceleration: f64::INFINITY,
            })],
        )
        .unwrap();
        let mut both = cdmp::coupling::SumCoupling::new(link, ee_term);
        let tr = prim.rollout(&home, &goal, &opts, &mut both).unwrap();
        assert!(tr.is_finite(), "strength {strength}: non-finite trajectory");
        assert_eq!(tr.limit_violations(&limits), 0, "strength {strength}");
    }
}

/// Latency compensation: distances measured at `q_m` and carried to `q` to first order track the
/// true distance at `q` (here the capsule model's) with a second-order error, far better than the
/// stale measurement; a model-to-world offset of the measured point cancels when the measured
/// joint positions are known.
#[test]
fn predicted_distances_carry_a_measurement_to_first_order() {
    use cdmp::coupling::{LinkDistanceSource, PredictedLinkDistances};
    let (_m, chain) = common::icub_chain();
    let q_m = chain.home().to_vec();
    let capsule = LinkCapsule::between_frames(
        &chain,
        &q_m,
        "l_upper_arm",
        "l_shoulder_3",
        "l_elbow_1",
        0.03,
    )
    .unwrap();
    let frames_m = chain.forward(&q_m).unwrap();
    let mid = chain.link_pose(&frames_m, capsule.link)
        * Point3::from((capsule.a.coords + capsule.b.coords) * 0.5);
    let obstacle = BoxObstacle::new(
        Isometry3::new(
            Vector3::new(mid.x + 0.02, mid.y - 0.01, mid.z - 0.06),
            Vector3::new(0.2, -0.1, 0.3),
        ),
        Vector3::new(0.2, 0.2, 0.005),
    )
    .unwrap();
    let mut truth = ModelLinkDistances {
        capsules: vec![capsule],
        obstacles: vec![("board/0".into(), obstacle)],
    };
    let mut measured = Vec::new();
    truth.link_distances(&chain, &frames_m, &mut measured);
    // the simulator's world point, off by 3 mm from the model's (model-to-world offset)
    let mut biased = measured.clone();
    biased[0].point_on_link[0] += 0.003;
    let mut matched = PredictedLinkDistances::new(&chain, biased.clone(), Some(&q_m));
    let mut world = PredictedLinkDistances::new(&chain, biased, None);
    let (mut worst_ratio, mut max_stale) = (0.0f64, 0.0f64);
    let (mut out, mut want) = (Vec::new(), Vec::new());
    for k in 0..200 {
        let f = k as f64;
        let eps = 0.004 * (1.0 + (f * 0.61).sin()); // up to 8 mrad per joint
        let q: Vec<f64> = q_m
            .iter()
            .enumerate()
            .map(|(i, v)| v + eps * ((i as f64 + 1.0) * (f * 0.37 + 0.2)).sin())
            .collect();
        let frames = chain.forward(&q).unwrap();
        truth.link_distances(&chain, &frames, &mut want);
        matched.link_distances(&chain, &frames, &mut out);
        let stale = (measured[0].distance - want[0].distance).abs();
        let err = (out[0].distance - want[0].distance).abs();
        let dq2: f64 = q.iter().zip(&q_m).map(|(a, b)| (a - b) * (a - b)).sum();
        // second order in the joint displacement (the normal and the closest point turn)
        assert!(
            err <= 0.5 * dq2 + 1e-12,
            "{k}: error {err} for |dq|^2 {dq2}"
        );
        max_stale = max_stale.max(stale);
        if stale > 1e-4 {
            worst_ratio = worst_ratio.max(err / stale);
        }
        // anchored at the biased world point, the 3 mm offset enters along the normal
        world.link_distances(&chain, &frames, &mut out);
        let n = Vector3::from(measured[0].normal);
        let offset = -n.dot(&Vector3::new(0.003, 0.0, 0.0));
        let e_world = out[0].distance - want[0].distance;
        assert!(
            (e_world - offset).abs() <= 0.5 * dq2 + 1e-12,
            "{k}: {e_world} vs {offset}"
        );
    }
    assert!(
        max_stale > 1e-3,
        "the motions must move the link: {max_stale}"
    );
    assert!(
        worst_ratio < 0.2,
        "prediction error / stale error = {worst_ratio}"
    );
}

/// `normal_damping`: inside the zone the point's normal acceleration is `m - c (n . v)`: larger
/// while the point moves towards the obstacle, smaller while it moves away; outside the zone
/// (and with c = 0) nothing changes.
#[test]
fn normal_damping_opposes_the_normal_velocity_inside_the_zone_only() {
    let cfg = common::robot_config();
    let (_m, chain) = common::icub_chain();
    let chain = Arc::new(chain);
    let upper = chain.link("l_upper_arm").unwrap();
    let local = Point3::new(0.0, 0.02, 0.06);
    let normal = Vector3::new(0.2, -0.9, 0.3).normalize();
    let margin = 0.01;
    let term = |distance: f64, c: f64| {
        let d = LinkDistance {
            link_name: "l_upper_arm".into(),
            obstacle_id: "board/0".into(),
            distance,
            point_on_link_local: local.coords.into(),
            normal: normal.into(),
            ..Default::default()
        };
        LinkCoupling::new(
            chain.clone(),
            &cfg.robot.end_effector,
            vec![d],
            DistancePotential::Constant {
                strength: 2.0,
                influence: 0.02,
            },
        )
        .unwrap()
        .with_normal_damping(c, margin)
    };
    let n = chain.n_dofs();
    let q = chain.home().to_vec();
    let frames = chain.forward(&q).unwrap();
    let mut j_o = Matrix3xX::zeros(n);
    chain.point_jacobian(&frames, upper, &local, &mut j_o);
    // a joint velocity moving the point towards the obstacle (against the normal)
    let towards: Vec<f64> = (j_o.transpose() * (-normal)).iter().copied().collect();
    let v_n = (&j_o * nalgebra::DVector::from_column_slice(&towards)).dot(&normal);
    assert!(v_n < 0.0);
    let along = |t: &mut LinkCoupling<Vec<LinkDistance>>, dq: &[f64]| {
        let mut ddq = vec![0.0; n];
        t.joint_acceleration(&input(&q, dq), &mut ddq);
        assert!(ddq.iter().all(|v| v.is_finite()));
        (&j_o * nalgebra::DVector::from_column_slice(&ddq)).dot(&normal)
    };
    let zero = vec![0.0; n];
    let away: Vec<f64> = towards.iter().map(|v| -v).collect();
    let plain = along(&mut term(-0.005, 0.0), &towards);
    assert!((plain - along(&mut term(-0.005, 0.0), &zero)).abs() < 1e-12);
    let damped_in = along(&mut term(-0.005, 10.0), &towards);
    let damped_out = along(&mut term(-0.005, 10.0), &away);
    let at_rest = along(&mut term(-0.005, 10.0), &zero);
    assert!((at_rest - plain).abs() < 1e-12, "{at_rest} vs {plain}");
    assert!(
        damped_in > plain + 0.5 * 10.0 * v_n.abs(),
        "{damped_in} vs {plain}"
    );
    assert!(
        damped_out < plain - 0.5 * 10.0 * v_n.abs(),
        "{damped_out} vs {plain}"
    );
    // beyond the influence distance but within the margin: damping only
    let near = along(&mut term(0.025, 10.0), &towards);
    assert!(near > 0.5 * 10.0 * v_n.abs(), "{near}");
    assert_eq!(along(&mut term(0.025, 0.0), &towards), 0.0);
    // beyond the margin: no field, no damping
    assert_eq!(along(&mut term(0.05, 10.0), &towards), 0.0);
    // a bad gain is no damping
    assert_eq!(term(-0.005, f64::NAN).normal_damping, 0.0);
    assert_eq!(term(-0.005, -3.0).normal_damping, 0.0);
}
