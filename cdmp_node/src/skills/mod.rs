//! Skills over ROS 2: teach (`~/teach_skill`, `~/record_demonstration`), keep (the library in
//! `[skills] dir`, `~/list_skills`, `~/delete_skill`) and reuse (the `~/execute_skill` action and
//! the `~/skill_goal` topic).
//!
//! A demonstration becomes a CDMP inside the active limits ([`cdmp::demo::teach`]) stored as a
//! library file; an execution plans the skill ([`cdmp::demo::SkillPlanner`]) through the node's
//! plan loop (start policy, continuation of a running reference, current obstacles, final check),
//! follows the measured state for feedback, and ends when the arm arrives (or says why not). A
//! cancel ramps the motion down (`NodeState::stop_motion`); a newer execution, a goal on the goal
//! topics, a cancel on `~/cancel` or new limits end it too (aborted, with the reason).

pub mod exec;
pub mod library;
pub mod msgs;
pub mod teach;

mod io;

pub use io::Skills;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// `[skills]` of the node config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SkillsSection {
    /// The library directory; relative to the node config's directory; empty:
    /// `$XDG_DATA_HOME/cdmp/skills` (`~/.local/share/cdmp/skills`).
    pub dir: String,
    /// An execution has arrived when every joint is this close to its goal [rad].
    pub goal_tolerance_rad: f64,
    /// How long after the motion's end the arm may take to arrive [s].
    pub settle_s: f64,
}

impl Default for SkillsSection {
    fn default() -> Self {
        Self {
            dir: String::new(),
            goal_tolerance_rad: 0.01,
            settle_s: 2.0,
        }
    }
}

impl SkillsSection {
    /// Checks the values, naming the key.
    pub fn validate(&self) -> anyhow::Result<()> {
        if !(self.goal_tolerance_rad.is_finite() && self.goal_tolerance_rad > 0.0) {
            anyhow::bail!(
                "skills.goal_tolerance_rad = {} must be finite and > 0",
                self.goal_tolerance_rad
            );
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            anyhow::bail!(
                "skills.settle_s = {} must be finite and >= 0",
                self.settle_s
            );
        }
        Ok(())
    }

    /// The library directory for a node config at `node_config`.
    pub fn resolve_dir(&self, node_config: &Path) -> PathBuf {
        if self.dir.is_empty() {
            let base = std::env::var_os("XDG_DATA_HOME")
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")))
                .unwrap_or_else(|| PathBuf::from("."));
            return base.join("cdmp").join("skills");
        }
        let p = PathBuf::from(&self.dir);
        if p.is_absolute() {
            p
        } else {
            node_config
                .parent()
                .map_or_else(|| p.clone(), |d| d.join(&p))
        }
    }
}
