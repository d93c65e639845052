//! The standard ROS 2 command line (`rcl`'s): everything between `--ros-args` and `--` (or the
//! end; several `--ros-args` sections may follow each other) is ROS arguments:
//!
//! | argument | meaning |
//! |---|---|
//! | `-r [node:]from:=to`, `--remap` | remap a topic or service name |
//! | `-r __ns:=/ns` | the node's namespace |
//! | `-r __node:=name` (`__name`) | the node's name |
//! | `-p name:=value`, `--param` | a parameter; `value` is YAML (`2.5`, `true`, `"cdmp"`, `[1, 2]`) |
//! | `--params-file file.yaml` | parameters in the ROS 2 YAML layout (`node: ros__parameters: ...`) |
//! | `--log-level level` | `debug`, `info`, `warn`, `error`, `fatal` (or `name:=level`) |
//!
//! Other `rcl` arguments (enclaves, `--disable-rosout-logs`, ...) are refused by name.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use super::names::{check_base_name, check_name, check_namespace, Remap};

/// A parameter from the command line or a parameters file, as a YAML value.
pub type ParamValue = serde_yaml::Value;

/// The parsed ROS arguments.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-r from:=to` rules in command-line order (first match wins).
    pub remaps: Vec<Remap>,
    /// `-r __ns:=...`.
    pub namespace: Option<String>,
    /// `-r __node:=...`.
    pub node_name: Option<String>,
    /// `--params-file` files in order.
    pub params_files: Vec<PathBuf>,
    /// `-p name:=value` in order (applied after the files: the last value wins).
    pub params: Vec<(String, ParamValue)>,
    /// `--log-level`.
    pub log_level: Option<String>,
}

/// Splits `argv` (without the program name) into the application's arguments and the ROS
/// arguments (the contents of every `--ros-args ... [--]` section).
pub fn split(argv: impl IntoIterator<Item = String>) -> (Vec<String>, Vec<String>) {
    let (mut app, mut ros) = (Vec::new(), Vec::new());
    let mut in_ros = false;
    for a in argv {
        if a == "--ros-args" {
            in_ros = true;
        } else if in_ros && a == "--" {
            in_ros = false;
        } else if in_ros {
            ros.push(a);
        } else {
            app.push(a);
        }
    }
    (app, ros)
}

/// Parses a `-p` value as YAML (as `rcl` does): `2` is an integer, `2.0` a double, `true` a
/// bool, `[1.0, 2.0]` an array, anything else a string.
pub fn parse_value(text: &str, what: &str) -> Result<ParamValue> {
    serde_yaml::from_str::<ParamValue>(text)
        .with_context(|| format!("{what}: '{text}' is not a YAML value"))
}

impl RosArgs {
    /// Parses the ROS arguments (the second half of [`split`]).
    ///
    /// # Errors
    /// A bad or unknown argument, named with its value.
    pub fn parse(args: &[String]) -> Result<Self> {
        let mut out = Self::default();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut value = |flag: &str| {
                it.next()
                    .cloned()
                    .with_context(|| format!("--ros-args {flag} needs a value"))
            };
            match a.as_str() {
                "-r" | "--remap" => {
                    let rule = value(a)?;
                    out.remap(&rule)?;
                }
                "-p" | "--param" => {
                    let p = value(a)?;
                    let Some((name, v)) = p.split_once(":=") else {
                        bail!("--ros-args -p '{p}': a parameter is name:=value");
                    };
                    check_param_name(name).with_context(|| format!("--ros-args -p '{p}'"))?;
                    out.params.push((
                        name.to_string(),
                        parse_value(v, &format!("--ros-args -p {name}"))?,
                    ));
                }
                "--params-file" => out.params_files.push(PathBuf::from(value(a)?)),
                "--log-level" => {
                    let l = value(a)?;
                    let level = l.rsplit_once(":=").map_or(l.as_str(), |(_, v)| v);
                    let level = level.to_ascii_lowercase();
                    if !["debug", "info", "warn", "error", "fatal"].contains(&level.as_str()) {
                        bail!(
                            "--ros-args --log-level '{l}': one of debug, info, warn, error, fatal"
                        );
                    }
                    out.log_level = Some(level);
                }
                other => bail!(
                    "--ros-args: '{other}' is not supported (supported: -r/--remap, -p/--param, \
                     --params-file, --log-level)"
                ),
            }
        }
        Ok(out)
    }

    fn remap(&mut self, rule: &str) -> Result<()> {
        let Some((lhs, to)) = rule.split_once(":=") else {
            bail!("--ros-args -r '{rule}': a remap rule is from:=to");
        };
        let key = lhs.rsplit_once(':').map_or(lhs, |(_, k)| k);
        match key {
            "__ns" => {
                check_namespace(to).map_err(|e| anyhow::anyhow!("--ros-args -r '{rule}': {e}"))?;
                self.namespace = Some(to.to_string());
            }
            "__node" | "__name" => {
                check_base_name(to)
                    .map_err(|e| anyhow::anyhow!("--ros-args -r '{rule}': node {e}"))?;
                self.node_name = Some(to.to_string());
            }
            k if k.starts_with("__") => {
                bail!("--ros-args -r '{rule}': '{k}' is not supported (only __ns and __node)")
            }
            _ => self.remaps.push(Remap::parse(rule, "--ros-args -r")?),
        }
        Ok(())
    }
}

