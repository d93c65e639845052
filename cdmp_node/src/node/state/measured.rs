//! The measurements: `/joint_states` (the start of every plan, kept by stamp to match link
//! distances) and `/cdmp/link_distances` (the link coupling of the online mode, switched on while
//! they are fresh).

use std::time::{Duration, Instant};

use cdmp::planning::LinkCouplingSource;

use super::{stamp_ns, DistanceSample, Level, NodeState, Output, Status, STATE_HISTORY};
use crate::node::config::Mode;
use crate::node::validate::{self, Rejected};
use crate::ros::msgs::{JointState, LinkDistanceArray};

impl NodeState {
    /// `/joint_states`. Returns a status only for a refused message, at most once a second
    /// per distinct reason (the topic runs at 100 Hz).
    pub fn on_joint_state(&mut self, msg: &JointState, now: Instant) -> Vec<Output> {
        match validate::measured_state(msg, self.names()) {
            Ok(q) => {
                let key = stamp_ns(&msg.header.stamp);
                if key != 0 {
                    if self.state_history.len() == STATE_HISTORY {
                        self.state_history.pop_front();
                    }
                    self.state_history.push_back((key, q.clone()));
                }
                // when it was measured: its stamp on the node's clock (its arrival for a zero
                // stamp or one more than 1 s from its arrival: another machine's clock)
                let at = (key != 0)
                    .then(|| self.instant_of_stamp(key))
                    .flatten()
                    .filter(|t| {
                        let d = if *t > now { *t - now } else { now - *t };
                        d < Duration::from_secs(1)
                    })
                    .unwrap_or(now);
                self.observe_delay(at, now);
                self.state = Some((q, now));
                self.state_measured_at = Some(at);
                self.last_state_error = None;
                Vec::new()
            }
            Err(r) => {
                let repeat = matches!(&self.last_state_error,
                    Some((m, t)) if *m == r.reason && now.duration_since(*t) < Duration::from_secs(1));
                if repeat {
                    return Vec::new();
                }
                self.last_state_error = Some((r.reason.clone(), now));
                vec![Output::Status(Status::rejected(
                    self.topics.joint_states,
                    &r,
                    Some(&msg.header.stamp),
                ))]
            }
        }
    }

    /// The measured state if fresh enough, else why not.
    pub(super) fn fresh_state(&self, now: Instant) -> Result<Vec<f64>, Rejected> {
        let Some((q, t)) = &self.state else {
            return Err(Rejected {
                field: "/joint_states".into(),
                value: "none".into(),
                reason: format!(
                    "no valid {} received yet: the start state is unknown",
                    self.topics.joint_states
                ),
            });
        };
        let age = now.duration_since(*t).as_secs_f64();
        let max = self.cfg.inputs.joint_state_timeout_s;
        if max > 0.0 && age > max {
            return Err(Rejected {
                field: "/joint_states".into(),
                value: format!("{age:.3} s old"),
                reason: format!(
                    "the last {} is {age:.3} s old, more than inputs.joint_state_timeout_s = {max}",
                    self.topics.joint_states
                ),
            });
        }
        Ok(q.clone())
    }

    /// `/cdmp/link_distances`. Statuses only on refusal and when the coupling switches.
    pub fn on_link_distances(&mut self, msg: &LinkDistanceArray, now: Instant) -> Vec<Output> {
        match validate::link_distances(msg, self.cfg.inputs.max_coordinate_m) {
            Ok(d) => {
                let key = stamp_ns(&msg.header.stamp);
                let joint_positions = (key != 0)
                    .then(|| {
                        self.state_history
                            .iter()
                            .rev()
                            .find(|(k, _)| *k == key)
                            .map(|(_, q)| q.clone())
                    })
                    .flatten();
                self.distances = Some(DistanceSample {
                    distances: d,
                    received: now,
                    joint_positions,
                });
                let mut out = self.update_coupling(now);
                if self.cfg.online.react_to_distances && self.online.is_some() {
                    // the loop runs at the measurement rate: react to the sample at once
                    out.extend(self.step_online(now));
                }
                out
            }
            Err(r) => vec![Output::Status(Status::rejected(
                self.topics.link_distances,
                &r,
                Some(&msg.header.stamp),
            ))],
        }
    }

    /// Switches the link coupling on (fresh distances) or off (missing or stale), saying so.
    pub fn update_coupling(&mut self, now: Instant) -> Vec<Output> {
        let max = self.cfg.inputs.link_distance_timeout_s;
        let fresh = self
            .distances
            .as_ref()
            .is_some_and(|d| now.duration_since(d.received).as_secs_f64() <= max);
        if fresh == self.coupling_on {
            return Vec::new();
        }
        self.coupling_on = fresh;
        if !fresh && self.cfg.node.mode == Mode::Online {
            self.stale_events += 1;
            if let Some(m) = &mut self.online {
                m.stale_events += 1;
            }
        }
        if self.cfg.node.mode == Mode::Plan {
            // plan mode couples to /cdmp/obstacles, not to measured distances: nothing to say
            return Vec::new();
        }
        let what = if fresh {
            match (self.cfg.node.mode, self.has_link_coupling) {
                (Mode::Online, true) => "link distances fresh: link coupling on".to_string(),
                (Mode::Online, false) => {
                    "link distances fresh, but no [kinematics] in the config: no link coupling"
                        .to_string()
                }
                (Mode::Plan, _) => unreachable!("returned above"),
            }
        } else {
            format!(
                "link distances missing or older than inputs.link_distance_timeout_s = {max} s: link coupling off"
            )
        };
        let level = if fresh { Level::Ok } else { Level::Warn };
        vec![Output::Status(
            Status::accepted(self.topics.link_distances, level, what, None)
                .with("coupling", if fresh { "on" } else { "off" }),
        )]
    }

    /// Sets the source of the online link coupling (the kinematic model).
    pub fn set_link_coupling(&mut self, links: Box<dyn LinkCouplingSource + Send>) {
        self.links = links;
        self.has_link_coupling = true;
    }

    /// Takes a run-time change of `kinematics.link_field_factor` (the caller passes the link
    /// coupling source built with it).
    pub fn set_link_field_factor(
        &mut self,
        factor: f64,
        links: Box<dyn LinkCouplingSource + Send>,
    ) {
        if let Some(k) = &mut self.cfg.kinematics {
            k.link_field_factor = factor;
        }
        self.set_link_coupling(links);
    }

    /// Whether the link coupling is on (fresh link distances).
    #[cfg(test)]
    pub fn coupling_on(&self) -> bool {
        self.coupling_on
    }
}
