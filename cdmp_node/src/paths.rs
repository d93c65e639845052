//! Where the repository's files are: configs, and the root that relative paths in them refer to.

use std::path::{Path, PathBuf};

/// The repository root: the parent of the `config` directory holding `config_path`.
pub fn repo_root_of(config_path: &Path) -> PathBuf {
    config_path
        .canonicalize()
        .ok()
        .and_then(|p| p.parent().and_then(Path::parent).map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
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