/// A parameter name: dot-separated tokens (`plan.duration_s`).
pub fn check_param_name(name: &str) -> Result<()> {
    if name.is_empty() {
        bail!("the parameter name is empty");
    }
    for t in name.split('.') {
        check_name(t).map_err(|e| anyhow::anyhow!("parameter '{name}': {e}"))?;
        if t.contains('/') || t.starts_with('~') {
            bail!("parameter '{name}': tokens are separated by '.'");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &[&str]) -> Vec<String> {
        s.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn sections_are_split_from_the_application_arguments() {
        let (app, ros) = split(v(&[
            "node",
            "--config",
            "c.toml",
            "--ros-args",
            "-r",
            "__ns:=/left",
            "--",
            "--skill",
            "s.json",
            "--ros-args",
            "-p",
            "plan.dt_s:=0.02",
        ]));
        assert_eq!(app, v(&["node", "--config", "c.toml", "--skill", "s.json"]));
        assert_eq!(ros, v(&["-r", "__ns:=/left", "-p", "plan.dt_s:=0.02"]));
    }

    #[test]
    fn every_supported_argument_parses() {
        let a = RosArgs::parse(&v(&[
            "-r",
            "__ns:=/left",
            "--remap",
            "cdmp:__node:=planner",
            "-r",
            "trajectory:=/joint_trajectory_controller/joint_trajectory",
            "-p",
            "plan.duration_s:=2.5",
            "--param",
            "plan.planner:=cdmp_cached",
            "-p",
            "plan.n_basis:=30",
            "-p",
            "inputs.frames:=[world, base]",
            "--params-file",
            "p.yaml",
            "--log-level",
            "DEBUG",
        ]))
        .unwrap();
        assert_eq!(a.namespace.as_deref(), Some("/left"));
        assert_eq!(a.node_name.as_deref(), Some("planner"));
        assert_eq!(a.remaps.len(), 1);
        assert_eq!(
            a.remaps[0].to,
            "/joint_trajectory_controller/joint_trajectory"
        );
        assert_eq!(a.params[0].1.as_f64(), Some(2.5));
        assert_eq!(a.params[1].1.as_str(), Some("cdmp_cached"));
        assert_eq!(a.params[2].1.as_i64(), Some(30));
        assert_eq!(a.params[3].1.as_sequence().map(|s| s.len()), Some(2));
        assert_eq!(a.params_files, vec![PathBuf::from("p.yaml")]);
        assert_eq!(a.log_level.as_deref(), Some("debug"));
    }

    #[test]
    fn bad_arguments_are_refused_by_name() {
        for (args, needle) in [
            (v(&["-r"]), "-r needs a value"),
            (v(&["-r", "a=b"]), "a=b"),
            (v(&["-r", "__ns:=left"]), "left"),
            (v(&["-r", "__node:=a/b"]), "a/b"),
            (v(&["-r", "__enclave:=/x"]), "__enclave"),
            (v(&["-p", "plan.dt_s"]), "plan.dt_s"),
            (v(&["-p", "plan..dt:=1"]), "plan..dt"),
            (v(&["-p", "a:=[1, 2"]), "[1, 2"),
            (v(&["--log-level", "loud"]), "loud"),
            (v(&["--enclave", "/x"]), "--enclave"),
        ] {
            let e = format!("{:#}", RosArgs::parse(&args).unwrap_err());
            assert!(e.contains(needle), "{args:?}: {e}");
        }
    }
}
