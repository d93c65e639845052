//! ROS 2 names as `rcl` resolves them: expansion of relative (`goal`) and private (`~/goal`)
//! names against the node's namespace and name, then the first matching remap rule
//! (<https://design.ros2.org/articles/topic_and_service_names.html>,
//! <https://design.ros2.org/articles/static_remapping.html>).
//!
//! ```text
//! node /left/cdmp, name "trajectory"   -> /left/trajectory
//!                  name "~/status"     -> /left/cdmp/status
//!                  rule trajectory:=/joint_trajectory_controller/joint_trajectory
//!                  name "trajectory"   -> /joint_trajectory_controller/joint_trajectory
//! ```

use anyhow::{bail, Result};

/// A remap rule `[node:]from:=to` (names only; `__ns` and `__node` are taken out by the parser).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Applies only to the node of this name (`None`: to every node).
    pub node: Option<String>,
    /// The name to replace (as written: relative names are expanded against the node).
    pub from: String,
    /// The replacement (as written).
    pub to: String,
}

impl Remap {
    /// Parses `[node:]from:=to`; `what` names the source in errors (e.g. `-r`).
    pub fn parse(rule: &str, what: &str) -> Result<Self> {
        let Some((lhs, to)) = rule.split_once(":=") else {
            bail!("{what} '{rule}': a remap rule is from:=to");
        };
        let (node, from) = match lhs.split_once(':') {
            Some((n, f)) => (Some(n.to_string()), f),
            None => (None, lhs),
        };
        if let Some(n) = &node {
            check_base_name(n).map_err(|e| anyhow::anyhow!("{what} '{rule}': node {e}"))?;
        }
        check_name(from).map_err(|e| anyhow::anyhow!("{what} '{rule}': {e}"))?;
        check_name(to).map_err(|e| anyhow::anyhow!("{what} '{rule}': {e}"))?;
        Ok(Self {
            node,
            from: from.to_string(),
            to: to.to_string(),
        })
    }
}

/// One token: `[A-Za-z_][A-Za-z0-9_]*`.
fn check_token(t: &str) -> std::result::Result<(), String> {
    let mut chars = t.chars();
    match chars.next() {
        None => return Err("has an empty token".into()),
        Some(c) if c.is_ascii_alphabetic() || c == '_' => {}
        Some(c) => return Err(format!("has a token '{t}' starting with '{c}'")),
    }
    if let Some(c) = chars.find(|c| !(c.is_ascii_alphanumeric() || *c == '_')) {
        return Err(format!(
            "has the character '{c}' (allowed: A-Z a-z 0-9 _ /)"
        ));
    }
    Ok(())
}

/// A node name: one token.
pub fn check_base_name(name: &str) -> std::result::Result<(), String> {
    check_token(name).map_err(|e| format!("name '{name}' {e}"))
}

/// A namespace: `/` or `/token(/token)*`.
pub fn check_namespace(ns: &str) -> std::result::Result<(), String> {
    if ns == "/" {
        return Ok(());
    }
    let Some(rest) = ns.strip_prefix('/') else {
        return Err(format!("namespace '{ns}' must start with '/'"));
    };
    for t in rest.split('/') {
        check_token(t).map_err(|e| format!("namespace '{ns}' {e}"))?;
    }
    Ok(())
}

/// A topic or service name as written: absolute, relative or private (`~`, `~/x`).
pub fn check_name(name: &str) -> std::result::Result<(), String> {
    let body = if name == "~" {
        return Ok(());
    } else if let Some(r) = name.strip_prefix("~/") {
        r
    } else if let Some(r) = name.strip_prefix('/') {
        r
    } else {
        name
    };
    if body.is_empty() {
        return Err(format!("name '{name}' is empty"));
    }
    for t in body.split('/') {
        check_token(t).map_err(|e| format!("name '{name}' {e}"))?;
    }
    Ok(())
}

/// The names of one node: its namespace, its name and the remap rules that apply to it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Names {
    namespace: String,
    node: String,
    remaps: Vec<Remap>,
}

impl Names {
    /// The names of node `node` in `namespace` with `remaps` (first match wins; rules for
    /// another node are ignored).
    ///
    /// # Errors
    /// A bad namespace or node name, named with its value.
    pub fn new(namespace: &str, node: &str, remaps: Vec<Remap>) -> Result<Self> {
        check_namespace(namespace).map_err(anyhow::Error::msg)?;
        check_base_name(node).map_err(|e| anyhow::anyhow!("node {e}"))?;
        let remaps = remaps
            .into_iter()
            .filter(|r| r.node.as_deref().is_none_or(|n| n == node))
            .collect();
        Ok(Self {
            namespace: namespace.to_string(),
            node: node.to_string(),
            remaps,
        })
    }

