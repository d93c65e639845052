//! The command-line tools: the paper's experiments on the model (`toy`, `reach-model`), the
//! rollout benchmark, the plots they draw, and `learn` (PI² over sim bridges).

pub mod bench;
pub mod learn;
pub mod plot;
pub mod reach_model;
pub mod toy;
