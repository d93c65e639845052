//! Run-time parameter changes (`ros2 param set`): the parameter services' validator checks a
//! change against the config as it stands, the main loop applies accepted configs to the state.

use cdmp::planning::ArmModel;
use log::warn;
use ros2_client::NodeOptions;

use super::config::NodeConfig;
use super::params;
use super::state::{NodeState, Output, Status};

/// Run-time parameter changes: checked by the parameter services' validator against the
/// config as it stands, and applied by the main loop.
pub(super) struct ParamChanges {
    pub(super) rx: tokio::sync::mpsc::UnboundedReceiver<NodeConfig>,
    arm: Option<ArmModel>,
}

impl ParamChanges {
    /// The ROS parameters of `cfg` and the options serving them: every value declared, the
    /// validator refusing read-only names and invalid values, the set action passing accepted
    /// configs to the main loop.
    pub(super) fn serve(cfg: &NodeConfig, arm: Option<ArmModel>) -> (NodeOptions, Self) {
        use ros2_client::ParameterValue;
        let current = std::sync::Arc::new(std::sync::Mutex::new(cfg.clone()));
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        // unchanged values pass (the store checks every declared value at start)
        let unchanged = |c: &NodeConfig, name: &str, value: &ParameterValue| {
            params::to_parameters(c)
                .iter()
                .any(|(n, v)| n == name && v == value)
        };
        let mut opts = NodeOptions::new().enable_rosout(true);
        for (name, value) in params::to_parameters(cfg) {
            opts = opts.declare_parameter(&name, value);
        }
        let (c1, c2) = (current.clone(), current);
        let opts = opts
            .parameter_validator(Box::new(move |name, value| {
                let c = c1
                    .lock()
                    .map_err(|_| "node config lock poisoned".to_string())?;
                if unchanged(&c, name, value) {
                    return Ok(());
                }
                params::with_change(&c, name, value)
                    .map(|_| ())
                    .map_err(|e| format!("{e:#}"))
            }))
            .parameter_set_action(Box::new(move |name, value| {
                let mut c = c2
                    .lock()
                    .map_err(|_| "node config lock poisoned".to_string())?;
                if unchanged(&c, name, value) {
                    return Ok(());
                }
                let new = params::with_change(&c, name, value).map_err(|e| format!("{e:#}"))?;
                *c = new.clone();
                tx.send(new).map_err(|_| "the node is stopping".to_string())
            }));
        (opts, Self { rx, arm })
    }

    /// Applies an accepted config to the node; says what changed on the status topic.
    pub(super) fn apply(&mut self, state: &mut NodeState, new: NodeConfig) -> Vec<Output> {
        let old = state.config().clone();
        let mut changed = Vec::new();
        let (op, np) = (params::to_parameters(&old), params::to_parameters(&new));
        for ((n, a), (_, b)) in op.iter().zip(&np) {
            if a != b {
                changed.push(format!("{n} = {}", param_text(b)));
            }
        }
        let factor = |c: &NodeConfig| c.kinematics.as_ref().map(|k| k.link_field_factor);
        if let (Some(f), Some(arm)) = (factor(&new), &self.arm) {
            if factor(&old) != Some(f) {
                match arm.clone().with_field_factor(f) {
                    Ok(a) => state.set_link_field_factor(f, Box::new(a)),
                    Err(e) => warn!("kinematics.link_field_factor: {e}"),
                }
            }
        }
        let planner = new.plan.planner.build(new.plan.n_basis);
        state.set_plan(new.plan.clone(), planner);
        vec![Output::Status(Status::parameters(format!(
            "parameters set: {} (from the next goal)",
            changed.join(", ")
        )))]
    }
}

fn param_text(v: &ros2_client::ParameterValue) -> String {
    use ros2_client::ParameterValue as P;
    match v {
        P::Double(x) => x.to_string(),
        P::Integer(x) => x.to_string(),
        P::Boolean(x) => x.to_string(),
        P::String(x) => x.clone(),
        other => format!("{other:?}"),
    }
}
