//! The active chain: a reduced tree over the active joints, FK and point Jacobians.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3xX, Point3, Unit, Vector3};

use super::model::{joint_motion, JointKind, RobotModel};
use crate::bounded::Limits;
use crate::error::{check_finite, check_len, CdmpError, Result};

/// Index of a link in a [`Chain`], from [`Chain::link`]. Lets the hot path avoid name look-ups.
///
/// Valid for the chain that returned it and for every chain built from the same
/// [`RobotModel`]; an id or [`Frames`] from another model is a programming error (index out of
/// bounds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LinkId(pub(crate) usize);

/// What a [`Chain`] is built from: which joints move, where the others stay, where the robot is.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainSpec {
    /// Names of the active joints, in the order of the joint vector `q` (length `n_dofs`).
    pub active_joints: Vec<String>,
    /// Positions [rad or m] of joints held fixed; movable joints not listed are at 0.
    /// Entries for active joints are the home posture of the chain (see [`Chain::home`]).
    pub home: HashMap<String, f64>,
    /// Link whose world pose is `base` (usually `root_link`).
    pub base_link: String,
    /// World pose of `base_link`.
    pub base: Isometry3<f64>,
}

impl ChainSpec {
    /// A spec with `base_link = "root_link"` placed at `base_position` [m] turned by
    /// `base_yaw` [rad] about the world z axis (DESIGN.md section 4: (0, 0, 0.6) and pi).
    pub fn new(
        active_joints: Vec<String>,
        home: HashMap<String, f64>,
        base_position: [f64; 3],
        base_yaw: f64,
    ) -> Self {
        Self {
            active_joints,
            home,
            base_link: "root_link".into(),
            base: base_pose(base_position, base_yaw),
        }
    }

    /// The same spec with `link` as the placed base link.
    pub fn with_base_link(mut self, link: &str) -> Self {
        self.base_link = link.to_string();
        self
    }
}

/// Isometry at `position` [m] turned by `yaw` [rad] about z.
pub fn base_pose(position: [f64; 3], yaw: f64) -> Isometry3<f64> {
    Isometry3::new(Vector3::from(position), Vector3::z() * yaw)
}

#[derive(Debug, Clone)]
struct ActiveJoint {
    name: String,
    kind: JointKind,
    axis: Unit<Vector3<f64>>,
    /// Active parent (whose moved frame `pre` is expressed in), `None` = world.
    parent: Option<usize>,
    /// From the parent's moved frame (or world) to this joint's frame before its motion.
    pre: Isometry3<f64>,
    lower: f64,
    upper: f64,
    velocity: f64,
}

/// The kinematics of a robot with a set of active joints, every other joint locked.
///
/// Internally a reduced tree: every active joint `k` has a constant transform `pre_k` from the
/// moved frame of its nearest active ancestor (or from the world) and its motion, so
/// `F_k = F_parent(k) * pre_k * motion_k(q_k)`; every link `L` is `F_anchor(L) * offset_L` with a
/// constant `offset_L`. FK of a 7-joint chain is 7 isometry products.
///
/// Immutable once built (share it with `Arc`); the per-configuration state lives in
/// [`Frames`].
#[derive(Debug, Clone)]
pub struct Chain {
    active: Vec<ActiveJoint>,
    /// Active joints sorted so that parents come first.
    eval_order: Vec<usize>,
    links: Vec<String>,
    link_index: HashMap<String, usize>,
    /// Nearest active ancestor of every link (`None`: the link does not move).
    anchor: Vec<Option<usize>>,
    offset: Vec<Isometry3<f64>>,
    /// Active joints that move each link (its active ancestors), per link.
    support: Vec<Vec<usize>>,
    home: Vec<f64>,
}

/// Frames of the active joints for one configuration (world poses, length `n_dofs`).
/// Filled by [`Chain::update`]; reused without allocation.
#[derive(Debug, Clone)]
pub struct Frames {
    joint: Vec<Isometry3<f64>>,
    q: Vec<f64>,
}

impl Frames {
    /// The joint positions these frames were computed for, length `n_dofs`.
    pub fn q(&self) -> &[f64] {
        &self.q
    }
}

