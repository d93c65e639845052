//! PI² and the skill library: a learned skill stored as a library skill ([`library_skill`], named
//! [`default_name`] or the request's `skill_name`), and a library skill as the initial policy of
//! a run ([`initial_policy`]: its joints mapped by name onto the task's).

use std::path::{Path, PathBuf};

use anyhow::Context;
use cdmp::learning::{Skill, TaskKind};
use cdmp::tasks::ball_drop::BallDropTask;
use cdmp::Primitive;

use crate::ros::msgs::LearnPI2Request;
use crate::skills::library::{check_name, Library, SkillFile, FORMAT};

/// Where a run's learned skill goes in the library, and the library skill it starts from.
#[derive(Debug, Clone)]
pub struct LibraryLink {
    /// The learned skill's library name.
    pub name: String,
    /// The library skill of `from_skill` (name, skill), if set.
    pub from: Option<(String, SkillFile)>,
}

/// The library side of a request for `task`: `from_skill` looked up, the learned skill's name
/// (`skill_name` or [`default_name`]) checked against the naming rule and against a taught skill
/// of that name (a PI² skill of that name is replaced).
///
/// # Errors
/// A refusal naming the field and its value.
pub fn link(r: &LearnPI2Request, task: TaskKind, library: &Library) -> Result<LibraryLink, String> {
    let from_name = r.from_skill.trim();
    let from = if from_name.is_empty() {
        None
    } else {
        match library.get(from_name) {
            Some(s) => Some((from_name.to_string(), s.clone())),
            None => {
                return Err(format!(
                    "from_skill = '{from_name}': no such skill in the library {} ({} skills)",
                    library.dir().display(),
                    library.names("").len()
                ))
            }
        }
    };
    let name = match r.skill_name.trim() {
        "" => default_name(task, r.seed, from.as_ref().map(|f| f.0.as_str())),
        n => n.to_string(),
    };
    check_name(&name).map_err(|e| format!("skill_name: {e}"))?;
    if let Some(s) = library.get(&name) {
        if s.source != "pi2" {
            return Err(format!(
                "skill_name = '{name}': a {} skill of that name is in the library (choose another skill_name)",
                s.source
            ));
        }
    }
    Ok(LibraryLink { name, from })
}

/// The skill file of a run (the resume rules: same task, seed and `from_skill`):
/// `skill_<task>_seed<S>.json`, `skill_<task>_seed<S>_from_<skill>.json` for a run from a
/// library skill.
pub fn run_skill_path(dir: &Path, task: TaskKind, seed: u64, from: Option<&str>) -> PathBuf {
    match from {
        Some(f) => dir.join(format!("skill_{task}_seed{seed}_from_{f}.json")),
        None => super::skill_path(dir, task, seed),
    }
}

/// The library name of a run's skill: `<task>_seed<S>`, with `_from_<skill>` for a run started
/// from library skill `from`.
pub fn default_name(task: TaskKind, seed: u64, from: Option<&str>) -> String {
    match from {
        Some(f) => format!("{task}_seed{seed}_from_{f}"),
        None => format!("{task}_seed{seed}"),
    }
}

/// The library skill of a learned PI² skill: the learned primitive (with the learned goal) over
/// the task's joints, all of them moved, over the learned motion's duration.
pub fn library_skill(s: &Skill, name: &str) -> SkillFile {
    let n = s.joint_names.len().max(1);
    let samples = s.learned_positions.len() / n;
    let duration_s = if samples > 1 && s.learned_dt > 0.0 {
        (samples - 1) as f64 * s.learned_dt
    } else {
        s.primitive.tau()
    };
    SkillFile {
        format: FORMAT.into(),
        version: 1,
        name: name.into(),
        source: "pi2".into(),
        joint_names: s.joint_names.clone(),
        moved_joints: s.joint_names.clone(),
        duration_s,
        rmse_rad: 0.0,
        pulled_samples: 0,
        primitive: s.primitive.clone(),
    }
}

