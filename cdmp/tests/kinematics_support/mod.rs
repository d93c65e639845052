//! Shared helpers of the kinematics tests: repository root, robot config, the iCub URDF.
#![allow(dead_code)]

use std::path::PathBuf;

use cdmp::{Chain, RobotConfig, RobotModel};

/// The repository root (parent of the crate directory).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("cdmp_node has a parent directory")
        .to_path_buf()
}

/// `config/robot.toml` of the repository.
pub fn robot_config() -> RobotConfig {
    RobotConfig::from_file(repo_root().join("config/robot.toml")).expect("config/robot.toml")
}

/// The raw iCub URDF of the icub-models wheel (`CDMP_ICUB_URDF` overrides it). The venv is
/// made by `launch_scripts/setup.sh`, which runs before the tests.
pub fn raw_urdf() -> PathBuf {
    if let Some(p) = std::env::var_os("CDMP_ICUB_URDF") {
        return PathBuf::from(p);
    }
    let cfg = robot_config();
    let p = repo_root()
        .join(".venv/share/iCub/robots")
        .join(&cfg.robot.model)
        .join("model.urdf");
    assert!(
        p.exists(),
        "iCub URDF not found at {} (run launch_scripts/setup.sh, or set CDMP_ICUB_URDF)",
        p.display()
    );
    p
}

/// Model and chain of the configured active joints on the raw URDF.
pub fn icub_chain() -> (RobotModel, Chain) {
    let cfg = robot_config();
    let model = RobotModel::from_urdf_file(raw_urdf()).expect("iCub URDF parses");
    let chain = Chain::new(&model, &cfg.chain_spec()).expect("chain");
    (model, chain)
}
