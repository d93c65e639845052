//! URDF -> kinematic tree.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::error::{CdmpError, Result};

/// Kind of a joint of the kinematic tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rigid connection (also used for URDF `floating`, `planar` and `spherical` joints, which
    /// are held at their zero pose and cannot be made active).
    Fixed,
    /// Rotation about `axis` [rad], within limits.
    Revolute,
    /// Rotation about `axis` [rad], without limits.
    Continuous,
    /// Translation along `axis` [m].
    Prismatic,
}

impl JointKind {
    /// True for joints that can be part of an active chain.
    pub fn is_movable(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }
}

/// One joint of the tree (URDF conventions: the child frame is
/// `parent * origin * motion(axis, q)`).
#[derive(Debug, Clone)]
pub(crate) struct JointData {
    pub(crate) name: String,
    pub(crate) kind: JointKind,
    pub(crate) parent: usize,
    pub(crate) child: usize,
    pub(crate) origin: Isometry3<f64>,
    pub(crate) axis: Unit<Vector3<f64>>,
    pub(crate) lower: f64,
    pub(crate) upper: f64,
    /// `<limit velocity>` [rad/s or m/s]; infinite when the URDF gives none (or 0).
    pub(crate) velocity: f64,
}

impl JointData {
    /// Motion of the joint at position `q` (rotation about, or translation along, `axis`).
    #[inline]
    pub(crate) fn motion(&self, q: f64) -> Isometry3<f64> {
        joint_motion(self.kind, &self.axis, q)
    }
}

/// Motion of a joint of kind `kind` about/along the unit `axis` at position `q`.
#[inline]
pub(crate) fn joint_motion(kind: JointKind, axis: &Unit<Vector3<f64>>, q: f64) -> Isometry3<f64> {
    match kind {
        JointKind::Fixed => Isometry3::identity(),
        JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(axis, q),
        ),
        JointKind::Prismatic => Isometry3::from_parts(
            Translation3::from(axis.into_inner() * q),
            UnitQuaternion::identity(),
        ),
    }
}

/// A robot's kinematic tree read from a URDF: links, joints, their origins, axes and limits.
///
/// Validated once at construction: unique names, every joint between known links, one parent
/// joint per link, a single root, no cycle, finite numbers and non-zero axes. Nothing in it can
/// panic later. Build a [`super::Chain`] from it to evaluate kinematics.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub(crate) name: String,
    pub(crate) links: Vec<String>,
    pub(crate) link_index: HashMap<String, usize>,
    pub(crate) joints: Vec<JointData>,
    pub(crate) joint_index: HashMap<String, usize>,
    /// Parent joint of every link (`None` for the root), length `n_links`.
    pub(crate) parent_joint: Vec<Option<usize>>,
    /// Children joints of every link, length `n_links`.
    pub(crate) child_joints: Vec<Vec<usize>>,
    pub(crate) root: usize,
}

fn invalid(source: &str, reason: impl Into<String>) -> CdmpError {
    CdmpError::InvalidModel {
        source_name: source.to_string(),
        reason: reason.into(),
    }
}

fn pose_to_isometry(source: &str, what: &str, pose: &urdf_rs::Pose) -> Result<Isometry3<f64>> {
    let xyz = pose.xyz.0;
    let rpy = pose.rpy.0;
    if xyz.iter().chain(rpy.iter()).any(|v| !v.is_finite()) {
        return Err(invalid(
            source,
            format!("{what}: origin xyz {xyz:?} rpy {rpy:?} is not finite"),
        ));
    }
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z: R = Rz Ry Rx.
    let rot = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    Ok(Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        rot,
    ))
}

