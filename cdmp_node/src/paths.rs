//! Where the repository's files are: configs, and the root that relative paths in them refer to.

use std::path::{Path, PathBuf};

/// The repository root that relative paths in the config at `config_path` refer to: the parent
/// of the nearest enclosing directory named `config` (`config/robot.toml` and
/// `config/robots/panda.toml` alike), else the parent of the file's directory.
pub fn repo_root_of(config_path: &Path) -> PathBuf {
    let Ok(p) = config_path.canonicalize() else {
        return PathBuf::from(".");
    };
    let dir = p.parent().unwrap_or(Path::new("/"));
    for d in dir.ancestors() {
        if d.file_name().is_some_and(|n| n == "config") {
            if let Some(root) = d.parent() {
                return root.to_path_buf();
            }
        }
    }
    dir.parent().unwrap_or(dir).to_path_buf()
}

/// `config/<name>` of the repository: the working directory's, else the source tree's.
pub fn default_config(name: &str) -> PathBuf {
    let here = Path::new("config").join(name);
    if here.exists() {
        return here;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../config")
        .join(name)
}

/// Reads the text file at `path` and parses it with `parse(text, source_name)`, the path being
/// the source name its errors give: the one loader of the core's inputs (the robot config
/// [`cdmp::RobotConfig::from_toml_str`], the scenes [`cdmp::tasks::ball_drop::BallDropScene::from_toml_str`]
/// and [`cdmp::tasks::reach::ReachScene::parse`], a URDF [`cdmp::RobotModel::from_urdf_str`]).
///
/// # Errors
/// [`cdmp::CdmpError::InvalidModel`] naming the file when it cannot be read; the parser's.
pub fn load<T>(path: &Path, parse: impl FnOnce(&str, &str) -> cdmp::Result<T>) -> cdmp::Result<T> {
    let source = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| cdmp::CdmpError::InvalidModel {
        source_name: source.clone(),
        reason: format!("cannot read file: {e}"),
    })?;
    parse(&text, &source)
}

/// The URDF of `cfg`, relative paths resolved against `repo_root`. When that file does not
/// exist (the cleaned copy is made by the Python set-up), falls back to the raw model of the
/// icub-models wheel in `repo_root/.venv/share/iCub/robots/<model>/model.urdf`, which has the
/// same kinematics.
pub fn urdf_of(cfg: &cdmp::RobotConfig, repo_root: &Path) -> PathBuf {
    let configured = if cfg.robot.urdf.is_absolute() {
        cfg.robot.urdf.clone()
    } else {
        repo_root.join(&cfg.robot.urdf)
    };
    if configured.exists() {
        return configured;
    }
    let wheel = repo_root
        .join(".venv/share/iCub/robots")
        .join(&cfg.robot.model)
        .join("model.urdf");
    if wheel.exists() {
        wheel
    } else {
        configured
    }
}

/// Reads the URDF of `cfg` ([`urdf_of`]) and builds the model and the chain of its active
/// joints ([`cdmp::RobotConfig::chain_from_urdf_str`]).
///
/// # Errors
/// As [`load`] and [`cdmp::RobotConfig::chain_from_urdf_str`].
pub fn load_chain(
    cfg: &cdmp::RobotConfig,
    repo_root: &Path,
) -> cdmp::Result<(cdmp::RobotModel, cdmp::Chain)> {
    load(&urdf_of(cfg, repo_root), |text, source| {
        cfg.chain_from_urdf_str(text, source)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unreadable_file_is_named() {
        let missing = Path::new("/nonexistent/robot.toml");
        let e = load(missing, cdmp::RobotConfig::from_toml_str).unwrap_err();
        assert!(
            matches!(&e, cdmp::CdmpError::InvalidModel { source_name, reason }
                if source_name == "/nonexistent/robot.toml" && reason.starts_with("cannot read file")),
            "{e:?}"
        );
        let e = load(
            Path::new("/nonexistent/robot.urdf"),
            cdmp::RobotModel::from_urdf_str,
        );
        assert!(matches!(e, Err(cdmp::CdmpError::InvalidModel { .. })));
    }

    #[test]
    fn the_repository_configs_load() {
        let robot = default_config("robot.toml");
        let cfg = load(&robot, cdmp::RobotConfig::from_toml_str).expect("robot.toml");
        let (_, chain) = load_chain(&cfg, &repo_root_of(&robot)).expect("chain");
        assert_eq!(chain.n_dofs(), cfg.robot.active_joints.len());
        let scenes = default_config("scenes.toml");
        load(
            &scenes,
            cdmp::tasks::ball_drop::BallDropScene::from_toml_str,
        )
        .expect("ball drop");
        load(&scenes, cdmp::tasks::reach::ReachScene::parse).expect("reaching");
    }
}
