//! The skill library: one JSON file per skill in `[skills] dir` (`<name>.json`, written atomically:
//! temporary file, fsync, rename), loaded at start (a file that does not parse is reported and
//! skipped). A file holds the skill's joints and its `cdmp.primitive`; PI² skill files
//! (`cdmp.skill`, written by `/cdmp/learn`) in the directory are library skills too.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use cdmp::Primitive;
use serde::{Deserialize, Serialize};

/// Format tag of a library skill file.
pub const FORMAT: &str = "cdmp.library_skill";

/// A library skill as stored.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SkillFile {
    /// [`FORMAT`].
    pub format: String,
    /// Layout version (1).
    pub version: u32,
    /// The skill's name.
    pub name: String,
    /// Where it came from: `demonstration` or `pi2`.
    pub source: String,
    /// The primitive's joints, in its order.
    pub joint_names: Vec<String>,
    /// The joints the skill moves (the others hold their position).
    pub moved_joints: Vec<String>,
    /// The demonstration's (or learned motion's) duration [s].
    pub duration_s: f64,
    /// Imitation RMSE, max over the moved joints [rad] (0 for PI² skills).
    pub rmse_rad: f64,
    /// Demonstration samples pulled inside the limits.
    pub pulled_samples: usize,
    /// The CDMP (`cdmp.primitive`).
    pub primitive: Primitive,
}

/// Whether `name` is a valid skill name (`[A-Za-z0-9_-]{1,64}`); the error names it.
pub fn check_name(name: &str) -> Result<(), String> {
    let ok = (1..=64).contains(&name.len())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(format!(
            "name = '{}': a skill name is 1 to 64 characters of [A-Za-z0-9_-]",
            name.chars().take(80).collect::<String>()
        ))
    }
}

/// Parses a skill file's text: a library skill, or a PI² skill (`cdmp.skill`, named after the
/// file).
pub fn parse(text: &str, file_stem: &str) -> Result<SkillFile> {
    let v: serde_json::Value = serde_json::from_str(text).context("not JSON")?;
    match v.get("format").and_then(|f| f.as_str()) {
        Some(FORMAT) => {
            let s: SkillFile = serde_json::from_value(v).context("not a valid library skill")?;
            if s.version != 1 {
                bail!("version {} (expected 1)", s.version);
            }
            if s.joint_names.len() != s.primitive.n_dofs() {
                bail!(
                    "{} joint names for a primitive of {} joints",
                    s.joint_names.len(),
                    s.primitive.n_dofs()
                );
            }
            Ok(s)
        }
        Some(cdmp::learning::FORMAT) => {
            let s = cdmp::learning::Skill::from_json(text, file_stem)?;
            Ok(SkillFile {
                format: FORMAT.into(),
                version: 1,
                name: file_stem.into(),
                source: "pi2".into(),
                moved_joints: s.joint_names.clone(),
                joint_names: s.joint_names,
                duration_s: s.primitive.tau(),
                rmse_rad: 0.0,
                pulled_samples: 0,
                primitive: s.primitive,
            })
        }
        other => bail!("format {other:?} is neither '{FORMAT}' nor a PI² skill"),
    }
}

/// The skills in a directory, by name.
#[derive(Debug, Default)]
pub struct Library {
    dir: PathBuf,
    skills: BTreeMap<String, SkillFile>,
}

