//! The skill file ([`cdmp::learning::Skill`] as JSON), written atomically after every update (temp file, fsync, rename, fsync
//! of the directory), so a crash loses at most the update in flight and a reader never sees a
//! half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use cdmp::learning::{Skill, TaskKind};

/// Reads and checks a skill file.
///
/// # Errors
/// Unreadable file, bad JSON, another format, inconsistent lengths (named).
pub fn load(path: &Path) -> Result<Skill> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the skill file {}", path.display()))?;
    Ok(Skill::from_json(
        &text,
        &format!("skill file {}", path.display()),
    )?)
}

/// Writes the skill atomically to `path`.
///
/// # Errors
/// I/O errors naming the file.
pub fn save(skill: &Skill, path: &Path) -> Result<()> {
    write_atomic(path, skill.to_json()?.as_bytes())
}

/// The skill file of `task` and `seed` in `dir`.
pub fn skill_path(dir: &Path, task: TaskKind, seed: u64) -> PathBuf {
    dir.join(format!("skill_{task}_seed{seed}.json"))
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
    use cdmp::learning::FORMAT;
    use cdmp::{DmpConfig, Limits, Primitive};

    fn skill(updates: usize) -> Skill {
        let limits = Limits::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
        let p = Primitive::min_jerk(
            &DmpConfig::with_basis(5),
            &[0.0, 0.1],
            &[0.5, -0.2],
            1.0,
            Some(limits),
        )
        .unwrap();
        Skill {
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
        save(&s, &path).unwrap();
        let back = load(&path).unwrap();
        assert_eq!(back.updates_done, 1);
        assert_eq!(back.primitive.weights(), s.primitive.weights());
        assert_eq!(back.goal, s.goal);
        // overwriting leaves no temporary file behind, and the reader sees the new version
        save(&skill(2), &path).unwrap();
        assert_eq!(load(&path).unwrap().updates_done, 2);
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
        let e = format!("{:#}", load(&path).unwrap_err());
        assert!(
            e.contains("skill.json") && e.contains("not a valid skill"),
            "{e}"
        );
        let mut s = skill(1);
        s.format = "other".into();
        save(&s, &path).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(e.contains("format = 'other'"), "{e}");
        let mut s = skill(2);
        // one pending evaluation is allowed, two missing are not
        s.eval_costs.pop();
        s.eval_success.pop();
        save(&s, &path).unwrap();
        assert!(load(&path).is_ok());
        s.eval_costs.pop();
        s.eval_success.pop();
        save(&s, &path).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(e.contains("histories disagree"), "{e}");
        let e = format!("{:#}", load(&dir.path().join("none.json")).unwrap_err());
        assert!(e.contains("none.json"), "{e}");
    }
}
