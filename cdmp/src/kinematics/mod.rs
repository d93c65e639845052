//! Kinematics of the robot from its URDF: tree, active chain, FK, point Jacobians,
//! pseudoinverses, inverse kinematics inside the limits, and link-obstacle distances.
//!
//! * [`RobotModel`]: the URDF (urdf-rs) as a validated kinematic tree.
//! * [`Chain`]: the active joints of a [`ChainSpec`] (torso + left arm of the iCub by default,
//!   from `config/robot.toml`), the other joints locked at home, the robot placed in the world
//!   (root_link at (0, 0, 0.6) m, yaw = pi: DESIGN.md section 4). Forward kinematics of any link
//!   frame and the 3 x n position Jacobian of any point fixed on any link, written into
//!   caller-owned buffers ([`Frames`], `Matrix3xX`) without allocation.
//! * [`damped_pinv`], [`damped_pinv_3xn`], [`null_space_projector`]: the `J^+` and
//!   `I - J^+ J` of the paper's Eq. 6-12, damped near singular values.
//! * [`solve_position`]: a joint goal for a Cartesian end-effector goal, strictly inside the
//!   limits (Eq. 3 parametrisation).
//! * [`BoxObstacle`]: signed distance and closest points to a capsule/segment link model (the
//!   closest point `x_o` of Eq. 8-12 when no simulator measures it).
//!
//! Checked against iDynTree on 310 random configurations (`tests/kinematics_reference.rs`).
//!
//! # Examples
//! ```
//! use cdmp::kinematics::{Chain, ChainSpec, RobotModel};
//! let urdf = r#"<robot name="r">
//!   <link name="root_link"/><link name="arm"/><link name="tip"/>
//!   <joint name="j" type="revolute">
//!     <parent link="root_link"/><child link="arm"/><axis xyz="0 0 1"/>
//!     <limit lower="-1" upper="1" effort="1" velocity="1"/>
//!   </joint>
//!   <joint name="tip_fixed" type="fixed">
//!     <origin xyz="1 0 0"/><parent link="arm"/><child link="tip"/>
//!   </joint></robot>"#;
//! let model = RobotModel::from_urdf_str(urdf, "inline").unwrap();
//! let spec = ChainSpec::new(vec!["j".into()], Default::default(), [0.0; 3], 0.0);
//! let chain = Chain::new(&model, &spec).unwrap();
//! let tip = chain.link("tip").unwrap();
//! let frames = chain.forward(&[std::f64::consts::FRAC_PI_2]).unwrap();
//! let p = chain.link_pose(&frames, tip).translation.vector;
//! assert!((p - nalgebra::Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
//! assert!(chain.link("nope").is_err());
//! ```

mod chain;
mod geometry;
mod ik;
mod linalg;
mod model;

pub use chain::{base_pose, Chain, ChainSpec, Frames, LinkId};
pub use geometry::{BoxObstacle, ClosestPoints};
pub use ik::{solve_position, IkOptions, IkSolution};
pub use linalg::{damped_pinv, damped_pinv_3xn, null_space_projector, Damping};
pub use model::{JointKind, RobotModel};
