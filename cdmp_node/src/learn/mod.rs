//! The learning job behind `cdmp learn` and `/cdmp/learn`: PI² (shape and goal, exogenous space)
//! on the ball-drop task, with the K rollouts of every update executed concurrently on N sim
//! bridges (`<ns>/sim/execute_rollout`).
//!
//! * [`LearnConfig`]: `config/learn.toml` (paths, bridges, timeouts, the task's settings).
//! * [`learn`]: the loop, generic over the transport: one PI² update, then the skill file written
//!   atomically, then a progress report; stops between updates when asked.
//! * [`RosBridges`]: a DDS participant, a node and one service client per bridge namespace, with
//!   the spinner on a tokio runtime.
//!
//! Files: the config in `config.rs`, the loop in `session.rs`, the DDS side in `bridges.rs`, the
//! transport and the evaluator over it in `transport.rs` and `evaluator.rs`, the skill file in
//! `skill.rs`, the skill library's side (a learned skill stored there, a library skill as the
//! initial policy) in `library.rs`, the node's `/cdmp/learn` service in `service.rs` and its action form `~/learn_pi2` in
//! `action.rs`; the CLI's `cdmp learn` is
//! `crate::cli::learn`.

pub mod action;
mod bridges;
mod config;
pub mod evaluator;
pub mod library;
pub mod service;
mod session;
pub mod skill;
pub mod transport;

pub use bridges::RosBridges;
pub use config::{build_task, parse_task, LearnConfig};
pub use session::{learn, learn_tracked, Timed};
pub use skill::skill_path;

#[cfg(test)]
pub(crate) mod tests;
