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
