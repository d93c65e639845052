//! The command-line tools: the paper's experiments on the model (`toy`, `reach-model`), the
//! rollout benchmark, and the plots they draw.

pub mod bench;
pub mod plot;
pub mod reach_model;
pub mod toy;
