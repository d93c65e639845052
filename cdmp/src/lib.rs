//! # cdmp — Constrained Dynamic Movement Primitives
//!
//! The core library of cdmp: discrete DMPs in the Ijspeert et al. (2013) form, their bounded
//! variant (CDMPs, Duan et al.) with velocity and acceleration limits on top ([`feasible`]),
//! coupling terms, kinematics, planning ([`planning`]: planners, obstacles, IK goals, link
//! coupling), PI² ([`pi2`]) and its learning session ([`learning`]), and the paper's tasks
//! ([`tasks`]). No ROS, no CLI, no plotting, no clock, no threads: the ROS 2 node and the
//! command-line tool (crate `cdmp_node`, binary `cdmp`) are thin shells around it.
//!
//! Equation numbers refer to the paper "Constrained DMPs for Feasible Skill Learning on Humanoid
//! Robots".
//!
//! ```
//! use cdmp::{DmpConfig, Limits, NoCoupling, Primitive, RolloutOptions, Space};
//! // a CDMP and the plain DMP with the same weights, pushed by a strong constant field
//! let lim = Limits::new(vec![0.0], vec![1.0]).unwrap();
//! let cdmp = Primitive::min_jerk(&DmpConfig::default(), &[0.2], &[0.8], 1.0, Some(lim.clone())).unwrap();
//! let dmp = cdmp.with_space(Space::Joint).unwrap();
//! let mut push = cdmp::coupling::ConstantCoupling::new(vec![1e4]);
//! let opts = RolloutOptions::default();
//! let a = cdmp.rollout(&[0.2], &[0.8], &opts, &mut push).unwrap();
//! assert_eq!(a.limit_violations(&lim), 0);
//! // with velocity and acceleration limits too: every sample inside all three bounds
//! let kin = cdmp::KinematicLimits::new(vec![0.5], vec![5.0]).unwrap();
//! let bounded = cdmp.clone().with_kinematic_limits(Some(kin)).unwrap();
//! let b = bounded.rollout(&[0.2], &[0.8], &opts, &mut push).unwrap();
//! assert!(b.velocities.iter().all(|v| v.abs() <= 0.5) && b.limit_violations(&lim) == 0);
//! ```

#![warn(missing_docs)]

pub mod bounded;
pub mod config;
pub mod coupling;
pub mod demo;
pub mod dmp;
mod error;
pub mod feasible;
pub mod kinematics;
pub mod learning;
pub mod pi2;
pub mod planning;
pub mod simd;
pub mod tasks;

pub use bounded::{BoundaryPolicy, Limits};
pub use config::{CouplingConfig, RobotConfig};
pub use coupling::{Coupling, CouplingInput, NoCoupling};
pub use dmp::{
    Demonstration, DmpConfig, ForcingScaling, Integrator, Primitive, Regression, RolloutOptions,
    Space, StepOutput, Trajectory,
};
pub use error::{check_finite, check_len, CdmpError, Num, Result};
pub use feasible::{braking_trajectory, BoundActivity, KinematicLimits};
pub use kinematics::{Chain, ChainSpec, LinkId, RobotModel};

/// The README's example, compiled and run as a doctest (`cargo test --doc -p cdmp`).
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
struct ReadmeDoctests;
