//! The skill file: the learned primitive (its goal = the learned goal), the learning history and
//! where the run stands, written atomically after every update (temp file, fsync, rename, fsync
//! of the directory), so a crash loses at most the update in flight and a reader never sees a
//! half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use cdmp::Primitive;
use serde::{Deserialize, Serialize};

use super::evaluator::RolloutRecord;

/// Format tag of the skill file.
pub const FORMAT: &str = "cdmp.skill";

/// Everything a learning run saves.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SkillFile {
    /// [`FORMAT`].
    pub format: String,
    /// Version of the layout (1).
    pub version: u32,
    /// Task name (e.g. `ball_drop`).
    pub task: String,
    /// Seed of the run.
    pub seed: u64,
    /// Updates done so far.
    pub updates_done: usize,
    /// Updates requested.
    pub updates_total: usize,
    /// Rollouts per update.
    pub rollouts_per_update: usize,
    /// Active joints, in the primitive's order.
    pub joint_names: Vec<String>,
    /// Start posture [rad].
    pub start: Vec<f64>,
    /// The learned goal [rad] (joint space, inside the limits).
    pub goal: Vec<f64>,
    /// The learned primitive (shape weights, limits, goal = learned goal).
    pub primitive: Primitive,
    /// Total cost of every exploratory rollout, in order.
    pub rollout_costs: Vec<f64>,
    /// Outcome of every exploratory rollout.
    pub rollout_success: Vec<bool>,
    /// Noise-free cost after each update.
    pub eval_costs: Vec<f64>,
    /// Outcome of the noise-free rollout after each update.
    pub eval_success: Vec<bool>,
    /// 1-based index of the first successful exploratory rollout (`None`: none yet).
    pub first_success_rollout: Option<usize>,
    /// Shape and goal noise std of the next update.
    pub next_noise_std: [f64; 2],
    /// The initial policy executed once before learning (noise-free; `None` when resumed from
    /// an older file).
    #[serde(default)]
    pub initial_eval: Option<RolloutRecord>,
    /// Every executed rollout (costs, outcomes, limit violations).
    pub records: Vec<RolloutRecord>,
    /// The learned (noise-free) trajectory's positions, row-major `[sample][joint]` [rad].
    pub learned_positions: Vec<f64>,
    /// Its velocities [rad/s], same layout.
    #[serde(default)]
    pub learned_velocities: Vec<f64>,
    /// Its accelerations [rad/s^2], same layout.
    #[serde(default)]
    pub learned_accelerations: Vec<f64>,
    /// The initial policy's trajectory, same layout.
    pub initial_positions: Vec<f64>,
    /// Sample period of both [s].
    pub learned_dt: f64,
    /// Wall time of the run so far [s].
    pub wall_time_s: f64,
}

impl SkillFile {
    /// Reads and checks a skill file.
    ///
    /// # Errors
    /// Unreadable file, bad JSON, another format, inconsistent lengths (named).
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the skill file {}", path.display()))?;
        let s: SkillFile = serde_json::from_str(&text)
            .with_context(|| format!("skill file {}: not a valid skill", path.display()))?;
        if s.format != FORMAT {
            bail!(
                "skill file {}: format = '{}', expected '{FORMAT}'",
                path.display(),
                s.format
            );
        }
        let n = s.primitive.n_dofs();
        for (field, len) in [
            ("joint_names", s.joint_names.len()),
            ("start", s.start.len()),
            ("goal", s.goal.len()),
        ] {
            if len != n {
                bail!(
                    "skill file {}: {field} has length {len}, the primitive has {n} DoFs",
                    path.display()
                );
            }
        }
        if s.rollout_costs.len() != s.rollout_success.len() || s.eval_costs.len() != s.updates_done
        {
            bail!(
                "skill file {}: histories disagree ({} rollout costs, {} outcomes, {} eval costs for {} updates)",
                path.display(),
                s.rollout_costs.len(),
                s.rollout_success.len(),
                s.eval_costs.len(),
                s.updates_done
            );
        }
        Ok(s)
    }

    /// Writes the skill atomically to `path`.
    ///
    /// # Errors
    /// I/O errors naming the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(self).context("serialising the skill")?;
        write_atomic(path, text.as_bytes())
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename
/// over `path`, fsync of the directory.
///
/// # Errors
/// I/O errors naming the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir: PathBuf = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("skill");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("writing {}", tmp.display()))?;
        f.sync_all()
            .with_context(|| format!("fsync of {}", tmp.display()))?;
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdmp::{DmpConfig, Limits};

    fn skill(updates: usize) -> SkillFile {
        let limits = Limits::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
        let p = Primitive::min_jerk(
            &DmpConfig::with_basis(5),
            &[0.0, 0.1],
            &[0.5, -0.2],
            1.0,
            Some(limits),
        )
        .unwrap();
        SkillFile {
            format: FORMAT.into(),
            version: 1,
            task: "ball_drop".into(),
            seed: 3,
            updates_done: updates,
            updates_total: 4,
            rollouts_per_update: 2,
            joint_names: vec!["a".into(), "b".into()],
            start: vec![0.0, 0.1],
            goal: vec![0.5, -0.2],
            primitive: p,
            rollout_costs: vec![1.5; 2 * updates],
            rollout_success: vec![true; 2 * updates],
            eval_costs: vec![1.0; updates],
            eval_success: vec![true; updates],
            first_success_rollout: Some(1),
            next_noise_std: [0.3, 0.1],
            initial_eval: None,
            records: Vec::new(),
            learned_positions: vec![0.0, 0.1, 0.5, -0.2],
            learned_velocities: vec![0.0; 4],
            learned_accelerations: vec![0.0; 4],
            initial_positions: vec![0.0, 0.1, 0.5, -0.2],
            learned_dt: 0.01,
            wall_time_s: 1.0,
        }
    }

    #[test]
    fn atomic_save_and_reload() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub").join("skill.json");
        let s = skill(1);
        s.save(&path).unwrap();
        let back = SkillFile::load(&path).unwrap();
        assert_eq!(back.updates_done, 1);
        assert_eq!(back.primitive.weights(), s.primitive.weights());
        assert_eq!(back.goal, s.goal);
        // overwriting leaves no temporary file behind, and the reader sees the new version
        skill(2).save(&path).unwrap();
        assert_eq!(SkillFile::load(&path).unwrap().updates_done, 2);
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["skill.json"]);
    }

    #[test]
    fn broken_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("skill.json");
        // a crash during a plain write would leave this: the loader says which file
        std::fs::write(&path, &serde_json::to_string(&skill(1)).unwrap()[..100]).unwrap();
        let e = format!("{:#}", SkillFile::load(&path).unwrap_err());
        assert!(
            e.contains("skill.json") && e.contains("not a valid skill"),
            "{e}"
        );
        let mut s = skill(1);
        s.format = "other".into();
        s.save(&path).unwrap();
        let e = SkillFile::load(&path).unwrap_err().to_string();
        assert!(e.contains("format = 'other'"), "{e}");
        let mut s = skill(2);
        s.eval_costs.pop();
        s.save(&path).unwrap();
        let e = SkillFile::load(&path).unwrap_err().to_string();
        assert!(e.contains("histories disagree"), "{e}");
        let e = format!(
            "{:#}",
            SkillFile::load(&dir.path().join("none.json")).unwrap_err()
        );
        assert!(e.contains("none.json"), "{e}");
    }
}
