//! Shared helpers of the integration tests: the repository's files (the library reads none, so
//! the tests read them here), the iCub URDF, the demonstration generator ([`demo`]) and the
//! coupling input of the coupling tests ([`coupling`]).
#![allow(dead_code)]

pub mod coupling;
pub mod demo;

use std::path::{Path, PathBuf};

use cdmp::{Chain, RobotConfig, RobotModel};

/// The repository root (parent of the crate directory).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("cdmp has a parent directory")
        .to_path_buf()
}

/// The text of the file at `path` (panics naming it when it cannot be read).
pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// The robot config at `path` (relative: to the repository root).
pub fn robot_config_at(path: impl AsRef<Path>) -> RobotConfig {
    let path = repo_root().join(path);
    RobotConfig::from_toml_str(&read(&path), &path.display().to_string())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// `config/robot.toml` of the repository.
pub fn robot_config() -> RobotConfig {
    robot_config_at("config/robot.toml")
}

/// The URDF `cfg` names (relative to the repository root), else, when that file is not built,
/// the raw model of the icub-models wheel in `.venv` (as the node resolves it).
pub fn urdf_of(cfg: &RobotConfig) -> PathBuf {
    let configured = repo_root().join(&cfg.robot.urdf);
    if configured.exists() {
        return configured;
    }
    let wheel = wheel_urdf(cfg);
    if wheel.exists() {
        wheel
    } else {
        configured
    }
}

/// The model and the chain of `cfg` on its URDF ([`urdf_of`]).
pub fn load_chain(cfg: &RobotConfig) -> cdmp::Result<(RobotModel, Chain)> {
    let urdf = urdf_of(cfg);
    cfg.chain_from_urdf_str(&read(&urdf), &urdf.display().to_string())
}

/// The model of the URDF file at `path`.
pub fn model_at(path: &Path) -> RobotModel {
    RobotModel::from_urdf_str(&read(path), &path.display().to_string())
        .unwrap_or_else(|e| panic!("{e}"))
}

fn wheel_urdf(cfg: &RobotConfig) -> PathBuf {
    repo_root()
        .join(".venv/share/iCub/robots")
        .join(&cfg.robot.model)
        .join("model.urdf")
}

/// The raw iCub URDF of the icub-models wheel (`CDMP_ICUB_URDF` overrides it). The venv is
/// made by `launch_scripts/setup.sh`, which runs before the tests.
pub fn raw_urdf() -> PathBuf {
    if let Some(p) = std::env::var_os("CDMP_ICUB_URDF") {
        return PathBuf::from(p);
    }
    let p = wheel_urdf(&robot_config());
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
    let model = model_at(&raw_urdf());
    let chain = Chain::new(&model, &cfg.chain_spec()).expect("chain");
    (model, chain)
}
