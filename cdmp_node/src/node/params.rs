//! The node's configuration as ROS 2 parameters.
//!
//! Every value of the node config is a parameter named by its TOML path (`plan.duration_s`,
//! `online.period_s`, `plan.goal_policy.kind`, ...). Where a value comes from, later wins:
//!
//! 1. the TOML file (`--config`), with the defaults of the keys it leaves out;
//! 2. `--params-file` files, in order, in the ROS 2 YAML layout: the entries whose node key
//!    matches the node's fully qualified name (`/**`, `/ns/name`, `name` = `/name`, `*` one
//!    token, `**` any), each `ros__parameters:` mapping flattened with dots;
//! 3. `-p name:=value`, in order.
//!
//! At run time [`SETTABLE`] may be set (`ros2 param set`), checked with the whole config's
//! validation; every other parameter is refused with the way to set it at start.

use std::path::Path;

use anyhow::{anyhow, bail, Context as _, Result};
use ros2_client::ParameterValue;

use super::config::NodeConfig;
use crate::ros::args::ParamValue;

/// The parameters that may be set while the node runs (they apply from the next goal).
pub const SETTABLE: [&str; 4] = [
    "plan.duration_s",
    "plan.dt_s",
    "plan.planner",
    "kinematics.link_field_factor",
];

/// An override of a config value: its parameter name, value and where it came from.
#[derive(Debug, Clone)]
pub struct Override {
    /// Parameter name (`plan.duration_s`).
    pub name: String,
    /// The value (YAML).
    pub value: ParamValue,
    /// `-p`, or the file it came from.
    pub source: String,
}

/// Whether the node key `pattern` of a parameters file matches the node `fqn` (`/ns/name`).
pub fn node_key_matches(pattern: &str, fqn: &str) -> bool {
    let pattern = if pattern.starts_with('/') {
        pattern.to_string()
    } else {
        format!("/{pattern}")
    };
    let p: Vec<&str> = pattern.split('/').skip(1).collect();
    let n: Vec<&str> = fqn.split('/').skip(1).filter(|t| !t.is_empty()).collect();
    fn rec(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => rec(&p[1..], n) || (!n.is_empty() && rec(p, &n[1..])),
            (Some(&"*"), Some(_)) => rec(&p[1..], &n[1..]),
            (Some(a), Some(b)) => a == b && rec(&p[1..], &n[1..]),
            _ => false,
        }
    }
    rec(&p, &n)
}

