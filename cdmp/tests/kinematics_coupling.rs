//! Obstacle coupling terms (Eq. 7, 12, 30-31) on the iCub chain, and bad input (link distances
//! and the bound under absurd fields: `kinematics_link_distances.rs`).

mod common;

use std::sync::Arc;

use cdmp::coupling::{
    board_field, BoardField, BoardRegion, CartesianField, DistancePotential, EndEffectorCoupling,
    LinkCoupling, LinkDistance, SphereRepulsor,
};
use cdmp::kinematics::{Chain, ChainSpec, RobotModel};
use cdmp::{CdmpError, Coupling};
use common::coupling::input;
use nalgebra::{Matrix3xX, Point3, Vector3};

fn poses(chain: &Chain) -> Vec<Vec<f64>> {
    // home and a few deterministic poses inside the limits
    let home = chain.home().to_vec();
    let mut out = vec![home.clone()];
    for k in 1..6 {
        let f = k as f64 * 0.37;
        out.push(
            home.iter()
                .enumerate()
                .map(|(i, h)| h + 0.15 * ((i as f64 + 1.0) * f).sin())
                .collect(),
        );
    }
    out
}

/// Eq. 12 to first order: the link point accelerates along the normal, the end effector not.
#[test]
fn link_term_moves_the_point_along_the_normal_and_not_the_end_effector() {
    let cfg = common::robot_config();
    let (_m, chain) = common::icub_chain();
    let chain = Arc::new(chain);
    let ee = chain.link(&cfg.robot.end_effector).unwrap();
    let upper = chain.link("l_upper_arm").unwrap();
    let local = Point3::new(0.0, 0.02, 0.06);
    let normal = Vector3::new(0.2, -0.9, 0.3).normalize();
    let strength = 2.0;
    let d = LinkDistance {
        link_name: "l_upper_arm".into(),
        obstacle_id: "board/0".into(),
        distance: -0.01,
        point_on_link_local: local.coords.into(),
        normal: normal.into(),
        ..Default::default()
    };
    let mut term = LinkCoupling::new(
        chain.clone(),
        &cfg.robot.end_effector,
        vec![d],
        DistancePotential::Constant {
            strength,
            influence: 0.02,
        },
    )
    .unwrap();
    let n = chain.n_dofs();
    let mut ddq = vec![0.0; n];
    let mut j = Matrix3xX::zeros(n);
    let mut j_o = Matrix3xX::zeros(n);
    for q in poses(&chain) {
        let dq = vec![0.0; n];
        term.joint_acceleration(&input(&q, &dq), &mut ddq);
        assert!(ddq.iter().all(|v| v.is_finite()));
        let frames = chain.forward(&q).unwrap();
        chain.point_jacobian(&frames, ee, &Point3::origin(), &mut j);
        chain.point_jacobian(&frames, upper, &local, &mut j_o);
        let v = nalgebra::DVector::from_column_slice(&ddq);
        let ee_acc = &j * &v;
        let pt_acc = &j_o * &v;
        let along = pt_acc.dot(&normal);
        let across = (pt_acc - normal * along).norm();
        eprintln!(
            "|ddq| {:.3}  ee {:.2e}  along {:.4}  across {:.2e}",
            v.norm(),
            ee_acc.norm(),
            along,
            across
        );
        assert!(
            ee_acc.norm() < 1e-9 * (1.0 + v.norm()),
            "end effector moves: {ee_acc}"
        );
        // (J_o N) has a small singular value at some poses (the upper arm point has only the
        // null space of the end-effector task to move in): the damped inverse then leaves part
        // of the tangential demand unmet, never the sign of the normal one.
        assert!(
            along > 0.5 * strength,
            "point not pushed along the normal: {along}"
        );
        assert!(
            across < 0.5 * along,
            "point pushed sideways: {across} vs {along}"
        );
        // first order by finite differences: q + h ddq
        let h = 1e-6;
        let q2: Vec<f64> = q.iter().zip(&ddq).map(|(a, b)| a + h * b).collect();
        let f2 = chain.forward(&q2).unwrap();
        let dee = (chain.link_pose(&f2, ee).translation.vector
            - chain.link_pose(&frames, ee).translation.vector)
            / h;
        let dpt = (chain.point_position(&f2, upper, &local)
            - chain.point_position(&frames, upper, &local))
            / h;
        assert!(dee.norm() < 1e-4 * (1.0 + v.norm()), "EE moved {dee}");
        assert!((dpt - pt_acc).norm() < 1e-4 * (1.0 + v.norm()));
    }
    // beyond the influence distance: nothing
    term.source[0].distance = 0.05;
    let q = chain.home().to_vec();
    term.joint_acceleration(&input(&q, &vec![0.0; n]), &mut ddq);
    assert!(ddq.iter().all(|&v| v == 0.0));
}

