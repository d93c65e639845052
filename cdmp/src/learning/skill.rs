//! The skill: the learned primitive (its goal = the learned goal), the learning history and
//! where the run stands. Plain data with a JSON form that round-trips; where it is stored is the
//! caller's (a [`super::Checkpoint`]).

use serde::{Deserialize, Serialize};

use crate::{CdmpError, Primitive, Result};

/// What one executed rollout gave (the summary and the plots are made from these).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutRecord {
    /// Exploratory (true) or the noise-free evaluation of an update (false).
    pub exploratory: bool,
    /// Total cost (Eq. 40-41).
    pub cost: f64,
    /// Ball in the cup.
    pub success: bool,
    /// Samples of the sent trajectory outside the task's limits (checked before sending: a CDMP
    /// rollout with any is not sent; the plain-DMP control sends them and counts them).
    pub sent_limit_violations: usize,
    /// Physics steps where the bridge measured a position outside its CDMP limits (the robot
    /// config's, not the task's narrower torso pitch bound).
    pub bridge_limit_violations: u32,
    /// Largest excess of the sent trajectory beyond the task's limits [rad] (0 inside).
    #[serde(default)]
    pub sent_max_excess_rad: f64,
    /// Measured samples (the bridge's reply) with a joint outside the task's limits.
    #[serde(default)]
    pub measured_limit_violations: usize,
    /// Largest excess of a measured position beyond the task's limits [rad] (0 inside).
    #[serde(default)]
    pub measured_max_excess_rad: f64,
    /// The sent trajectory's positions, row-major `[sample][joint]` [rad] (Fig. 5 draws the
    /// exploratory ones; empty in files of older versions).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub positions: Vec<f64>,
    /// Final end-effector position [m].
    pub x_final: [f64; 3],
    /// Final ball position [m].
    pub ball_final: [f64; 3],
    /// Simulator wall time [s].
    pub wall_time: f64,
}

/// Format tag of the skill file.
pub const FORMAT: &str = "cdmp.skill";

/// Everything a learning run saves.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Skill {
    /// [`FORMAT`].
    pub format: String,
    /// Version of the layout (1).
    pub version: u32,
    /// Task name (e.g. `ball_drop`).
    pub task: String,
    /// Seed of the run.
    pub seed: u64,
    /// Updates done so far.
    pub updates_done: usize,
    /// Updates requested.
    pub updates_total: usize,
    /// Rollouts per update.
    pub rollouts_per_update: usize,
    /// Active joints, in the primitive's order.
    pub joint_names: Vec<String>,
    /// Start posture [rad].
    pub start: Vec<f64>,
    /// The learned goal [rad] (joint space, inside the limits).
    pub goal: Vec<f64>,
    /// The learned primitive (shape weights, limits, goal = learned goal).
    pub primitive: Primitive,
    /// Total cost of every exploratory rollout, in order.
    pub rollout_costs: Vec<f64>,
    /// Outcome of every exploratory rollout.
    pub rollout_success: Vec<bool>,
    /// Noise-free cost after each update.
    pub eval_costs: Vec<f64>,
    /// Outcome of the noise-free rollout after each update.
    pub eval_success: Vec<bool>,
    /// 1-based index of the first successful exploratory rollout (`None`: none yet).
    pub first_success_rollout: Option<usize>,
    /// Shape and goal noise std of the next update.
    pub next_noise_std: [f64; 2],
    /// The initial policy executed once before learning (noise-free; `None` when resumed from
    /// an older file).
    #[serde(default)]
    pub initial_eval: Option<RolloutRecord>,
    /// Every executed rollout (costs, outcomes, limit violations).
    pub records: Vec<RolloutRecord>,
    /// The learned (noise-free) trajectory's positions, row-major `[sample][joint]` [rad].
    pub learned_positions: Vec<f64>,
    /// Its velocities [rad/s], same layout.
    #[serde(default)]
    pub learned_velocities: Vec<f64>,
    /// Its accelerations [rad/s^2], same layout.
    #[serde(default)]
    pub learned_accelerations: Vec<f64>,
    /// The initial policy's trajectory, same layout.
    pub initial_positions: Vec<f64>,
    /// Sample period of both [s].
    pub learned_dt: f64,
    /// Wall time of the run so far [s].
    pub wall_time_s: f64,
}

impl Skill {
    /// Parses and checks a skill's JSON; `source_name` names it in errors.
    ///
    /// # Errors
    /// [`CdmpError::InvalidModel`]: bad JSON, another format, inconsistent lengths (named).
    pub fn from_json(text: &str, source_name: &str) -> Result<Self> {
        let bad = |reason: String| CdmpError::InvalidModel {
            source_name: source_name.to_string(),
            reason,
        };
        let s: Skill =
            serde_json::from_str(text).map_err(|e| bad(format!("not a valid skill: {e}")))?;
        if s.format != FORMAT {
            return Err(bad(format!("format = '{}', expected '{FORMAT}'", s.format)));
        }
        let n = s.primitive.n_dofs();
        for (field, len) in [
            ("joint_names", s.joint_names.len()),
            ("start", s.start.len()),
            ("goal", s.goal.len()),
        ] {
            if len != n {
                return Err(bad(format!(
                    "{field} has length {len}, the primitive has {n} DoFs"
                )));
            }
        }
        // the last update's evaluation may be pending (it runs in the next update's batch)
        let evals_ok =
            s.eval_costs.len() == s.updates_done || s.eval_costs.len() + 1 == s.updates_done;
        if s.rollout_costs.len() != s.rollout_success.len()
            || !evals_ok
            || s.eval_success.len() != s.eval_costs.len()
        {
            return Err(bad(format!(
                "histories disagree ({} rollout costs, {} outcomes, {} eval costs and {} eval \
                 outcomes for {} updates)",
                s.rollout_costs.len(),
                s.rollout_success.len(),
                s.eval_costs.len(),
                s.eval_success.len(),
                s.updates_done
            )));
        }
        Ok(s)
    }

    /// The skill as JSON (read back by [`Self::from_json`]).
    ///
    /// # Errors
    /// [`CdmpError::InvalidModel`] when a value cannot be written (serde).
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(self).map_err(|e| CdmpError::InvalidModel {
            source_name: "skill".into(),
            reason: e.to_string(),
        })
    }
}
