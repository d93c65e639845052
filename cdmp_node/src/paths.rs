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

/// The one-line form of a TOML error: `line L: <message>`, or the message alone when it is about
/// the whole file (the crate's own text spans several lines, with a caret under the culprit).
pub fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().replace('\n', " ");
    match e.span() {
        // a missing table or key spans the whole file: no line to name
        Some(span) if span.start > 0 || span.end < text.len() => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}: {msg}")
        }
        _ => msg,
    }
}

/// Reads the robot config at `path` ([`cdmp::RobotConfig`]); errors in one line naming the file
/// and, for TOML mistakes, the line.
///
/// # Errors
/// The file cannot be read or is not a robot config.
pub fn load_robot_config(path: &Path) -> anyhow::Result<cdmp::RobotConfig> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("robot config {}: cannot read it: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "robot config {}: {}",
            path.display(),
            toml_error_line(&text, &e)
        )
    })
}

/// Where a missing URDF comes from, for the error that names it.
fn missing_urdf_hint(path: &Path, repo_root: &Path) -> &'static str {
    if path.starts_with(repo_root.join("build/robots/pybullet_data")) {
        "; it is the prepared copy of a pybullet_data URDF, written by the sim bridge or by \
         `.venv/bin/python launch_scripts/prepare_robot.py <robot config>`"
    } else if path.starts_with(repo_root.join("build/icub")) {
        "; it is the cleaned iCub URDF, written by `launch_scripts/setup.sh`"
    } else {
        ""
    }
}

/// Warns once per process (the node loads its robot config more than once at start).
fn warn_once(msg: String) {
    static SEEN: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    let mut seen = SEEN
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if !seen.contains(&msg) {
        log::warn!("{msg}");
        seen.push(msg);
    }
}

