//! `config/learn.toml` ([`LearnConfig`]: paths, bridges, timeouts, the task's settings) with
//! `--set KEY=VALUE` overrides, and the task it builds.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{anyhow, bail, Context as _, Result};
use cdmp::learning::TaskKind;
use cdmp::tasks::ball_drop::{BallDropScene, BallDropSettings, BallDropTask};
use cdmp::RobotConfig;
use serde::{Deserialize, Serialize};

use crate::paths;

/// `[learn]` of config/learn.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnSection {
    /// Robot config, relative to the repository root.
    pub robot: PathBuf,
    /// Scenes config, relative to the repository root.
    pub scenes: PathBuf,
    /// Bridge namespaces (`""` = none).
    pub bridges: Vec<String>,
    /// Per-request timeout [s]: a bridge that does not answer within it is retired.
    pub timeout_s: f64,
    /// How long to wait for the bridges' services at the start [s].
    pub connect_timeout_s: f64,
    /// Directory of the skill files of the node's `/cdmp/learn` (relative to the repository).
    pub skill_dir: PathBuf,
}

impl Default for LearnSection {
    fn default() -> Self {
        Self {
            robot: "config/robot.toml".into(),
            scenes: "config/scenes.toml".into(),
            bridges: vec![String::new()],
            timeout_s: 30.0,
            connect_timeout_s: 20.0,
            skill_dir: "build/skills".into(),
        }
    }
}

/// The whole of config/learn.toml.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnConfig {
    /// Paths, bridges, timeouts.
    pub learn: LearnSection,
    /// The ball-drop task.
    pub ball_drop: BallDropSettings,
}

impl LearnConfig {
    /// Reads and validates `path` (missing file: an error naming it).
    ///
    /// # Errors
    /// Unreadable file, unknown keys, bad values (named).
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_with(path, &[])
    }

    /// As [`LearnConfig::load`], with `overrides` (`KEY=VALUE`, `KEY` a dotted path such as
    /// `ball_drop.pi2.h`, `VALUE` a TOML value; a bare word is a string) applied before
    /// validation.
    ///
    /// # Errors
    /// As `load`; an override that is not `KEY=VALUE` or whose path crosses a non-table.
    pub fn load_with(path: &Path, overrides: &[String]) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the learning config {}", path.display()))?;
        let mut table: toml::Table =
            toml::from_str(&text).with_context(|| format!("learning config {}", path.display()))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let c: LearnConfig = table.try_into().with_context(|| {
            format!(
                "learning config {} (with --set {overrides:?})",
                path.display()
            )
        })?;
        c.validate()
            .with_context(|| format!("learning config {}", path.display()))?;
        Ok(c)
    }

    /// Checks the values.
    ///
    /// # Errors
    /// The first bad value, named.
    pub fn validate(&self) -> Result<()> {
        for (k, v) in [
            ("learn.timeout_s", self.learn.timeout_s),
            ("learn.connect_timeout_s", self.learn.connect_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
                bail!("{k} = {v} must be in (0, 3600] s");
            }
        }
        self.ball_drop.validate()?;
        Ok(())
    }
}

/// Sets `KEY=VALUE` (dotted `KEY`) in `table`.
fn apply_override(table: &mut toml::Table, o: &str) -> Result<()> {
    let (key, value) = o
        .split_once('=')
        .ok_or_else(|| anyhow!("--set '{o}': expected KEY=VALUE, e.g. ball_drop.pi2.h=5"))?;
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(value.into())),
        Err(_) => toml::Value::String(value.into()),
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("--set '{o}': the key '{key}' has an empty part");
    }
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        t = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| anyhow!("--set '{o}': '{p}' is not a table"))?;
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// The task named `name`, or an error naming the field, the value and the known tasks.
///
/// # Errors
/// An unknown name.
pub fn parse_task(name: &str) -> Result<TaskKind> {
    name.parse().map_err(|_| {
        anyhow!(
            "task = '{name}' is unknown; known tasks: {}",
            TaskKind::ALL.map(TaskKind::name).join(", ")
        )
    })
}

/// Builds the task `task`; the config's relative paths are resolved
/// against `root`.
///
/// # Errors
/// Unknown task name, config and IK errors.
pub fn build_task(cfg: &LearnConfig, root: &Path, task: TaskKind) -> Result<BallDropTask> {
    let TaskKind::BallDrop = task;
    let robot_path = root.join(&cfg.learn.robot);
    let robot = paths::load(&robot_path, RobotConfig::from_toml_str)?;
    // the URDF path of robot.toml is relative to the repository holding robot.toml
    let (_, chain) = paths::load_chain(&robot, &paths::repo_root_of(&robot_path))?;
    let scene = paths::load(&root.join(&cfg.learn.scenes), BallDropScene::from_toml_str)?;
    Ok(BallDropTask::build(
        &robot,
        Arc::new(chain),
        &scene,
        &cfg.ball_drop,
    )?)
}