/// Eq. 7: away from singularities, `J ddq = ddx_e` exactly.
#[test]
fn end_effector_term_realises_the_cartesian_acceleration() {
    let cfg = common::robot_config();
    let (_m, chain) = common::icub_chain();
    let chain = Arc::new(chain);
    let acc = [0.3, -0.2, 0.5];
    let mut term = EndEffectorCoupling::new(
        chain.clone(),
        &cfg.robot.end_effector,
        vec![CartesianField::Constant { acceleration: acc }],
    )
    .unwrap();
    let ee = chain.link(&cfg.robot.end_effector).unwrap();
    let n = chain.n_dofs();
    let mut ddq = vec![0.0; n];
    let mut j = Matrix3xX::zeros(n);
    for q in poses(&chain) {
        term.joint_acceleration(&input(&q, &vec![0.0; n]), &mut ddq);
        let frames = chain.forward(&q).unwrap();
        chain.point_jacobian(&frames, ee, &Point3::origin(), &mut j);
        let x = &j * nalgebra::DVector::from_column_slice(&ddq);
        assert!((x - Vector3::from(acc)).norm() < 1e-9, "{x}");
    }
}

/// Eq. 30-31: regions and signs.
#[test]
fn board_field_regions_and_signs() {
    let b = BoardField {
        surface_z: 0.8,
        edge_y: 0.1,
        side: 1.0,
        goal_z: 0.7,
        beta_y: 0.5,
        beta_z: 0.05,
        alpha: 1.0,
        min_gap: 1e-3,
        max_acceleration: 1e3,
    };
    let below = Vector3::new(0.3, 0.2, 0.75);
    assert_eq!(b.region(&below), BoardRegion::Below);
    let a = board_field(&below, &b);
    assert!(a.y < 0.0, "pushed towards the edge (-y): {a}");
    assert!(a.z < 0.0, "pushed down, away from the surface: {a}");
    assert!((a.y + 0.5 * 0.1 / 0.05).abs() < 1e-12);
    assert!((a.z + 0.05 / 0.05).abs() < 1e-12);
    // closer to the surface: stronger
    let closer = board_field(&Vector3::new(0.3, 0.2, 0.79), &b);
    assert!(closer.norm() > a.norm());
    // at the surface: capped and finite
    let at = board_field(&Vector3::new(0.3, 0.2, 0.8 - 1e-15), &b);
    assert!(at.iter().all(|v| v.is_finite()) && at.norm() <= 1e3 + 1e-9);
    // past the edge: Eq. 31 towards the goal height
    let out = Vector3::new(0.3, 0.05, 0.75);
    assert_eq!(b.region(&out), BoardRegion::Outside);
    let o = board_field(&out, &b);
    assert_eq!((o.x, o.y), (0.0, 0.0));
    assert!((o.z + (0.05f64).sqrt()).abs() < 1e-12, "{o}");
    let low = board_field(&Vector3::new(0.3, 0.05, 0.6), &b);
    assert!(low.z > 0.0);
    // above the board is outside too
    assert_eq!(
        b.region(&Vector3::new(0.3, 0.2, 0.85)),
        BoardRegion::Outside
    );
    // mirrored board
    let m = BoardField { side: -1.0, ..b };
    assert_eq!(m.region(&Vector3::new(0.3, 0.0, 0.75)), BoardRegion::Below);
    assert!(board_field(&Vector3::new(0.3, 0.0, 0.75), &m).y > 0.0);
    // non-finite input
    assert_eq!(
        board_field(&Vector3::new(f64::NAN, 0.2, 0.75), &b),
        Vector3::zeros()
    );
}

#[test]
fn sphere_repulsor_pushes_outward_inside_its_influence() {
    let s = SphereRepulsor {
        centre: [0.3, 0.1, 0.8],
        radius: 0.05,
        influence: 0.1,
        strength: 0.01,
        min_gap: 1e-3,
    };
    let f = CartesianField::Sphere(s);
    let a = f.acceleration(&Vector3::new(0.3, 0.1, 0.9));
    assert!(a.z > 0.0 && a.x.abs() < 1e-15);
    assert_eq!(
        f.acceleration(&Vector3::new(0.3, 0.1, 1.0)),
        Vector3::zeros()
    );
    let centre = f.acceleration(&Vector3::new(0.3, 0.1, 0.8));
    assert!(centre.iter().all(|v| v.is_finite()));
}

