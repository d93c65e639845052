//! The paper's tasks as pure functions: inputs in, data out (the CLI plots and writes).

pub mod ball_drop;
pub mod reach;
pub mod toy;