/// The best-evaluated policy of a run: the update with the lowest noise-free cost of
/// `s.eval_costs` (`eval_costs[u - 1]` evaluates the policy after update `u`) among `policies`
/// (updates done, policy; those of this session): `(update, cost, policy)`.
pub fn best_policy<'a>(
    s: &Skill,
    policies: &'a [(usize, Primitive)],
) -> Option<(usize, f64, &'a Primitive)> {
    policies
        .iter()
        .filter_map(|(u, p)| {
            let c = *s.eval_costs.get(u.checked_sub(1)?)?;
            c.is_finite().then_some((*u, c, p))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// The initial policy of a run from library skill `name`: its primitive restricted to the task's
/// joints, in the task's order, in the task's space (its limits and kinematic limits; the shape
/// weights are kept in DMP space, as [`Primitive::with_space`] does), with the skill's goal.
///
/// Every task joint must be a joint of the skill; a skill joint the task does not have is dropped
/// when the skill holds it, and refused when the skill moves it.
///
/// # Errors
/// A refusal naming the skill and the joints that do not match, or a primitive the task cannot
/// take (its goal outside the task's limits).
pub fn initial_policy(
    name: &str,
    skill: &SkillFile,
    task: &BallDropTask,
) -> Result<Primitive, String> {
    let missing: Vec<&str> = task
        .joint_names
        .iter()
        .filter(|j| !skill.joint_names.contains(j))
        .map(String::as_str)
        .collect();
    let extra: Vec<&str> = skill
        .moved_joints
        .iter()
        .filter(|j| !task.joint_names.contains(j))
        .map(String::as_str)
        .collect();
    if !missing.is_empty() || !extra.is_empty() {
        let mut why = Vec::new();
        if !missing.is_empty() {
            why.push(format!("it has no {missing:?}"));
        }
        if !extra.is_empty() {
            why.push(format!("it moves {extra:?}, which the task does not learn"));
        }
        return Err(format!(
            "from_skill = '{name}': its joints do not match the task's {:?}: {}",
            task.joint_names,
            why.join("; ")
        ));
    }
    let idx: Vec<usize> = task
        .joint_names
        .iter()
        .filter_map(|j| skill.joint_names.iter().position(|n| n == j))
        .collect();
    select(&skill.primitive, &idx)
        .and_then(|p| {
            Ok(p.with_space(task.primitive.space().clone())?
                .with_kinematic_limits(task.primitive.kinematic_limits().cloned())?)
        })
        .and_then(|p| {
            // the learner starts at the skill's goal: it must be a goal of the task's CDMP
            p.to_dmp_space("goal", p.goal())?;
            Ok(p)
        })
        .map_err(|e| format!("from_skill = '{name}': not an initial policy of the task: {e:#}"))
}

/// The DoFs `idx` of `p`, in that order, as a plain DMP (no limits, no kinematic limits).
fn select(p: &Primitive, idx: &[usize]) -> anyhow::Result<Primitive> {
    let nb = p.n_basis();
    let mut v = serde_json::to_value(p).context("serialising the primitive")?;
    let pick = |v: &serde_json::Value, key: &str| -> anyhow::Result<serde_json::Value> {
        let a = v[key]
            .as_array()
            .with_context(|| format!("primitive.{key} is not an array"))?;
        Ok(serde_json::Value::Array(
            idx.iter().map(|&i| a[i].clone()).collect(),
        ))
    };
    for key in ["start", "goal", "scaling"] {
        v[key] = pick(&v, key)?;
    }
    let w = p.weights();
    v["weights"] = serde_json::json!(idx
        .iter()
        .flat_map(|&i| w[i * nb..(i + 1) * nb].iter().copied())
        .collect::<Vec<f64>>());
    v["space"] = serde_json::json!({"kind": "joint"});
    if let Some(o) = v.as_object_mut() {
        o.remove("kinematic_limits");
        o.remove("report");
    }
    serde_json::from_value(v).context("the selected primitive")
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdmp::DmpConfig;

    /// A library skill over the task's joints in reverse order plus a held extra joint, with a
    /// goal inside the task's limits and distinct weights per joint.
    fn reversed_skill(task: &BallDropTask) -> SkillFile {
        let mut names: Vec<String> = task.joint_names.iter().rev().cloned().collect();
        names.push("r_wrist".into());
        let n = names.len();
        let rev = |v: &[f64], extra: f64| {
            let mut r: Vec<f64> = v.iter().rev().copied().collect();
            r.push(extra);
            r
        };
        let start = rev(&task.start, 0.0);
        let goal = rev(&task.goal, 0.1);
        let mut p =
            Primitive::min_jerk(&DmpConfig::with_basis(6), &start, &goal, 2.0, None).unwrap();
        let w: Vec<f64> = (0..n * 6).map(|k| k as f64).collect();
        p.set_weights(&w).unwrap();
        SkillFile {
            format: FORMAT.into(),
            version: 1,
            name: "taught".into(),
            source: "demonstration".into(),
            moved_joints: names[..n - 1].to_vec(),
            joint_names: names,
            duration_s: 2.0,
            rmse_rad: 1e-3,
            pulled_samples: 0,
            primitive: p,
        }
    }

    #[test]
    fn a_skill_maps_onto_the_task_joints_by_name() {
        let task = super::super::tests::task();
        let s = reversed_skill(&task);
        let n = task.joint_names.len();
        let p = initial_policy("taught", &s, &task).unwrap();
        assert_eq!(p.n_dofs(), n);
        assert_eq!(p.n_basis(), 6);
        assert_eq!(p.space(), task.primitive.space());
        assert_eq!(p.kinematic_limits(), task.primitive.kinematic_limits());
        for (j, name) in task.joint_names.iter().enumerate() {
            let i = s.joint_names.iter().position(|x| x == name).unwrap();
            assert!((p.goal()[j] - task.goal[j]).abs() < 1e-12, "{name}");
            assert_eq!(p.goal()[j], s.primitive.goal()[i]);
            assert_eq!(
                p.weights()[j * 6..(j + 1) * 6],
                s.primitive.weights()[i * 6..(i + 1) * 6]
            );
        }
        // PI² takes it as its initial policy
        let cfg = cdmp::learning::LearnRequest {
            task: TaskKind::BallDrop,
            updates: 1,
            rollouts: 2,
            noise_std: None,
            noise_decay: None,
            noise_mode: None,
            seed: 1,
        }
        .pi2_config(&task.settings.pi2, 0)
        .unwrap();
        let l = task.learner_from(cfg, p.clone()).unwrap();
        assert_eq!(l.learned_primitive().unwrap().weights(), p.weights());
    }

    #[test]
    fn mismatching_joints_are_refused_by_name() {
        let task = super::super::tests::task();
        let mut s = reversed_skill(&task);
        // a moved joint the task does not learn
        s.moved_joints.push("r_wrist".into());
        let e = initial_policy("taught", &s, &task).unwrap_err();
        assert!(
            e.contains("'taught'") && e.contains("\"r_wrist\"") && e.contains("moves"),
            "{e}"
        );
        // a task joint the skill does not have
        let mut s = reversed_skill(&task);
        let gone = s.joint_names[0].clone();
        s.joint_names[0] = "elsewhere".into();
        s.moved_joints.retain(|j| *j != gone);
        let e = initial_policy("taught", &s, &task).unwrap_err();
        assert!(e.contains(&format!("has no [\"{gone}\"]")), "{e}");
        // a goal outside the task's limits
        let mut s = reversed_skill(&task);
        let mut g = s.primitive.goal().to_vec();
        g[0] = 10.0;
        let mut p = s.primitive.clone();
        p.set_goal(&g).unwrap();
        s.primitive = p;
        let e = initial_policy("taught", &s, &task).unwrap_err();
        assert!(e.contains("not an initial policy"), "{e}");
    }

    /// A learned skill of the task (its initial policy, two updates done).
    fn learned(task: &BallDropTask) -> Skill {
        let n = task.joint_names.len();
        Skill {
            format: cdmp::learning::FORMAT.into(),
            version: 1,
            task: "ball_drop".into(),
            seed: 3,
            updates_done: 2,
            updates_total: 2,
            rollouts_per_update: 2,
            joint_names: task.joint_names.clone(),
            start: task.start.clone(),
            goal: task.goal.clone(),
            primitive: task.primitive.clone(),
            rollout_costs: vec![1.5; 4],
            rollout_success: vec![true; 4],
            eval_costs: vec![1.0; 2],
            eval_success: vec![true; 2],
            first_success_rollout: Some(1),
            next_noise_std: [0.3, 0.1],
            initial_eval: None,
            records: Vec::new(),
            learned_positions: vec![0.0; 3 * n],
            learned_velocities: vec![0.0; 3 * n],
            learned_accelerations: vec![0.0; 3 * n],
            initial_positions: vec![0.0; 3 * n],
            learned_dt: 0.5,
            wall_time_s: 1.0,
        }
    }

    fn request(from_skill: &str, skill_name: &str) -> LearnPI2Request {
        LearnPI2Request {
            task: "ball_drop".into(),
            updates: 2,
            seed: 3,
            from_skill: from_skill.into(),
            skill_name: skill_name.into(),
            ..Default::default()
        }
    }

    #[test]
    fn a_learned_skill_is_a_library_skill() {
        assert_eq!(default_name(TaskKind::BallDrop, 3, None), "ball_drop_seed3");
        assert_eq!(
            default_name(TaskKind::BallDrop, 3, Some("wave")),
            "ball_drop_seed3_from_wave"
        );
        let task = super::super::tests::task();
        let dir = tempfile::tempdir().unwrap();
        let (mut lib, _) = Library::load(dir.path()).unwrap();
        let l = link(&request("", ""), TaskKind::BallDrop, &lib).unwrap();
        assert_eq!(l.name, "ball_drop_seed3");
        assert!(l.from.is_none());
        let file = library_skill(&learned(&task), &l.name);
        assert_eq!((file.source.as_str(), file.duration_s), ("pi2", 1.0));
        assert_eq!(file.moved_joints, task.joint_names);
        lib.store(file, true).unwrap();
        // a restart loads it as a library skill (listed, executable over the task's joints)
        let (back, skipped) = Library::load(dir.path()).unwrap();
        assert!(skipped.is_empty(), "{skipped:?}");
        assert_eq!(back.names(""), ["ball_drop_seed3"]);
        let s = back.get("ball_drop_seed3").unwrap();
        assert_eq!(s.primitive.weights(), task.primitive.weights());
        assert_eq!(s.joint_names, task.joint_names);
        // the shipped node plans for the same joints: ~/execute_skill takes the learned skill
        let node = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/node.toml");
        let node = crate::node::config::NodeConfig::load(&node).unwrap();
        assert_eq!(s.joint_names, node.joints.names);
        // a second run of that name replaces a PI² skill; the next run can start from it
        let l = link(&request("ball_drop_seed3", ""), TaskKind::BallDrop, &back).unwrap();
        assert_eq!(l.name, "ball_drop_seed3_from_ball_drop_seed3");
        assert_eq!(l.from.as_ref().unwrap().0, "ball_drop_seed3");
        assert!(link(&request("", "ball_drop_seed3"), TaskKind::BallDrop, &back).is_ok());
        let p = initial_policy("ball_drop_seed3", &l.from.unwrap().1, &task).unwrap();
        assert_eq!(p.weights(), task.primitive.weights());
        assert_eq!(
            run_skill_path(dir.path(), TaskKind::BallDrop, 3, Some("wave")),
            dir.path().join("skill_ball_drop_seed3_from_wave.json")
        );
    }

    #[test]
    fn the_best_policy_is_the_lowest_evaluation_of_this_session() {
        let task = super::super::tests::task();
        let mut s = learned(&task);
        s.eval_costs = vec![5.0, 2.0, 3.0, f64::NAN];
        let p = |k: f64| {
            let mut p = task.primitive.clone();
            let w: Vec<f64> = p.weights().iter().map(|_| k).collect();
            p.set_weights(&w).unwrap();
            p
        };
        let policies = vec![(2, p(2.0)), (3, p(3.0)), (4, p(4.0))];
        let (u, c, best) = best_policy(&s, &policies).unwrap();
        assert_eq!((u, c), (2, 2.0));
        assert!(best.weights().iter().all(|&w| w == 2.0));
        // update 1 was of a resumed run (its policy unknown here); update 4 not evaluated
        let (u, _, _) = best_policy(&s, &policies[1..]).unwrap();
        assert_eq!(u, 3);
        assert!(best_policy(&s, &policies[2..]).is_none());
        assert!(best_policy(&s, &[]).is_none());
    }

    #[test]
    fn unknown_skills_bad_names_and_taught_names_are_refused() {
        let task = super::super::tests::task();
        let dir = tempfile::tempdir().unwrap();
        let (mut lib, _) = Library::load(dir.path()).unwrap();
        lib.store(reversed_skill(&task), false).unwrap();
        let e = link(&request("nope", ""), TaskKind::BallDrop, &lib).unwrap_err();
        assert!(
            e.contains("from_skill = 'nope'") && e.contains("no such skill"),
            "{e}"
        );
        let e = link(&request("", "a b"), TaskKind::BallDrop, &lib).unwrap_err();
        assert!(e.contains("skill_name") && e.contains("'a b'"), "{e}");
        let e = link(&request("", "taught"), TaskKind::BallDrop, &lib).unwrap_err();
        assert!(
            e.contains("'taught'") && e.contains("demonstration skill"),
            "{e}"
        );
        // a default name too long for the rule asks for a skill_name
        let mut long = reversed_skill(&task);
        long.name = "x".repeat(60);
        lib.store(long, false).unwrap();
        let e = link(&request(&"x".repeat(60), ""), TaskKind::BallDrop, &lib).unwrap_err();
        assert!(e.contains("skill_name"), "{e}");
        let l = link(&request("taught", "from_taught"), TaskKind::BallDrop, &lib).unwrap();
        assert_eq!(l.name, "from_taught");
    }
}