impl Library {
    /// Loads every `*.json` of `dir` (created when missing); returns the library and one line per
    /// file skipped (unreadable, corrupt, a bad name).
    pub fn load(dir: &Path) -> Result<(Self, Vec<String>)> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("skills.dir = {}: cannot create it", dir.display()))?;
        let mut lib = Self {
            dir: dir.to_path_buf(),
            skills: BTreeMap::new(),
        };
        let mut skipped = Vec::new();
        let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("skills.dir = {}: cannot read it", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
        paths.sort();
        for p in paths {
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let parsed = std::fs::read_to_string(&p)
                .context("unreadable")
                .and_then(|t| parse(&t, &stem))
                .and_then(|s| {
                    check_name(&s.name).map_err(anyhow::Error::msg)?;
                    Ok(s)
                });
            match parsed {
                Ok(s) => {
                    lib.skills.insert(s.name.clone(), s);
                }
                Err(e) => skipped.push(format!("skill file {} skipped: {e:#}", p.display())),
            }
        }
        Ok((lib, skipped))
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file of skill `name`.
    pub fn path_of(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{name}.json"))
    }

    /// The skill `name`.
    pub fn get(&self, name: &str) -> Option<&SkillFile> {
        self.skills.get(name)
    }

    /// Names starting with `prefix`, sorted.
    pub fn names(&self, prefix: &str) -> Vec<&str> {
        self.skills
            .keys()
            .filter(|n| n.starts_with(prefix))
            .map(String::as_str)
            .collect()
    }

    /// Stores `skill` (atomically) unless its name is taken and `overwrite` is false; returns its
    /// file.
    pub fn store(&mut self, skill: SkillFile, overwrite: bool) -> Result<PathBuf> {
        check_name(&skill.name).map_err(anyhow::Error::msg)?;
        if !overwrite && self.skills.contains_key(&skill.name) {
            bail!(
                "name = '{}': a skill of that name exists (set overwrite to replace it)",
                skill.name
            );
        }
        let path = self.path_of(&skill.name);
        let text = serde_json::to_string_pretty(&skill).context("serialising the skill")?;
        crate::learn::skill::write_atomic(&path, text.as_bytes())?;
        self.skills.insert(skill.name.clone(), skill);
        Ok(path)
    }

    /// Deletes skill `name` and its file.
    pub fn delete(&mut self, name: &str) -> Result<PathBuf> {
        check_name(name).map_err(anyhow::Error::msg)?;
        if !self.skills.contains_key(name) {
            bail!("name = '{name}': no such skill");
        }
        let path = self.path_of(name);
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e).with_context(|| format!("deleting {}", path.display())),
        }
        self.skills.remove(name);
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdmp::{DmpConfig, Limits};

    fn skill(name: &str) -> SkillFile {
        let l = Limits::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
        let p = Primitive::min_jerk(
            &DmpConfig::with_basis(5),
            &[0.0, 0.1],
            &[0.5, -0.2],
            1.0,
            Some(l),
        )
        .unwrap();
        SkillFile {
            format: FORMAT.into(),
            version: 1,
            name: name.into(),
            source: "demonstration".into(),
            joint_names: vec!["a".into(), "b".into()],
            moved_joints: vec!["a".into()],
            duration_s: 1.0,
            rmse_rad: 1e-3,
            pulled_samples: 0,
            primitive: p,
        }
    }

    #[test]
    fn names_follow_the_rule() {
        assert!(check_name("wave_2-left").is_ok());
        for bad in ["", "a b", "../x", "é", &"x".repeat(65)] {
            let e = check_name(bad).unwrap_err();
            assert!(e.contains("[A-Za-z0-9_-]"), "{e}");
        }
        assert!(check_name(&"x".repeat(64)).is_ok());
    }

    #[test]
    fn store_reload_overwrite_delete_and_corrupt_files() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("lib");
        let (mut lib, skipped) = Library::load(&d).unwrap();
        assert!(skipped.is_empty() && lib.names("").is_empty());
        let p = lib.store(skill("wave"), false).unwrap();
        assert_eq!(p, d.join("wave.json"));
        let e = lib.store(skill("wave"), false).unwrap_err().to_string();
        assert!(e.contains("'wave'") && e.contains("overwrite"), "{e}");
        lib.store(skill("wave"), true).unwrap();
        lib.store(skill("reach"), false).unwrap();
        // a corrupt file and a foreign one are reported and skipped, never fatal
        std::fs::write(
            d.join("broken.json"),
            "{\"format\": \"cdmp.library_skill\", ",
        )
        .unwrap();
        std::fs::write(d.join("other.json"), "{\"format\": \"x\"}").unwrap();
        std::fs::write(d.join("notes.txt"), "not a skill").unwrap();
        let (mut back, skipped) = Library::load(&d).unwrap();
        assert_eq!(back.names(""), ["reach", "wave"]);
        assert_eq!(back.names("w"), ["wave"]);
        assert_eq!(skipped.len(), 2, "{skipped:?}");
        assert!(skipped[0].contains("broken.json") && skipped[1].contains("other.json"));
        assert_eq!(
            back.get("wave").unwrap().primitive.weights(),
            skill("wave").primitive.weights()
        );
        back.delete("wave").unwrap();
        assert!(!d.join("wave.json").exists());
        assert!(back
            .delete("wave")
            .unwrap_err()
            .to_string()
            .contains("no such skill"));
        // no temporary file is left behind
        let left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(left.is_empty(), "{left:?}");
    }
}
