//! `config/robot.toml` as the Rust core reads it.
#![allow(clippy::approx_constant)] // iCub home values (-0.5236 rad) are the config's, not pi/6

mod common;

use cdmp::{CdmpError, RobotConfig};

#[test]
fn the_repository_config_loads_into_a_chain() {
    let cfg = common::robot_config();
    assert_eq!(cfg.robot.active_joints.len(), 7);
    assert_eq!(cfg.robot.end_effector, "l_hand_dh_frame");
    let (_model, chain) = common::load_chain(&cfg).expect("chain from config");
    assert_eq!(chain.n_dofs(), 7);
    let limits = cfg.active_limits(&chain).unwrap();
    // no [limits] entries: exactly the URDF's
    assert_eq!(limits, chain.urdf_limits().unwrap());
    assert_eq!(limits.lower()[6], 0.2617993877991494);
    let home = cfg.active_home();
    assert_eq!(home[3], -0.5236);
    assert_eq!(chain.home(), home.as_slice());
    for (i, &h) in home.iter().enumerate() {
        assert!(h > limits.lower()[i] && h < limits.upper()[i]);
    }
    let p = cfg.coupling.link_potential(1.0);
    assert!(p.magnitude(-0.01) > 0.0 && p.magnitude(1.0) == 0.0);
    let strong = cfg.coupling.link_potential(cfg.coupling.strong_factor);
    assert_eq!(
        strong.magnitude(0.0),
        p.magnitude(0.0) * cfg.coupling.strong_factor
    );
}

#[test]
fn bad_configs_name_the_problem() {
    let base = std::fs::read_to_string(common::repo_root().join("config/robot.toml")).unwrap();
    // a missing key
    let no_ee = base.replace("end_effector = \"l_hand_dh_frame\"", "");
    let e = RobotConfig::from_toml_str(&no_ee, "robot.toml").unwrap_err();
    assert!(e.to_string().contains("end_effector"), "{e}");
    // a typo in [robot]
    let typo = base.replace("base_yaw =", "base_yawn =");
    let e = RobotConfig::from_toml_str(&typo, "robot.toml").unwrap_err();
    assert!(matches!(e, CdmpError::InvalidModel { .. }), "{e}");
    // an unknown active joint
    let unknown = base.replace("\"l_elbow\"]", "\"l_elbw\"]");
    let cfg = RobotConfig::from_toml_str(&unknown, "robot.toml").unwrap();
    let e = common::load_chain(&cfg).map(|_| ()).unwrap_err();
    assert_eq!(
        e,
        CdmpError::UnknownName {
            kind: "joint".into(),
            name: "l_elbw".into()
        }
    );
    // inverted limits
    let inverted = base.replace("[limits]", "[limits]\nl_elbow = [1.85, 0.2618]");
    let cfg = RobotConfig::from_toml_str(&inverted, "robot.toml").unwrap();
    let (_m, chain) = common::load_chain(&cfg).unwrap();
    match cfg.active_limits(&chain) {
        Err(CdmpError::InvalidLimits { name, .. }) => assert_eq!(name, "l_elbow"),
        other => panic!("{other:?}"),
    }
    // limits may only narrow the URDF's: wider ones are clipped, narrower ones kept
    let wider = base.replace(
        "[limits]",
        "[limits]\nl_elbow = [0.2, 1.9]\ntorso_yaw = [-0.5, 0.5]",
    );
    let cfg = RobotConfig::from_toml_str(&wider, "robot.toml").unwrap();
    let (_m, chain) = common::load_chain(&cfg).unwrap();
    let l = cfg.active_limits(&chain).unwrap();
    let urdf = chain.urdf_limits().unwrap();
    assert_eq!(
        (l.lower()[6], l.upper()[6]),
        (urdf.lower()[6], urdf.upper()[6])
    );
    assert_eq!((l.lower()[2], l.upper()[2]), (-0.5, 0.5));
}
