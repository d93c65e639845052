//! Active sets that are trees (both arms), subsets, other joint kinds, base placement:
//! Jacobians against central finite differences of FK.

mod common;

use std::collections::HashMap;

use cdmp::kinematics::{Chain, ChainSpec, RobotModel};
use nalgebra::{Matrix3xX, Point3};

fn fd_check(chain: &Chain, q: &[f64], link: &str, local: Point3<f64>) -> f64 {
    let id = chain.link(link).unwrap();
    let f = chain.forward(q).unwrap();
    let mut j = Matrix3xX::zeros(chain.n_dofs());
    chain.point_jacobian(&f, id, &local, &mut j);
    let h = 1e-6;
    let mut worst = 0.0f64;
    for k in 0..chain.n_dofs() {
        let mut qp = q.to_vec();
        let mut qm = q.to_vec();
        qp[k] += h;
        qm[k] -= h;
        let pp = chain.point_position(&chain.forward(&qp).unwrap(), id, &local);
        let pm = chain.point_position(&chain.forward(&qm).unwrap(), id, &local);
        let col = (pp - pm) / (2.0 * h);
        worst = worst.max((col - j.column(k)).norm());
        if !chain.link_support(id).contains(&k) {
            assert_eq!(
                j.column(k).norm(),
                0.0,
                "{link}: joint {k} does not move it"
            );
        }
    }
    worst
}

#[test]
fn both_arms_and_the_head_as_one_tree() {
    let (model, _) = common::icub_chain();
    let cfg = common::robot_config();
    let joints: Vec<String> = [
        "r_elbow",
        "l_elbow",
        "torso_yaw",
        "neck_pitch",
        "l_shoulder_pitch",
        "r_shoulder_pitch",
        "l_wrist_pitch",
        "torso_pitch",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let home: HashMap<String, f64> = cfg.home.iter().map(|(k, v)| (k.clone(), *v)).collect();
    let spec = ChainSpec::new(joints, home, cfg.robot.base_position, cfg.robot.base_yaw);
    let chain = Chain::new(&model, &spec).unwrap();
    let q = [1.0, 0.5, 0.2, -0.1, -0.7, -0.3, 0.2, 0.1];
    for (link, local) in [
        ("l_hand_dh_frame", Point3::origin()),
        ("r_hand_dh_frame", Point3::new(0.01, 0.02, -0.03)),
        ("head", Point3::new(0.0, 0.05, 0.1)),
        ("l_upper_arm", Point3::new(0.0, 0.02, 0.06)),
    ] {
        let e = fd_check(&chain, &q, link, local);
        assert!(e < 1e-8, "{link}: Jacobian vs finite differences {e}");
    }
    // supports: the left hand is not moved by the right arm or the neck
    let lh = chain.link("l_hand_dh_frame").unwrap();
    assert_eq!(chain.link_support(lh), &[1, 2, 4, 6, 7]);
    let root = chain.link("root_link").unwrap();
    assert!(chain.link_support(root).is_empty());
    // root_link sits at the configured base pose whatever q
    let f = chain.forward(&q).unwrap();
    let p = chain.link_pose(&f, root);
    assert!((p.translation.vector - nalgebra::Vector3::new(0.0, 0.0, 0.6)).norm() < 1e-15);
}

#[test]
fn prismatic_and_continuous_joints_and_a_non_root_base() {
    let urdf = r#"<robot name="toy">
      <link name="world"/><link name="root_link"/><link name="slider"/><link name="wheel"/>
      <link name="tip"/>
      <joint name="w2r" type="fixed"><origin xyz="1 2 3" rpy="0.1 0.2 0.3"/>
        <parent link="world"/><child link="root_link"/></joint>
      <joint name="slide" type="prismatic"><origin xyz="0 0 0.1"/><parent link="root_link"/>
        <child link="slider"/><axis xyz="1 1 0"/>
        <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
      <joint name="spin" type="continuous"><origin xyz="0.2 0 0" rpy="0 1.0 0"/>
        <parent link="slider"/><child link="wheel"/><axis xyz="0 0 1"/></joint>
      <joint name="tipj" type="fixed"><origin xyz="0.3 0.1 0"/><parent link="wheel"/>
        <child link="tip"/></joint>
    </robot>"#;
    let model = RobotModel::from_urdf_str(urdf, "toy").unwrap();
    assert_eq!(model.root_link(), "world");
    let spec = ChainSpec::new(
        vec!["spin".into(), "slide".into()],
        HashMap::new(),
        [0.0, 0.0, 0.6],
        std::f64::consts::PI,
    );
    let chain = Chain::new(&model, &spec).unwrap();
    let q = [0.7, 0.2];
    let e = fd_check(&chain, &q, "tip", Point3::new(0.05, 0.0, 0.02));
    assert!(e < 1e-8, "{e}");
    // the base link (not the URDF root) is at the base pose
    let f = chain.forward(&q).unwrap();
    let rl = chain.link_pose(&f, chain.link("root_link").unwrap());
    assert!((rl.translation.vector - nalgebra::Vector3::new(0.0, 0.0, 0.6)).norm() < 1e-12);
    // the continuous joint has no finite limits: urdf_limits names it
    match chain.urdf_limits() {
        Err(cdmp::CdmpError::InvalidLimits { name, .. }) => assert_eq!(name, "spin"),
        other => panic!("{other:?}"),
    }
    // a base link moved by an active joint is refused
    let moved = ChainSpec {
        base_link: "wheel".into(),
        ..spec.clone()
    };
    assert!(matches!(
        Chain::new(&model, &moved),
        Err(cdmp::CdmpError::InvalidModel { .. })
    ));
}