impl Chain {
    /// Builds the chain of `spec` on `model`.
    ///
    /// # Errors
    /// [`CdmpError::UnknownName`] for an unknown joint or base link;
    /// [`CdmpError::InvalidModel`] for a fixed joint made active, a joint listed twice, a base
    /// link moved by an active joint; [`CdmpError::NotFinite`] for a non-finite home value.
    pub fn new(model: &RobotModel, spec: &ChainSpec) -> Result<Self> {
        let n_links = model.links.len();
        let mut active_of_joint = vec![None; model.joints.len()];
        for (k, name) in spec.active_joints.iter().enumerate() {
            let j = model.joint_id(name)?;
            if !model.joints[j].kind.is_movable() {
                return Err(CdmpError::InvalidModel {
                    source_name: "chain".into(),
                    reason: format!("joint '{name}' is fixed and cannot be active"),
                });
            }
            if active_of_joint[j].is_some() {
                return Err(CdmpError::InvalidModel {
                    source_name: "chain".into(),
                    reason: format!("joint '{name}' is listed twice among the active joints"),
                });
            }
            active_of_joint[j] = Some(k);
        }
        let mut home_of_joint = vec![0.0; model.joints.len()];
        for (name, &value) in &spec.home {
            let j = model.joint_id(name)?;
            if !value.is_finite() {
                return Err(CdmpError::NotFinite {
                    field: format!("home.{name}"),
                    index: j,
                    value,
                });
            }
            home_of_joint[j] = value;
        }
        if spec.base.translation.vector.iter().any(|v| !v.is_finite())
            || spec.base.rotation.coords.iter().any(|v| !v.is_finite())
        {
            return Err(CdmpError::InvalidParameter {
                field: "base".into(),
                value: f64::NAN,
                reason: "the base pose must be finite".into(),
            });
        }
        let base_link = model.link_id(&spec.base_link)?;

        // Pass 1 (root at identity): anchors, offsets and pre-transforms.
        let order = model.topological_links();
        let mut anchor: Vec<Option<usize>> = vec![None; n_links];
        let mut offset = vec![Isometry3::identity(); n_links];
        let n = spec.active_joints.len();
        let mut active: Vec<Option<ActiveJoint>> = vec![None; n];
        let mut eval_order = Vec::with_capacity(n);
        for &l in &order {
            let Some(j) = model.parent_joint[l] else {
                continue;
            };
            let jd = &model.joints[j];
            let p = jd.parent;
            if let Some(k) = active_of_joint[j] {
                active[k] = Some(ActiveJoint {
                    name: jd.name.clone(),
                    kind: jd.kind,
                    axis: jd.axis,
                    parent: anchor[p],
                    pre: offset[p] * jd.origin,
                    lower: jd.lower,
                    upper: jd.upper,
                    velocity: jd.velocity,
                });
                eval_order.push(k);
                anchor[l] = Some(k);
                offset[l] = Isometry3::identity();
            } else {
                anchor[l] = anchor[p];
                offset[l] = offset[p] * jd.origin * jd.motion(home_of_joint[j]);
            }
        }
        let mut active: Vec<ActiveJoint> = active.into_iter().flatten().collect();
        check_len("chain.active_joints (resolved)", active.len(), n)?;

        // Pass 2: place the world so that base_link is at spec.base.
        if let Some(k) = anchor[base_link] {
            return Err(CdmpError::InvalidModel {
                source_name: "chain".into(),
                reason: format!(
                    "base link '{}' is moved by active joint '{}'",
                    spec.base_link, active[k].name
                ),
            });
        }
        let world_root = spec.base * offset[base_link].inverse();
        for l in 0..n_links {
            if anchor[l].is_none() {
                offset[l] = world_root * offset[l];
            }
        }
        for a in &mut active {
            if a.parent.is_none() {
                a.pre = world_root * a.pre;
            }
        }

        // Supports: active ancestors of each link.
        let mut support = vec![Vec::new(); n_links];
        for l in 0..n_links {
            let mut k = anchor[l];
            while let Some(kk) = k {
                support[l].push(kk);
                k = active[kk].parent;
            }
            support[l].sort_unstable();
        }
        let home = spec
            .active_joints
            .iter()
            .map(|name| spec.home.get(name).copied().unwrap_or(0.0))
            .collect();
        Ok(Self {
            active,
            eval_order,
            links: model.links.clone(),
            link_index: model.link_index.clone(),
            anchor,
            offset,
            support,
            home,
        })
    }

    /// Number of active joints.
    pub fn n_dofs(&self) -> usize {
        self.active.len()
    }

    /// Names of the active joints, in the order of `q`.
    pub fn joint_names(&self) -> Vec<&str> {
        self.active.iter().map(|a| a.name.as_str()).collect()
    }

    /// Home posture of the active joints (the spec's `home`, 0 where absent), length `n_dofs`.
    pub fn home(&self) -> &[f64] {
        &self.home
    }

    /// URDF velocity limits `<limit velocity>` of the active joints [rad/s]; infinite where the
    /// URDF gives none.
    pub fn urdf_velocity_limits(&self) -> Vec<f64> {
        self.active.iter().map(|a| a.velocity).collect()
    }

    /// URDF limits of the active joints as a checked [`Limits`].
    ///
    /// # Errors
    /// [`CdmpError::InvalidLimits`] when a joint has no finite interval (continuous joints).
    pub fn urdf_limits(&self) -> Result<Limits> {
        let lower: Vec<f64> = self.active.iter().map(|a| a.lower).collect();
        let upper: Vec<f64> = self.active.iter().map(|a| a.upper).collect();
        Limits::new(lower, upper).map_err(|e| match e {
            CdmpError::InvalidLimits {
                dof, lower, upper, ..
            } => CdmpError::InvalidLimits {
                dof,
                name: self.active[dof].name.clone(),
                lower,
                upper,
            },
            CdmpError::NotFinite { index, .. } if index < self.active.len() => {
                CdmpError::InvalidLimits {
                    dof: index,
                    name: self.active[index].name.clone(),
                    lower: self.active[index].lower,
                    upper: self.active[index].upper,
                }
            }
            other => other,
        })
    }