/// Every name of `cfg` checked against its URDF `robot` (read from `path`), the rules of
/// `sim_bridge.config.check_robot` on the Python side: the first mistake, naming the key and the
/// value (`robot.active_joints[6] = 'joint7': no such joint in <urdf> (...)`).
///
/// `robot.base_link`, `robot.end_effector` and `robot.monitored_links[i]` are links of the URDF;
/// `robot.active_joints[i]` are revolute or prismatic joints (not fixed, not mimic, not
/// continuous: the CDMP needs finite position limits) whose limits are an interval;
/// `robot.base_link` is moved by no active joint; `home.<joint>` names joints of the URDF;
/// `limits.<joint>`, `kinematic_limits.velocity.<joint>` and `.acceleration.<joint>` active
/// joints; `robot.end_effector` is moved by at least one active joint.
///
/// # Errors
/// The first mistake.
pub fn check_robot(
    cfg: &cdmp::RobotConfig,
    robot: &urdf_rs::Robot,
    path: &Path,
) -> anyhow::Result<()> {
    use anyhow::bail;
    use urdf_rs::JointType;
    let src = path.display();
    let r = &cfg.robot;
    let is_link = |name: &str| robot.links.iter().any(|l| l.name == name);
    let joint = |name: &str| robot.joints.iter().find(|j| j.name == name);
    let by_child = |link: &str| robot.joints.iter().find(|j| j.child.link == link);
    // the joints between `link` and the root, nearest first
    let above = |link: &str| {
        let mut out: Vec<&str> = Vec::new();
        let mut cur = link.to_string();
        while let Some(j) = by_child(&cur) {
            if out.len() > robot.joints.len() {
                break;
            }
            out.push(&j.name);
            cur = j.parent.link.clone();
        }
        out
    };
    if !is_link(&r.base_link) {
        bail!("robot.base_link = '{}': no such link in {src}", r.base_link);
    }
    let movable: Vec<&str> = robot
        .joints
        .iter()
        .filter(|j| {
            matches!(j.joint_type, JointType::Revolute | JointType::Prismatic) && j.mimic.is_none()
        })
        .map(|j| j.name.as_str())
        .collect();
    for (i, name) in r.active_joints.iter().enumerate() {
        let key = format!("robot.active_joints[{i}] = '{name}'");
        let Some(j) = joint(name) else {
            bail!(
                "{key}: no such joint in {src} (its movable joints: {})",
                movable.join(", ")
            );
        };
        match j.joint_type {
            JointType::Revolute | JointType::Prismatic => {}
            JointType::Continuous => bail!(
                "{key} is a continuous joint in {src} (no position limits): the CDMP bounds every \
                 active joint; leave it out of robot.active_joints (held at its [home] value) or \
                 give it limits in the URDF (type=\"revolute\" with <limit lower upper>)"
            ),
            ref t => bail!(
                "{key} is a {} joint in {src}: only revolute and prismatic joints can be active",
                format!("{t:?}").to_lowercase()
            ),
        }
        if let Some(m) = &j.mimic {
            bail!(
                "{key} mimics joint '{}' in {src}: make '{}' active instead",
                m.joint,
                m.joint
            );
        }
        let (l, u) = (j.limit.lower, j.limit.upper);
        if !(l.is_finite() && u.is_finite() && l < u) {
            bail!("{key}: its URDF limits [{l}, {u}] in {src} are not an interval");
        }
    }
    if let Some(j) = above(&r.base_link)
        .into_iter()
        .find(|j| r.active_joints.iter().any(|a| a == j))
    {
        bail!(
            "robot.base_link = '{}' is moved by active joint '{j}'",
            r.base_link
        );
    }
    if !is_link(&r.end_effector) {
        bail!(
            "robot.end_effector = '{}': no such link in {src}",
            r.end_effector
        );
    }
    let ee_above = above(&r.end_effector);
    if !ee_above
        .iter()
        .any(|j| r.active_joints.iter().any(|a| a == j))
    {
        bail!(
            "robot.end_effector = '{}' is not moved by any of robot.active_joints (the joints \
             between it and the root: {})",
            r.end_effector,
            if ee_above.is_empty() {
                "none".to_string()
            } else {
                ee_above.join(", ")
            }
        );
    }
    for (i, l) in r.monitored_links.iter().enumerate() {
        if !is_link(l) {
            bail!("robot.monitored_links[{i}] = '{l}': no such link in {src}");
        }
    }
    for j in cfg.home.keys() {
        if joint(j).is_none() {
            bail!("home.{j}: no such joint in {src}");
        }
    }
    let kin = cfg.kinematic_limits.as_ref();
    let tables: [(&str, Vec<&String>); 3] = [
        ("limits", cfg.limits.keys().collect()),
        (
            "kinematic_limits.velocity",
            kin.map(|k| k.velocity.keys().collect()).unwrap_or_default(),
        ),
        (
            "kinematic_limits.acceleration",
            kin.map(|k| k.acceleration.keys().collect())
                .unwrap_or_default(),
        ),
    ];
    for (table, names) in tables {
        for j in names {
            if joint(j).is_none() {
                bail!("{table}.{j}: no such joint in {src}");
            }
            if !r.active_joints.contains(j) {
                bail!("{table}.{j}: '{j}' is not one of robot.active_joints");
            }
        }
    }
    Ok(())
}

/// One note per `[limits]` entry of `cfg` wider than the URDF's limits of its joint (which the
/// core's [`cdmp::RobotConfig::active_limits`] clips to them): the key, the joint and both values.
pub fn wider_limits(cfg: &cdmp::RobotConfig, model: &cdmp::RobotModel) -> Vec<String> {
    let mut notes = Vec::new();
    for (j, &[l, u]) in &cfg.limits {
        let Ok((ul, uu)) = model.joint_limits(j) else {
            continue;
        };
        if l < ul || u > uu {
            notes.push(format!(
                "limits.{j} = [{l}, {u}] is wider than the URDF's limits [{ul}, {uu}] of {j}: \
                 clipped to [{}, {}]",
                l.max(ul),
                u.min(uu)
            ));
        }
    }
    notes
}