/// Singular poses and absurd inputs: finite outputs, never NaN.
#[test]
fn terms_stay_finite_at_singular_poses_and_bad_input() {
    // a planar 2-link arm, stretched (q = 0) is singular
    let urdf = r#"<robot name="planar">
      <link name="root_link"/><link name="l1"/><link name="l2"/><link name="tip"/>
      <joint name="j1" type="revolute"><parent link="root_link"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><origin xyz="0.3 0 0"/><parent link="l1"/><child link="l2"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="tipj" type="fixed"><origin xyz="0.3 0 0"/><parent link="l2"/><child link="tip"/></joint>
    </robot>"#;
    let model = RobotModel::from_urdf_str(urdf, "planar").unwrap();
    let spec = ChainSpec::new(
        vec!["j1".into(), "j2".into()],
        Default::default(),
        [0.0; 3],
        0.0,
    );
    let chain = Arc::new(Chain::new(&model, &spec).unwrap());
    let mut ee = EndEffectorCoupling::new(
        chain.clone(),
        "tip",
        vec![CartesianField::Constant {
            acceleration: [1e12, 1.0, 1.0],
        }],
    )
    .unwrap();
    let mut ddq = vec![0.0; 2];
    for q in [[0.0, 0.0], [0.5, 0.0], [0.0, 1e-9]] {
        ee.joint_acceleration(&input(&q, &[0.0; 2]), &mut ddq);
        assert!(ddq.iter().all(|v| v.is_finite()), "{q:?}: {ddq:?}");
    }
    ee.joint_acceleration(&input(&[f64::NAN, 0.0], &[0.0; 2]), &mut ddq);
    assert_eq!(ddq, vec![0.0, 0.0]);

    let cfg = common::robot_config();
    let (_m, icub) = common::icub_chain();
    let icub = Arc::new(icub);
    let n = icub.n_dofs();
    let bad = vec![
        LinkDistance {
            link_name: "l_upper_arm".into(),
            distance: -0.01,
            normal: [f64::NAN, 0.0, 0.0],
            ..Default::default()
        },
        LinkDistance {
            link_name: "no_such_link".into(),
            distance: -0.01,
            normal: [0.0, 0.0, 1.0],
            ..Default::default()
        },
        LinkDistance {
            link_name: "l_upper_arm".into(),
            distance: f64::NAN,
            normal: [0.0, 0.0, 1.0],
            ..Default::default()
        },
        LinkDistance {
            // a point whose Jacobian is zero in the null space (root link does not move)
            link_name: "root_link".into(),
            distance: -0.01,
            normal: [0.0, 0.0, 1.0],
            ..Default::default()
        },
    ];
    let mut link = LinkCoupling::new(
        icub.clone(),
        &cfg.robot.end_effector,
        bad,
        DistancePotential::Constant {
            strength: 1e9,
            influence: 0.1,
        },
    )
    .unwrap();
    let mut ddq = vec![1.0; n];
    let q = icub.home().to_vec();
    link.joint_acceleration(&input(&q, &vec![0.0; n]), &mut ddq);
    assert!(ddq.iter().all(|&v| v == 0.0), "{ddq:?}");
    // wrong lengths: zeros, no panic
    let mut short = vec![1.0; 3];
    link.joint_acceleration(&input(&q[..3], &[0.0; 3]), &mut short);
    assert!(short.iter().all(|&v| v == 0.0));
    // the elbow at its limit and a huge field: finite
    let mut q2 = q.clone();
    q2[6] = 0.2618;
    link.source = vec![LinkDistance {
        link_name: "l_forearm".into(),
        distance: -0.01,
        normal: [0.0, 1.0, 0.0],
        ..Default::default()
    }];
    link.joint_acceleration(&input(&q2, &vec![0.0; n]), &mut ddq);
    assert!(ddq.iter().all(|v| v.is_finite()));
}

#[test]
fn unknown_names_and_broken_urdf_are_clear_errors() {
    let (model, chain) = common::icub_chain();
    assert_eq!(
        chain.link("l_hnd").unwrap_err(),
        CdmpError::UnknownName {
            kind: "link".into(),
            name: "l_hnd".into()
        }
    );
    let spec = ChainSpec::new(vec!["torso_pich".into()], Default::default(), [0.0; 3], 0.0);
    assert_eq!(
        Chain::new(&model, &spec).unwrap_err(),
        CdmpError::UnknownName {
            kind: "joint".into(),
            name: "torso_pich".into()
        }
    );
    let fixed = ChainSpec::new(
        vec!["l_arm_ft_sensor".into()],
        Default::default(),
        [0.0; 3],
        0.0,
    );
    assert!(matches!(
        Chain::new(&model, &fixed),
        Err(CdmpError::InvalidModel { .. })
    ));
    let mut home = std::collections::HashMap::new();
    home.insert("l_elbow".to_string(), f64::INFINITY);
    let nan_home = ChainSpec::new(vec!["torso_pitch".into()], home, [0.0; 3], 0.0);
    assert!(matches!(
        Chain::new(&model, &nan_home),
        Err(CdmpError::NotFinite { .. })
    ));
    assert!(matches!(
        chain.forward(&[0.0; 3]),
        Err(CdmpError::SizeMismatch { .. })
    ));
    assert!(matches!(
        chain.forward(&[0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]),
        Err(CdmpError::NotFinite { index: 3, .. })
    ));
    for (text, why) in [
        ("<robot name=\"x\"><link name=\"a\"/>", "truncated"),
        ("not xml at all", "garbage"),
        (
            r#"<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint></robot>"#,
            "unknown link",
        ),
        (
            r#"<robot name="x"><link name="a"/><link name="b"/></robot>"#,
            "two roots",
        ),
        (
            r#"<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#,
            "zero axis",
        ),
    ] {
        let e = RobotModel::from_urdf_str(text, "bad.urdf").unwrap_err();
        assert!(
            matches!(&e, CdmpError::InvalidModel { source_name, .. } if source_name == "bad.urdf"),
            "{why}: {e:?}"
        );
        eprintln!("{why}: {e}");
    }
}