fn flatten_yaml(prefix: &str, v: &ParamValue, out: &mut Vec<(String, ParamValue)>) -> Result<()> {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, v) in m {
                let k = k
                    .as_str()
                    .ok_or_else(|| anyhow!("{prefix}: a key {k:?} that is not a string"))?;
                let name = if prefix.is_empty() {
                    k.to_string()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten_yaml(&name, v, out)?;
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
    Ok(())
}

/// The parameters a ROS 2 parameters file gives the node `fqn`, in file order.
///
/// # Errors
/// An unreadable file, bad YAML or a layout other than `node: {ros__parameters: {...}}`,
/// naming the file.
pub fn load_params_file(path: &Path, fqn: &str) -> Result<Vec<Override>> {
    let what = format!("--params-file {}", path.display());
    let text = std::fs::read_to_string(path).with_context(|| format!("{what}: cannot read"))?;
    let doc: ParamValue =
        serde_yaml::from_str(&text).with_context(|| format!("{what}: not YAML"))?;
    let serde_yaml::Value::Mapping(nodes) = doc else {
        bail!("{what}: the top level must map node names to {{ros__parameters: ...}}");
    };
    let mut out = Vec::new();
    for (key, body) in &nodes {
        let key = key
            .as_str()
            .ok_or_else(|| anyhow!("{what}: node key {key:?} is not a string"))?;
        let params = body
            .as_mapping()
            .and_then(|m| m.get("ros__parameters"))
            .ok_or_else(|| anyhow!("{what}: '{key}' has no ros__parameters mapping"))?;
        if !node_key_matches(key, fqn) {
            continue;
        }
        let mut flat = Vec::new();
        flatten_yaml("", params, &mut flat).with_context(|| format!("{what}: '{key}'"))?;
        out.extend(flat.into_iter().map(|(name, value)| Override {
            name,
            value,
            source: what.clone(),
        }));
    }
    Ok(out)
}

/// The YAML `v` as the TOML value replacing `old` (integers become floats where the config
/// holds a float; an array keeps the element type of the old one).
fn to_toml(v: &ParamValue, old: &toml::Value, what: &str) -> Result<toml::Value> {
    use serde_yaml::Value as Y;
    use toml::Value as T;
    let kind = |t: &T| t.type_str();
    Ok(match (v, old) {
        (Y::Bool(b), T::Boolean(_)) => T::Boolean(*b),
        (Y::Number(n), T::Integer(_)) if n.as_i64().is_some() => {
            T::Integer(n.as_i64().unwrap_or(0))
        }
        (Y::Number(n), T::Float(_)) => T::Float(n.as_f64().unwrap_or(f64::NAN)),
        (Y::String(s), T::String(_)) => T::String(s.clone()),
        (Y::Sequence(items), T::Array(old_items)) => {
            let proto = old_items.first().cloned().or_else(|| {
                items.first().map(|i| match i {
                    Y::Number(n) if n.is_f64() => T::Float(0.0),
                    Y::Number(_) => T::Float(0.0),
                    Y::Bool(_) => T::Boolean(false),
                    _ => T::String(String::new()),
                })
            });
            if let Some(T::Table(_)) = proto {
                bail!("{what} is a list of tables: set it in the TOML config");
            }
            let mut out = Vec::with_capacity(items.len());
            for (i, it) in items.iter().enumerate() {
                let p = proto.as_ref().unwrap_or(&T::Float(0.0));
                out.push(to_toml(it, p, &format!("{what}[{i}]"))?);
            }
            T::Array(out)
        }
        (v, old) => bail!(
            "{what} = {} must be a {} (the type of the config value)",
            yaml_text(v),
            kind(old)
        ),
    })
}

fn yaml_text(v: &ParamValue) -> String {
    serde_yaml::to_string(v)
        .map(|s| s.trim_end().to_string())
        .unwrap_or_else(|_| format!("{v:?}"))
}

/// `cfg` with `overrides` applied in order, deserialized again (not validated: the caller
/// validates the result).
///
/// # Errors
/// An unknown parameter, a value of the wrong type, or a config that no longer deserializes,
/// each naming the parameter, the value and its source.
pub fn apply(cfg: &NodeConfig, overrides: &[Override]) -> Result<NodeConfig> {
    if overrides.is_empty() {
        return Ok(cfg.clone());
    }
    let mut tree = toml::Value::try_from(cfg).context("serializing the node config")?;
    for o in overrides {
        let what = format!("parameter {} (from {})", o.name, o.source);
        let parts: Vec<&str> = o.name.split('.').collect();
        set_path(&mut tree, &parts, 0, o, &what)?;
    }
    let out: NodeConfig = tree.try_into().map_err(|e: toml::de::Error| {
        let names: Vec<&str> = overrides.iter().map(|o| o.name.as_str()).collect();
        anyhow!("parameters {}: {}", names.join(", "), e.message())
    })?;
    Ok(out)
}

fn set_path(
    at: &mut toml::Value,
    parts: &[&str],
    i: usize,
    o: &Override,
    what: &str,
) -> Result<()> {
    let table = at
        .as_table_mut()
        .ok_or_else(|| anyhow!("{what}: '{}' is not a table", parts[..i].join(".")))?;
    let part = parts[i];
    if i + 1 == parts.len() {
        let old = table.get(part).ok_or_else(|| unknown(what, &o.name))?;
        let new = to_toml(&o.value, old, what)?;
        table.insert(part.to_string(), new);
        Ok(())
    } else {
        let next = table.get_mut(part).ok_or_else(|| unknown(what, &o.name))?;
        set_path(next, parts, i + 1, o, what)
    }
}

fn unknown(what: &str, name: &str) -> anyhow::Error {
    let hint = if name.starts_with("kinematics.") {
        " (the config has no [kinematics] table, or no such key in it)"
    } else {
        ""
    };
    anyhow!("{what}: no such node config value{hint}; `ros2 param list` shows them all")
}

/// Every config value as a ROS parameter (name = TOML path), sorted by name. Lists of tables
/// (`kinematics.capsules`) are string arrays of one JSON object per table.
pub fn to_parameters(cfg: &NodeConfig) -> Vec<(String, ParameterValue)> {
    let mut out = Vec::new();
    if let Ok(tree) = toml::Value::try_from(cfg) {
        flatten_toml("", &tree, &mut out);
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn flatten_toml(prefix: &str, v: &toml::Value, out: &mut Vec<(String, ParameterValue)>) {
    use toml::Value as T;
    let name = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        T::Table(t) => {
            for (k, v) in t {
                flatten_toml(&name(k), v, out);
            }
        }
        leaf => out.push((prefix.to_string(), param_of(leaf))),
    }
}

fn param_of(v: &toml::Value) -> ParameterValue {
    use toml::Value as T;
    match v {
        T::Boolean(b) => ParameterValue::Boolean(*b),
        T::Integer(i) => ParameterValue::Integer(*i),
        T::Float(f) => ParameterValue::Double(*f),
        T::String(s) => ParameterValue::String(s.clone()),
        T::Datetime(d) => ParameterValue::String(d.to_string()),
        T::Array(a) if !a.is_empty() && a.iter().all(|x| x.is_bool()) => {
            ParameterValue::BooleanArray(a.iter().filter_map(T::as_bool).collect())
        }
        T::Array(a) if !a.is_empty() && a.iter().all(|x| x.is_integer()) => {
            ParameterValue::IntegerArray(a.iter().filter_map(T::as_integer).collect())
        }
        T::Array(a) if !a.is_empty() && a.iter().all(|x| x.is_float() || x.is_integer()) => {
            ParameterValue::DoubleArray(
                a.iter()
                    .filter_map(|x| x.as_float().or(x.as_integer().map(|i| i as f64)))
                    .collect(),
            )
        }
        T::Array(a) => ParameterValue::StringArray(
            a.iter()
                .map(|x| match x {
                    T::String(s) => s.clone(),
                    other => serde_json::to_string(other).unwrap_or_default(),
                })
                .collect(),
        ),
        T::Table(_) => ParameterValue::NotSet,
    }
}

/// A ROS parameter value as YAML (for [`apply`]).
pub fn yaml_of(v: &ParameterValue) -> ParamValue {
    use serde_yaml::Value as Y;
    match v {
        ParameterValue::NotSet => Y::Null,
        ParameterValue::Boolean(b) => Y::Bool(*b),
        ParameterValue::Integer(i) => Y::Number((*i).into()),
        ParameterValue::Double(f) => Y::Number((*f).into()),
        ParameterValue::String(s) => Y::String(s.clone()),
        ParameterValue::ByteArray(b) => {
            Y::Sequence(b.iter().map(|x| Y::Number((*x).into())).collect())
        }
        ParameterValue::BooleanArray(b) => Y::Sequence(b.iter().map(|x| Y::Bool(*x)).collect()),
        ParameterValue::IntegerArray(b) => {
            Y::Sequence(b.iter().map(|x| Y::Number((*x).into())).collect())
        }
        ParameterValue::DoubleArray(b) => {
            Y::Sequence(b.iter().map(|x| Y::Number((*x).into())).collect())
        }
        ParameterValue::StringArray(b) => {
            Y::Sequence(b.iter().map(|x| Y::String(x.clone())).collect())
        }
    }
}

/// `cfg` with the run-time change `name := value`, validated as a whole; refused for a
/// parameter not in [`SETTABLE`].
///
/// # Errors
/// A read-only parameter, a wrong type or a value the validation refuses, naming it.
pub fn with_change(cfg: &NodeConfig, name: &str, value: &ParameterValue) -> Result<NodeConfig> {
    if !SETTABLE.contains(&name) {
        bail!(
            "parameter {name} is read-only while the node runs (settable: {}); give it at start: \
             --ros-args -p {name}:=VALUE, a --params-file, or the TOML config",
            SETTABLE.join(", ")
        );
    }
    let new = apply(
        cfg,
        &[Override {
            name: name.to_string(),
            value: yaml_of(value),
            source: "ros2 param set".into(),
        }],
    )?;
    new.validate()?;
    Ok(new)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::config::tests::SMALL;
    use crate::ros::args::parse_value;

    fn cfg() -> NodeConfig {
        NodeConfig::parse(SMALL).unwrap()
    }

    fn ov(name: &str, v: &str) -> Override {
        Override {
            name: name.into(),
            value: parse_value(v, "test").unwrap(),
            source: "-p".into(),
        }
    }

    #[test]
    fn node_keys_match_as_rcl_matches_them() {
        for (p, n, m) in [
            ("/**", "/cdmp/cdmp", true),
            ("/**", "/cdmp", true),
            ("cdmp", "/cdmp", true),
            ("cdmp", "/cdmp/cdmp", false),
            ("/cdmp/cdmp", "/cdmp/cdmp", true),
            ("/*/cdmp", "/left/cdmp", true),
            ("/*/cdmp", "/cdmp", false),
            ("/**/cdmp", "/a/b/cdmp", true),
            ("/**/cdmp", "/cdmp", true),
            ("/left/*", "/left/cdmp", true),
            ("/left/*", "/right/cdmp", false),
        ] {
            assert_eq!(node_key_matches(p, n), m, "{p} vs {n}");
        }
    }

    #[test]
    fn every_value_is_a_parameter_and_overrides_round_trip() {
        let c = cfg();
        let p = to_parameters(&c);
        let get = |n: &str| p.iter().find(|(k, _)| k == n).map(|(_, v)| v.clone());
        assert_eq!(get("plan.duration_s"), Some(ParameterValue::Double(1.0)));
        assert_eq!(
            get("plan.planner"),
            Some(ParameterValue::String("cdmp".into()))
        );
        assert_eq!(get("plan.n_basis"), Some(ParameterValue::Integer(20)));
        assert_eq!(
            get("plan.goal_policy.kind"),
            Some(ParameterValue::String("reject".into()))
        );
        assert_eq!(
            get("online.react_to_distances"),
            Some(ParameterValue::Boolean(true))
        );
        assert_eq!(
            get("joints.names"),
            Some(ParameterValue::StringArray(vec!["a".into(), "b".into()]))
        );
        assert_eq!(
            get("joints.lower"),
            Some(ParameterValue::DoubleArray(vec![-1.0, 0.0]))
        );
        // integers are taken as doubles where the config holds a double; later wins
        let c2 = apply(
            &c,
            &[
                ov("plan.duration_s", "3"),
                ov("plan.planner", "min_jerk"),
                ov("plan.duration_s", "2.5"),
                ov("joints.upper", "[1, 1.5]"),
                ov("online.react_to_distances", "false"),
            ],
        )
        .unwrap();
        c2.validate().unwrap();
        assert_eq!(c2.plan.duration_s, 2.5);
        assert_eq!(c2.plan.planner, super::super::config::PlannerKind::MinJerk);
        assert_eq!(c2.joints.upper, vec![1.0, 1.5]);
        assert!(!c2.online.react_to_distances);
    }

    #[test]
    fn bad_overrides_name_the_parameter_the_value_and_the_source() {
        let c = cfg();
        for (o, needles) in [
            (ov("plan.bogus", "1"), vec!["plan.bogus", "-p", "no such"]),
            (
                ov("plan.duration_s", "fast"),
                vec!["plan.duration_s", "fast", "float"],
            ),
            (ov("plan.planner", "warp"), vec!["plan.planner", "warp"]),
            (
                ov("plan.n_basis", "2.5"),
                vec!["plan.n_basis", "2.5", "integer"],
            ),
            (
                ov("plan.duration_s.x", "1"),
                vec!["plan.duration_s", "not a table"],
            ),
            (
                ov("kinematics.link_field_factor", "2"),
                vec!["[kinematics]"],
            ),
        ] {
            let e = format!("{:#}", apply(&c, &[o]).unwrap_err());
            for n in needles {
                assert!(e.contains(n), "{n} not in {e}");
            }
        }
        // a value that deserializes but does not validate is refused by with_change
        let e = format!(
            "{:#}",
            with_change(&c, "plan.dt_s", &ParameterValue::Double(-0.1)).unwrap_err()
        );
        assert!(e.contains("plan.dt_s = -0.1"), "{e}");
        let e = format!(
            "{:#}",
            with_change(&c, "online.period_s", &ParameterValue::Double(0.1)).unwrap_err()
        );
        assert!(
            e.contains("read-only") && e.contains("-p online.period_s"),
            "{e}"
        );
        let ok = with_change(&c, "plan.dt_s", &ParameterValue::Double(0.02)).unwrap();
        assert_eq!(ok.plan.dt_s, 0.02);
    }

    #[test]
    fn params_files_in_the_ros2_layout_apply_to_matching_nodes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.yaml");
        std::fs::write(
            &p,
            "/**:\n  ros__parameters:\n    plan:\n      duration_s: 3.0\n\
             /left/cdmp:\n  ros__parameters:\n    plan.dt_s: 0.02\n\
             /right/cdmp:\n  ros__parameters:\n    plan:\n      dt_s: 0.05\n",
        )
        .unwrap();
        let o = load_params_file(&p, "/left/cdmp").unwrap();
        let names: Vec<_> = o.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["plan.duration_s", "plan.dt_s"]);
        let c = apply(&cfg(), &o).unwrap();
        assert_eq!((c.plan.duration_s, c.plan.dt_s), (3.0, 0.02));
        std::fs::write(&p, "cdmp:\n  plan: 1\n").unwrap();
        let e = format!("{:#}", load_params_file(&p, "/cdmp").unwrap_err());
        assert!(e.contains("ros__parameters") && e.contains("p.yaml"), "{e}");
    }
}