    /// The fully qualified node name, e.g. `/cdmp/cdmp`.
    pub fn fully_qualified(&self) -> String {
        self.join(&self.namespace, &self.node)
    }

    fn join(&self, ns: &str, rest: &str) -> String {
        if ns == "/" {
            format!("/{rest}")
        } else {
            format!("{ns}/{rest}")
        }
    }

    /// `name` expanded to an absolute name, without remapping.
    ///
    /// # Errors
    /// An invalid name, with its value.
    pub fn expand(&self, name: &str) -> Result<String> {
        check_name(name).map_err(anyhow::Error::msg)?;
        Ok(if name == "~" {
            self.fully_qualified()
        } else if let Some(r) = name.strip_prefix("~/") {
            format!("{}/{r}", self.fully_qualified())
        } else if name.starts_with('/') {
            name.to_string()
        } else {
            self.join(&self.namespace, name)
        })
    }

    /// `name` expanded, then replaced by the first remap rule whose expanded `from` equals it.
    ///
    /// # Errors
    /// An invalid name, with its value.
    pub fn resolve(&self, name: &str) -> Result<String> {
        let full = self.expand(name)?;
        for r in &self.remaps {
            if self.expand(&r.from)? == full {
                return self.expand(&r.to);
            }
        }
        Ok(full)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(ns: &str, rules: &[&str]) -> Names {
        let r = rules
            .iter()
            .map(|s| Remap::parse(s, "-r").unwrap())
            .collect();
        Names::new(ns, "cdmp", r).unwrap()
    }

    #[test]
    fn relative_private_and_absolute_names_expand_as_rcl_does() {
        let n = names("/left", &[]);
        assert_eq!(n.resolve("goal").unwrap(), "/left/goal");
        assert_eq!(n.resolve("a/b").unwrap(), "/left/a/b");
        assert_eq!(n.resolve("~/status").unwrap(), "/left/cdmp/status");
        assert_eq!(n.resolve("~").unwrap(), "/left/cdmp");
        assert_eq!(n.resolve("/joint_states").unwrap(), "/joint_states");
        let root = names("/", &[]);
        assert_eq!(root.resolve("goal").unwrap(), "/goal");
        assert_eq!(root.resolve("~/x").unwrap(), "/cdmp/x");
        assert_eq!(root.fully_qualified(), "/cdmp");
    }

    #[test]
    fn the_first_matching_rule_wins_and_rules_match_expanded_names() {
        let n = names(
            "/left",
            &[
                "trajectory:=/joint_trajectory_controller/joint_trajectory",
                "/left/trajectory:=/never",
                "joint_states:=/joint_states",
                "other:goal:=/not_for_us",
                "cdmp:goal_point:=~/point",
            ],
        );
        assert_eq!(
            n.resolve("trajectory").unwrap(),
            "/joint_trajectory_controller/joint_trajectory"
        );
        assert_eq!(n.resolve("joint_states").unwrap(), "/joint_states");
        assert_eq!(n.resolve("goal").unwrap(), "/left/goal");
        assert_eq!(n.resolve("goal_point").unwrap(), "/left/cdmp/point");
        // an absolute `from` matches the expanded name too
        let m = names("/left", &["/left/status:=/diag"]);
        assert_eq!(m.resolve("status").unwrap(), "/diag");
    }

    #[test]
    fn bad_names_and_rules_are_refused_with_the_value() {
        for bad in ["", "/", "a//b", "a/", "1abc", "a-b", "~x", "a b"] {
            let e = names("/", &[]).resolve(bad).unwrap_err().to_string();
            assert!(e.contains(&format!("'{bad}'")), "{bad}: {e}");
        }
        for bad in ["a=b", "a:=", ":=b", "a:=b c", "1n:a:=b"] {
            assert!(Remap::parse(bad, "-r").is_err(), "{bad}");
        }
        for ns in ["cdmp", "/a/", "/a//b", "/1a"] {
            let e = Names::new(ns, "n", vec![]).unwrap_err().to_string();
            assert!(e.contains(ns), "{ns}: {e}");
        }
        assert!(Names::new("/", "a/b", vec![]).is_err());
    }
}