    /// The id of link `name`.
    ///
    /// # Errors
    /// [`CdmpError::UnknownName`] with `kind = "link"`.
    pub fn link(&self, name: &str) -> Result<LinkId> {
        self.link_index
            .get(name)
            .copied()
            .map(LinkId)
            .ok_or_else(|| CdmpError::UnknownName {
                kind: "link".into(),
                name: name.to_string(),
            })
    }

    /// Name of link `id`.
    pub fn link_name(&self, id: LinkId) -> &str {
        &self.links[id.0]
    }

    /// Indices (into `q`) of the active joints that move link `id`, ascending.
    pub fn link_support(&self, id: LinkId) -> &[usize] {
        &self.support[id.0]
    }

    /// Fresh frames at the home posture.
    pub fn frames(&self) -> Frames {
        let mut f = Frames {
            joint: vec![Isometry3::identity(); self.n_dofs()],
            q: vec![0.0; self.n_dofs()],
        };
        self.update_unchecked(&self.home, &mut f);
        f
    }

    /// Frames for `q` (allocating convenience around [`Chain::update`]).
    ///
    /// # Errors
    /// As [`Chain::update`].
    pub fn forward(&self, q: &[f64]) -> Result<Frames> {
        let mut f = self.frames();
        self.update(q, &mut f)?;
        Ok(f)
    }

    /// Recomputes `frames` for joint positions `q` (length `n_dofs`, [rad or m]). No allocation.
    ///
    /// # Errors
    /// [`CdmpError::SizeMismatch`] or [`CdmpError::NotFinite`]; `frames` is then unchanged.
    pub fn update(&self, q: &[f64], frames: &mut Frames) -> Result<()> {
        check_len("q", q.len(), self.n_dofs())?;
        check_finite("q", q)?;
        if frames.joint.len() != self.n_dofs() {
            *frames = self.frames();
        }
        self.update_unchecked(q, frames);
        Ok(())
    }

    fn update_unchecked(&self, q: &[f64], frames: &mut Frames) {
        frames.q.copy_from_slice(q);
        for &k in &self.eval_order {
            let a = &self.active[k];
            let m = joint_motion(a.kind, &a.axis, q[k]);
            frames.joint[k] = match a.parent {
                Some(p) => frames.joint[p] * a.pre * m,
                None => a.pre * m,
            };
        }
    }

    /// World pose of link `id` for `frames`.
    #[inline]
    pub fn link_pose(&self, frames: &Frames, id: LinkId) -> Isometry3<f64> {
        match self.anchor[id.0] {
            Some(k) => frames.joint[k] * self.offset[id.0],
            None => self.offset[id.0],
        }
    }

    /// World position [m] of the point `local` [m] fixed in the frame of link `id`.
    #[inline]
    pub fn point_position(&self, frames: &Frames, id: LinkId, local: &Point3<f64>) -> Point3<f64> {
        self.link_pose(frames, id) * local
    }

    /// Position Jacobian (3 x `n_dofs`, world frame, [m/rad] or [m/m]) of the point `local`
    /// [m] fixed on link `id`: `dp/dt = J dq/dt`. Columns of joints that do not move the link
    /// are zero. `out` is resized only if it does not have `n_dofs` columns.
    pub fn point_jacobian(
        &self,
        frames: &Frames,
        id: LinkId,
        local: &Point3<f64>,
        out: &mut Matrix3xX<f64>,
    ) {
        let p = self.point_position(frames, id, local);
        self.point_jacobian_world(frames, id, &p, out);
    }

    /// As [`Chain::point_jacobian`] for a point given in world coordinates `p` [m] and
    /// considered fixed on link `id` (e.g. a closest point measured by the simulator).
    pub fn point_jacobian_world(
        &self,
        frames: &Frames,
        id: LinkId,
        p: &Point3<f64>,
        out: &mut Matrix3xX<f64>,
    ) {
        if out.ncols() != self.n_dofs() {
            *out = Matrix3xX::zeros(self.n_dofs());
        } else {
            out.fill(0.0);
        }
        for &k in &self.support[id.0] {
            let f = &frames.joint[k];
            let a = &self.active[k];
            let axis = f.rotation * a.axis.into_inner();
            let col = match a.kind {
                JointKind::Prismatic => axis,
                _ => axis.cross(&(p.coords - f.translation.vector)),
            };
            out.set_column(k, &col);
        }
    }

    /// World position [m] of the origin of the frame of link `id` and its position Jacobian
    /// (3 x `n_dofs`) in one call.
    pub fn link_origin_jacobian(
        &self,
        frames: &Frames,
        id: LinkId,
        out: &mut Matrix3xX<f64>,
    ) -> Point3<f64> {
        let p = Point3::from(self.link_pose(frames, id).translation.vector);
        self.point_jacobian_world(frames, id, &p, out);
        p
    }
}