impl RobotModel {
    /// Parses and validates URDF text; `source_name` names it in errors.
    ///
    /// # Examples
    /// ```
    /// let urdf = r#"<robot name="r">
    ///   <link name="base"/><link name="arm"/>
    ///   <joint name="j" type="revolute">
    ///     <parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    ///     <limit lower="-1" upper="1" effort="1" velocity="1"/>
    ///   </joint></robot>"#;
    /// let model = cdmp::RobotModel::from_urdf_str(urdf, "inline").unwrap();
    /// assert_eq!(model.movable_joint_names(), vec!["j"]);
    /// assert!(cdmp::RobotModel::from_urdf_str("<robot", "bad").is_err());
    /// ```
    pub fn from_urdf_str(text: &str, source_name: &str) -> Result<Self> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| invalid(source_name, format!("URDF does not parse: {e}")))?;
        Self::from_urdf_robot(&robot, source_name)
    }

    /// Builds the tree from an already parsed `urdf_rs::Robot`.
    pub fn from_urdf_robot(robot: &urdf_rs::Robot, source_name: &str) -> Result<Self> {
        let src = source_name;
        if robot.links.is_empty() {
            return Err(invalid(src, "the URDF has no link"));
        }
        let mut links = Vec::with_capacity(robot.links.len());
        let mut link_index = HashMap::with_capacity(robot.links.len());
        for l in &robot.links {
            if link_index.insert(l.name.clone(), links.len()).is_some() {
                return Err(invalid(src, format!("duplicate link '{}'", l.name)));
            }
            links.push(l.name.clone());
        }
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut joint_index = HashMap::with_capacity(robot.joints.len());
        let mut parent_joint = vec![None; links.len()];
        let mut child_joints = vec![Vec::new(); links.len()];
        for j in &robot.joints {
            let what = format!("joint '{}'", j.name);
            let find = |name: &str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| invalid(src, format!("{what} refers to unknown link '{name}'")))
            };
            let parent = find(&j.parent.link)?;
            let child = find(&j.child.link)?;
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                _ => JointKind::Fixed,
            };
            let origin = pose_to_isometry(src, &what, &j.origin)?;
            let axis_v = Vector3::from(j.axis.xyz.0);
            let axis = if kind.is_movable() {
                if !axis_v.iter().all(|v| v.is_finite()) || axis_v.norm() < 1e-12 {
                    return Err(invalid(
                        src,
                        format!("{what}: axis {:?} is zero or not finite", j.axis.xyz.0),
                    ));
                }
                Unit::new_normalize(axis_v)
            } else {
                Vector3::x_axis()
            };
            let (lower, upper) = match kind {
                JointKind::Revolute | JointKind::Prismatic => {
                    let (l, u) = (j.limit.lower, j.limit.upper);
                    if l.is_nan() || u.is_nan() || l > u {
                        return Err(invalid(
                            src,
                            format!("{what}: limits [{l}, {u}] are not an interval"),
                        ));
                    }
                    (l, u)
                }
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            if parent_joint[child].is_some() {
                return Err(invalid(
                    src,
                    format!("link '{}' has more than one parent joint", j.child.link),
                ));
            }
            if joint_index.insert(j.name.clone(), joints.len()).is_some() {
                return Err(invalid(src, format!("duplicate joint '{}'", j.name)));
            }
            parent_joint[child] = Some(joints.len());
            child_joints[parent].push(joints.len());
            joints.push(JointData {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin,
                axis,
                lower,
                upper,
                velocity: if j.limit.velocity.is_finite() && j.limit.velocity > 0.0 {
                    j.limit.velocity
                } else {
                    f64::INFINITY
                },
            });
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&l| parent_joint[l].is_none())
            .collect();
        if roots.len() != 1 {
            let names: Vec<&str> = roots.iter().map(|&l| links[l].as_str()).collect();
            return Err(invalid(
                src,
                format!("expected one root link, found {}: {names:?}", roots.len()),
            ));
        }
        let model = Self {
            name: robot.name.clone(),
            links,
            link_index,
            joints,
            joint_index,
            parent_joint,
            child_joints,
            root: roots[0],
        };
        // every link reachable from the root (a cycle leaves some unreachable)
        let reached = model.topological_links().len();
        if reached != model.links.len() {
            return Err(invalid(
                src,
                format!(
                    "the joints do not form a tree: {} of {} links reachable from '{}'",
                    reached,
                    model.links.len(),
                    model.links[model.root]
                ),
            ));
        }
        Ok(model)
    }

    /// Links in an order where every parent comes before its children (root first).
    pub(crate) fn topological_links(&self) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.links.len());
        let mut stack = vec![self.root];
        while let Some(l) = stack.pop() {
            if order.len() > self.links.len() {
                break;
            }
            order.push(l);
            for &j in self.child_joints[l].iter().rev() {
                stack.push(self.joints[j].child);
            }
        }
        order
    }

    /// Name of the robot in the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Name of the root link of the tree.
    pub fn root_link(&self) -> &str {
        &self.links[self.root]
    }

    /// Names of all links, in URDF order.
    pub fn link_names(&self) -> Vec<&str> {
        self.links.iter().map(String::as_str).collect()
    }

    /// Names of all joints (fixed ones included), in URDF order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Names of the joints that can be active (revolute, continuous, prismatic).
    pub fn movable_joint_names(&self) -> Vec<&str> {
        self.joints
            .iter()
            .filter(|j| j.kind.is_movable())
            .map(|j| j.name.as_str())
            .collect()
    }

    /// Index of a link.
    ///
    /// # Errors
    /// [`CdmpError::UnknownName`] with `kind = "link"`.
    pub(crate) fn link_id(&self, name: &str) -> Result<usize> {
        self.link_index
            .get(name)
            .copied()
            .ok_or_else(|| CdmpError::UnknownName {
                kind: "link".into(),
                name: name.to_string(),
            })
    }

    /// Index of a joint.
    ///
    /// # Errors
    /// [`CdmpError::UnknownName`] with `kind = "joint"`.
    pub(crate) fn joint_id(&self, name: &str) -> Result<usize> {
        self.joint_index
            .get(name)
            .copied()
            .ok_or_else(|| CdmpError::UnknownName {
                kind: "joint".into(),
                name: name.to_string(),
            })
    }

    /// Kind of joint `name`.
    ///
    /// # Errors
    /// [`CdmpError::UnknownName`] for a joint the model does not have.
    pub fn joint_kind(&self, name: &str) -> Result<JointKind> {
        Ok(self.joints[self.joint_id(name)?].kind)
    }

    /// URDF position limits `(lower, upper)` of joint `name` [rad or m]; infinite for
    /// continuous and fixed joints.
    ///
    /// # Errors
    /// [`CdmpError::UnknownName`] for a joint the model does not have.
    pub fn joint_limits(&self, name: &str) -> Result<(f64, f64)> {
        let j = &self.joints[self.joint_id(name)?];
        Ok((j.lower, j.upper))
    }
}