/// Reads the URDF of `cfg` ([`urdf_of`]), checks the config against it ([`check_robot`]; the
/// end effector must move with an active joint) and builds the model and the chain of its
/// active joints ([`cdmp::Chain::new`]). A `[limits]` entry wider than the URDF's is logged as a
/// warning ([`wider_limits`]) and clipped by the core.
///
/// # Errors
/// One line naming the key and the value: the URDF missing or not loading, and the mistakes of
/// [`check_robot`].
pub fn load_chain(
    cfg: &cdmp::RobotConfig,
    repo_root: &Path,
) -> anyhow::Result<(cdmp::RobotModel, cdmp::Chain)> {
    let path = urdf_of(cfg, repo_root);
    let src = path.display().to_string();
    let text = std::fs::read_to_string(&path).map_err(|e| {
        anyhow::anyhow!(
            "robot.urdf = {src}: cannot read it: {e}{}",
            missing_urdf_hint(&path, repo_root)
        )
    })?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| {
        anyhow::anyhow!(
            "robot.urdf = {src}: not a URDF that loads: {}",
            e.to_string().replace('\n', " ")
        )
    })?;
    let model = cdmp::RobotModel::from_urdf_robot(&robot, &src)
        .map_err(|e| anyhow::anyhow!("robot.urdf = {src}: not a URDF that loads: {e}"))?;
    check_robot(cfg, &robot, &path)?;
    let chain = cdmp::Chain::new(&model, &cfg.chain_spec())
        .map_err(|e| anyhow::anyhow!("robot config on {src}: {e}"))?;
    for note in wider_limits(cfg, &model) {
        warn_once(format!("robot config: {note}"));
    }
    Ok((model, chain))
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

    /// The robot config of the test arm (tests/data/arm3_transmission_mimic.urdf) with `edit`
    /// applied to its text: the config's error, in one line.
    fn arm3_error(edit: impl Fn(&str) -> String) -> String {
        let urdf = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/data/arm3_transmission_mimic.urdf")
            .canonicalize()
            .expect("test URDF");
        let text = edit(&arm3_config(&urdf));
        let cfg = match cdmp::RobotConfig::from_toml_str(&text, "arm3.toml") {
            Ok(c) => c,
            Err(e) => return e.to_string(),
        };
        match load_chain(&cfg, Path::new("/")) {
            Ok(_) => String::new(),
            Err(e) => format!("{e:#}"),
        }
    }

    fn arm3_config(urdf: &Path) -> String {
        format!(
            r#"[robot]
model = "arm3"
urdf = "{}"
base_link = "base"
base_position = [0.0, 0.0, 0.0]
base_yaw = 0.0
active_joints = ["j1", "j2", "j3"]
end_effector = "tool"
monitored_links = ["l2", "l3"]
[home]
j2 = 0.3
finger_a_joint = 0.02
[limits]
"#,
            urdf.display()
        )
    }

    #[test]
    fn a_urdf_with_transmissions_mimic_fixed_and_continuous_joints_loads() {
        assert_eq!(arm3_error(|t| t.to_string()), "");
        let urdf = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/data/arm3_transmission_mimic.urdf");
        let cfg =
            cdmp::RobotConfig::from_toml_str(&arm3_config(&urdf), "arm3.toml").expect("config");
        let (model, chain) = load_chain(&cfg, Path::new("/")).expect("chain");
        assert_eq!(chain.joint_names(), vec!["j1", "j2", "j3"]);
        // the <joint> of a <transmission> is not a second j1
        assert_eq!(
            model.joint_names().iter().filter(|j| **j == "j1").count(),
            1
        );
    }

    #[test]
    fn every_robot_config_mistake_is_named_by_its_key() {
        let active = |list: &str| {
            let list = list.to_string();
            move |t: &str| t.replace(r#"["j1", "j2", "j3"]"#, &list)
        };
        type Edit = Box<dyn Fn(&str) -> String>;
        let cases: Vec<(Edit, &str)> = vec![
            (
                Box::new(active(r#"["j1", "j2", "j7"]"#)),
                "robot.active_joints[2] = 'j7': no such joint in ",
            ),
            (
                Box::new(active(r#"["j1", "tool_fixed", "j3"]"#)),
                "robot.active_joints[1] = 'tool_fixed' is a fixed joint in ",
            ),
            (
                Box::new(active(r#"["spin", "j2", "j3"]"#)),
                "robot.active_joints[0] = 'spin' is a continuous joint in ",
            ),
            (
                Box::new(active(r#"["j1", "j2", "j3", "finger_b_joint"]"#)),
                "robot.active_joints[3] = 'finger_b_joint' mimics joint 'finger_a_joint'",
            ),
            (
                Box::new(|t: &str| t.replace(r#"base_link = "base""#, r#"base_link = "nope""#)),
                "robot.base_link = 'nope': no such link in ",
            ),
            (
                Box::new(|t: &str| t.replace(r#"base_link = "base""#, r#"base_link = "l2""#)),
                "robot.base_link = 'l2' is moved by active joint 'j2'",
            ),
            (
                Box::new(|t: &str| t.replace(r#"end_effector = "tool""#, r#"end_effector = "nope""#)),
                "robot.end_effector = 'nope': no such link in ",
            ),
            (
                Box::new(|t: &str| t.replace(r#"end_effector = "tool""#, r#"end_effector = "wheel""#)),
                "robot.end_effector = 'wheel' is not moved by any of robot.active_joints (the joints \
                 between it and the root: spin, world_fixed)",
            ),
            (
                Box::new(|t: &str| t.replace(r#"["l2", "l3"]"#, r#"["l2", "l9"]"#)),
                "robot.monitored_links[1] = 'l9': no such link in ",
            ),
            (
                Box::new(|t: &str| t.replace("j2 = 0.3", "j9 = 0.3")),
                "home.j9: no such joint in ",
            ),
            (
                Box::new(|t: &str| format!("{t}spin = [-1.0, 1.0]\n")),
                "limits.spin: 'spin' is not one of robot.active_joints",
            ),
            (
                Box::new(|t: &str| format!("{t}j8 = [-1.0, 1.0]\n")),
                "limits.j8: no such joint in ",
            ),
            (
                Box::new(|t: &str| {
                    t.replace(
                        "arm3_transmission_mimic.urdf",
                        "no_such_file.urdf",
                    )
                }),
                "robot.urdf = ",
            ),
        ];
        for (edit, expected) in cases {
            let e = arm3_error(edit);
            assert!(e.contains(expected), "expected {expected:?} in {e:?}");
            assert!(!e.contains('\n'), "one line: {e:?}");
        }
        let e = arm3_error(|t| t.replace("arm3_transmission_mimic.urdf", "no_such_file.urdf"));
        assert!(e.contains("no_such_file.urdf: cannot read it"), "{e}");
    }

    #[test]
    fn a_urdf_that_does_not_load_is_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        let bad = dir.path().join("bad.urdf");
        std::fs::write(
            &bad,
            "<robot name='x'><link name='a'/><joint name='j' type='revolute'>",
        )
        .expect("write");
        let text = format!(
            "[robot]\nmodel = 'x'\nurdf = '{}'\nbase_position = [0.0, 0.0, 0.0]\nbase_yaw = 0.0\n\
             active_joints = ['j']\nend_effector = 'a'\n",
            bad.display()
        );
        let cfg = cdmp::RobotConfig::from_toml_str(&text, "x.toml").expect("config");
        let e = format!("{:#}", load_chain(&cfg, dir.path()).unwrap_err());
        assert!(
            e.starts_with(&format!(
                "robot.urdf = {}: not a URDF that loads",
                bad.display()
            )),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn limits_wider_than_the_urdf_are_noted_with_both_values() {
        let urdf = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/data/arm3_transmission_mimic.urdf");
        let text = format!("{}j1 = [-3.0, 1.0]\nj2 = [-1.0, 1.0]\n", arm3_config(&urdf));
        let cfg = cdmp::RobotConfig::from_toml_str(&text, "arm3.toml").expect("config");
        let (model, chain) =
            load_chain(&cfg, Path::new("/")).expect("wider limits are clipped, not refused");
        assert_eq!(
            wider_limits(&cfg, &model),
            vec!["limits.j1 = [-3, 1] is wider than the URDF's limits [-2, 2] of j1: clipped to [-2, 1]"]
        );
        let lim = cfg.active_limits(&chain).expect("limits");
        assert_eq!((lim.lower()[0], lim.upper()[0]), (-2.0, 1.0));
    }

    #[test]
    fn a_robot_config_toml_mistake_is_one_line_with_its_line() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("r.toml");
        std::fs::write(&p, "[robot]\nmodel = 'x'\nbogus = 1\n").expect("write");
        let e = format!("{:#}", load_robot_config(&p).unwrap_err());
        assert!(e.contains("r.toml: line 3: unknown field `bogus`"), "{e}");
        assert!(!e.contains('\n'), "{e}");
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
