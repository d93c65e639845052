//! The node's topic and service names ([`Topics`]), as written and as resolved.

/// The node's topic and service names: relative to its namespace as written here
/// ([`Topics::RELATIVE`]), resolved against the namespace and the remap rules
/// ([`Topics::resolve`]). The default is the shipped config's (namespace `/cdmp`,
/// `joint_states:=/joint_states`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topics {
    /// Joint goals in.
    pub goal: &'static str,
    /// Cartesian goals in.
    pub goal_point: &'static str,
    /// Obstacles in.
    pub obstacles: &'static str,
    /// Limits in.
    pub limits: &'static str,
    /// Measured state in.
    pub joint_states: &'static str,
    /// Link distances in.
    pub link_distances: &'static str,
    /// Trajectories out.
    pub trajectory: &'static str,
    /// Status out.
    pub status: &'static str,
    /// The learning service.
    pub learn: &'static str,
    /// Learning progress out.
    pub learning_progress: &'static str,
    /// The learned trajectory out (latched).
    pub learned_trajectory: &'static str,
    /// Cancel in: the running motion ramps down to rest.
    pub cancel: &'static str,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            goal: "/cdmp/goal",
            goal_point: "/cdmp/goal_point",
            obstacles: "/cdmp/obstacles",
            limits: "/cdmp/limits",
            joint_states: "/joint_states",
            link_distances: "/cdmp/link_distances",
            trajectory: "/cdmp/trajectory",
            status: "/cdmp/status",
            learn: "/cdmp/learn",
            learning_progress: "/cdmp/learning_progress",
            learned_trajectory: "/cdmp/learned_trajectory",
            cancel: "/cdmp/cancel",
        }
    }
}

impl Topics {
    /// The names as the node writes them (relative to its namespace), in field order.
    pub const RELATIVE: [&'static str; 12] = [
        "goal",
        "goal_point",
        "obstacles",
        "limits",
        "joint_states",
        "link_distances",
        "trajectory",
        "status",
        "learn",
        "learning_progress",
        "learned_trajectory",
        "cancel",
    ];

    /// Every name resolved by `names` (the strings live as long as the process: a node
    /// resolves its names once).
    pub fn resolve(names: &crate::ros::names::Names) -> anyhow::Result<Self> {
        let mut r = Vec::with_capacity(Self::RELATIVE.len());
        for n in Self::RELATIVE {
            let full = names.resolve(n)?;
            r.push(&*Box::leak(full.into_boxed_str()));
        }
        Ok(Self {
            goal: r[0],
            goal_point: r[1],
            obstacles: r[2],
            limits: r[3],
            joint_states: r[4],
            link_distances: r[5],
            trajectory: r[6],
            status: r[7],
            learn: r[8],
            learning_progress: r[9],
            learned_trajectory: r[10],
            cancel: r[11],
        })
    }
}
