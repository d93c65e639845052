//! # cdmp — Constrained Dynamic Movement Primitives
//!
//! The core library of cdmp: discrete DMPs in the Ijspeert et al. (2013) form, their bounded
//! variant (CDMPs, Duan et al.), coupling terms, kinematics and PI² learning. No ROS, no I/O, no
//! clock: the ROS 2 node and the command-line tool in `src/bin/cdmp` are thin shells around it.
//!
//! Equation numbers refer to the paper "Constrained DMPs for Feasible Skill Learning on Humanoid
//! Robots".

#![warn(missing_docs)]

pub mod bounded;
pub mod config;
pub mod coupling;
mod error;
pub mod kinematics;

pub use bounded::{BoundaryPolicy, Limits};
pub use config::{CouplingConfig, RobotConfig};
pub use coupling::{Coupling, CouplingInput, NoCoupling};
pub use error::{check_finite, check_len, CdmpError, Result};
pub use kinematics::{Chain, ChainSpec, LinkId, RobotModel};
