//! Obstacle coupling terms mapped into joint space (Eq. 7 and 12).
//!
//! * End effector, Eq. 7: `ddq_e = J^+ ddx_e`, `J` the 3 x n position Jacobian of the
//!   end-effector frame in the world, `ddx_e` from a [`CartesianField`].
//! * Link, Eq. 12: `ddq_l = (J_o (I - J^+ J))^+ ddx_l`, `J_o` the position Jacobian of the
//!   closest point on the link, `ddx_l = m(distance) n` along the obstacle normal `n` with the
//!   magnitude of a [`DistancePotential`]. The end effector does not move to first order
//!   (`J ddq_l = 0` where `J^+` is exact) while the link point moves along `n`.
//!
//! Both implement [`Coupling`]: they write joint accelerations [rad/s^2], which the core maps
//! into exogenous space. `J^+` is the damped pseudoinverse of [`crate::kinematics`]; every
//! output is finite (zero for non-finite input).

use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Matrix3xX, MatrixXx3, Point3, Vector3};

use super::link_distance::{LinkDistance, LinkDistanceSource};
use super::potentials::{CartesianField, DistancePotential};
use super::{Coupling, CouplingInput};
use crate::error::Result;
use crate::kinematics::{damped_pinv_3xn, null_space_projector, Chain, Damping, Frames, LinkId};

/// `ddq = J^+ ddx` for a 3 x n `j` into `ddq` (length n), using the scratch `pinv`.
/// Returns false (and zeros) if the result is not finite.
pub fn end_effector_term(
    j: &Matrix3xX<f64>,
    ddx: &Vector3<f64>,
    damping: &Damping,
    pinv: &mut MatrixXx3<f64>,
    ddq: &mut [f64],
) -> bool {
    damped_pinv_3xn(j, damping, pinv);
    write_product(pinv, ddx, ddq, false)
}

/// `ddq += (J_o N)^+ ddx_l` (Eq. 12) with the null-space projector `n_proj = I - J^+ J`
/// (n x n) and the 3 x n `j_o`; `a` and `a_pinv` are scratch. Returns false if the term was
/// not finite (then nothing is added).
pub fn link_term(
    j_o: &Matrix3xX<f64>,
    n_proj: &DMatrix<f64>,
    ddx_l: &Vector3<f64>,
    damping: &Damping,
    a: &mut Matrix3xX<f64>,
    a_pinv: &mut MatrixXx3<f64>,
    ddq: &mut [f64],
) -> bool {
    if a.ncols() != j_o.ncols() {
        *a = Matrix3xX::zeros(j_o.ncols());
    }
    j_o.mul_to(n_proj, a);
    damped_pinv_3xn(a, damping, a_pinv);
    write_product(a_pinv, ddx_l, ddq, true)
}

fn write_product(m: &MatrixXx3<f64>, v: &Vector3<f64>, out: &mut [f64], add: bool) -> bool {
    let n = out.len().min(m.nrows());
    let mut ok = true;
    for i in 0..n {
        let x = m[(i, 0)] * v.x + m[(i, 1)] * v.y + m[(i, 2)] * v.z;
        if !x.is_finite() {
            ok = false;
        }
    }
    for (i, o) in out.iter_mut().enumerate() {
        let x = if ok && i < n {
            m[(i, 0)] * v.x + m[(i, 1)] * v.y + m[(i, 2)] * v.z
        } else {
            0.0
        };
        if add {
            *o += x;
        } else {
            *o = x;
        }
    }
    ok
}

/// Scratch buffers of the kinematic coupling terms (allocated once).
#[derive(Debug, Clone)]
struct Workspace {
    frames: Frames,
    j: Matrix3xX<f64>,
    j_pinv: MatrixXx3<f64>,
    n_proj: DMatrix<f64>,
    j_o: Matrix3xX<f64>,
    a: Matrix3xX<f64>,
    a_pinv: MatrixXx3<f64>,
}

impl Workspace {
    fn new(chain: &Chain) -> Self {
        let n = chain.n_dofs();
        Self {
            frames: chain.frames(),
            j: Matrix3xX::zeros(n),
            j_pinv: MatrixXx3::zeros(n),
            n_proj: DMatrix::zeros(n, n),
            j_o: Matrix3xX::zeros(n),
            a: Matrix3xX::zeros(n),
            a_pinv: MatrixXx3::zeros(n),
        }
    }
}

/// Eq. 7: a Cartesian field on the end effector mapped through `J^+`.
#[derive(Debug, Clone)]
pub struct EndEffectorCoupling {
    chain: Arc<Chain>,
    ee: LinkId,
    ee_local: Point3<f64>,
    /// The fields acting on the end effector (summed).
    pub fields: Vec<CartesianField>,
    /// Damping of `J^+`.
    pub damping: Damping,
    ws: Workspace,
}

impl EndEffectorCoupling {
    /// The term for the origin of the frame of link `end_effector`.
    ///
    /// # Errors
    /// [`crate::CdmpError::UnknownName`] for an unknown link.
    pub fn new(chain: Arc<Chain>, end_effector: &str, fields: Vec<CartesianField>) -> Result<Self> {
        let ee = chain.link(end_effector)?;
        let ws = Workspace::new(&chain);
        Ok(Self {
            chain,
            ee,
            ee_local: Point3::origin(),
            fields,
            damping: Damping::default(),
            ws,
        })
    }

    /// The Cartesian acceleration [m/s^2] of the fields at the point `p` [m].
    pub fn cartesian_acceleration(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.fields
            .iter()
            .fold(Vector3::zeros(), |acc, f| acc + f.acceleration(p))
    }
}

impl Coupling for EndEffectorCoupling {
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        let ws = &mut self.ws;
        if self.chain.update(input.q, &mut ws.frames).is_err() || ddq.len() != self.chain.n_dofs() {
            ddq.fill(0.0);
            return;
        }
        let p = self
            .chain
            .point_position(&ws.frames, self.ee, &self.ee_local);
        let ddx = self
            .fields
            .iter()
            .fold(Vector3::zeros(), |acc, f| acc + f.acceleration(&p.coords));
        if ddx == Vector3::zeros() {
            ddq.fill(0.0);
            return;
        }
        self.chain
            .point_jacobian(&ws.frames, self.ee, &self.ee_local, &mut ws.j);
        end_effector_term(&ws.j, &ddx, &self.damping, &mut ws.j_pinv, ddq);
    }
}

/// Eq. 12: link-obstacle avoidance in the null space of the end-effector task.
///
/// The distances come from a [`LinkDistanceSource`]: [`super::SharedLinkDistances`] for
/// measurements (the online node writes the bridge's `/cdmp/link_distances` into it) or
/// [`super::ModelLinkDistances`] for a capsule model.
///
/// # Examples
/// ```
/// use std::sync::Arc;
/// use cdmp::coupling::{DistancePotential, LinkCoupling, LinkDistance, SharedLinkDistances};
/// use cdmp::kinematics::{Chain, ChainSpec, RobotModel};
/// use cdmp::{Coupling, CouplingInput};
/// // a spatial 4-joint arm: redundant for a 3-D end-effector position
/// let urdf = r#"<robot name="arm">
///   <link name="root_link"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
///   <link name="hand"/>
///   <joint name="j1" type="revolute"><parent link="root_link"/><child link="a"/>
///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
///   <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
///     <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
///   <joint name="j3" type="revolute"><origin xyz="0.3 0 0"/><parent link="b"/><child link="c"/>
///     <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
///   <joint name="j4" type="revolute"><origin xyz="0.3 0 0"/><parent link="c"/><child link="d"/>
///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
///   <joint name="h" type="fixed"><origin xyz="0.2 0 0"/><parent link="d"/><child link="hand"/></joint>
/// </robot>"#;
/// let model = RobotModel::from_urdf_str(urdf, "arm").unwrap();
/// let names = ["j1", "j2", "j3", "j4"].map(String::from).to_vec();
/// let chain = Arc::new(Chain::new(&model, &ChainSpec::new(names, Default::default(), [0.0; 3], 0.0)).unwrap());
/// let measured = SharedLinkDistances::new();
/// let potential = DistancePotential::Constant { strength: 1.0, influence: 0.05 };
/// let mut term = LinkCoupling::new(chain.clone(), "hand", measured.clone(), potential).unwrap();
/// // what a subscriber would do when a LinkDistanceArray arrives
/// measured.set(vec![LinkDistance {
///     link_name: "c".into(),
///     distance: -0.01,
///     point_on_link_local: [0.1, 0.0, 0.0],
///     normal: [0.0, 0.0, 1.0],
///     ..Default::default()
/// }]);
/// let q = [0.1, -0.4, 0.8, 0.3];
/// let mut ddq = [0.0; 4];
/// term.joint_acceleration(&CouplingInput { t: 0.0, s: 1.0, q: &q, dq: &[0.0; 4] }, &mut ddq);
/// assert!(ddq.iter().all(|v| v.is_finite()) && ddq.iter().any(|&v| v != 0.0));
/// ```
#[derive(Debug, Clone)]
pub struct LinkCoupling<S> {
    chain: Arc<Chain>,
    ee: LinkId,
    /// Where the distances come from.
    pub source: S,
    /// Magnitude of `ddx_l` as a function of the signed distance.
    pub potential: DistancePotential,
    /// Damping of `J^+` and of `(J_o N)^+`.
    pub damping: Damping,
    /// Damping of the link point's velocity along the normal [1/s] while the link is within the
    /// potential's influence distance plus [`Self::damping_margin`]:
    /// `ddx_l = (m(d) - normal_damping (n . v)) n`, `v = J_o dq`. 0 (the default) is the paper's
    /// field. A relay-like field (the constant one) bounces the link off its influence distance
    /// and chatters there when the loop has any delay; this term damps that normal motion (the
    /// end effector, in the null space of which the term acts, is not affected to first order).
    pub normal_damping: f64,
    /// How far beyond the influence distance the damping still acts [m] (default 0).
    pub damping_margin: f64,
    distances: Vec<LinkDistance>,
    ws: Workspace,
}

impl<S: LinkDistanceSource> LinkCoupling<S> {
    /// The term keeping the origin of link `end_effector` still to first order.
    ///
    /// # Errors
    /// [`crate::CdmpError::UnknownName`] for an unknown link.
    pub fn new(
        chain: Arc<Chain>,
        end_effector: &str,
        source: S,
        potential: DistancePotential,
    ) -> Result<Self> {
        let ee = chain.link(end_effector)?;
        let ws = Workspace::new(&chain);
        Ok(Self {
            chain,
            ee,
            source,
            potential,
            damping: Damping::default(),
            normal_damping: 0.0,
            damping_margin: 0.0,
            distances: Vec::new(),
            ws,
        })
    }

    /// The same term with `normal_damping` [1/s] acting up to `margin` [m] beyond the influence
    /// distance (non-finite or negative values count as 0).
    pub fn with_normal_damping(mut self, normal_damping: f64, margin: f64) -> Self {
        let clean = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
        self.normal_damping = clean(normal_damping);
        self.damping_margin = clean(margin);
        self
    }

    /// The distances used at the last evaluation.
    pub fn last_distances(&self) -> &[LinkDistance] {
        &self.distances
    }
}

impl<S: LinkDistanceSource> Coupling for LinkCoupling<S> {
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        ddq.fill(0.0);
        let ws = &mut self.ws;
        if self.chain.update(input.q, &mut ws.frames).is_err() || ddq.len() != self.chain.n_dofs() {
            return;
        }
        self.source
            .link_distances(&self.chain, &ws.frames, &mut self.distances);
        let mut have_projector = false;
        for d in &self.distances {
            let m = self.potential.magnitude(d.distance);
            let normal = Vector3::from(d.normal);
            let nn = normal.norm();
            let damped = self.normal_damping > 0.0
                && d.distance < self.potential.influence() + self.damping_margin;
            if (m == 0.0 && !damped) || !(nn.is_finite() && nn > 1e-9) {
                continue;
            }
            let Ok(link) = self.chain.link(&d.link_name) else {
                continue;
            };
            let local = Point3::from(d.point_on_link_local);
            if !local.coords.iter().all(|v| v.is_finite()) {
                continue;
            }
            if !have_projector {
                self.chain
                    .point_jacobian(&ws.frames, self.ee, &Point3::origin(), &mut ws.j);
                damped_pinv_3xn(&ws.j, &self.damping, &mut ws.j_pinv);
                null_space_projector(&ws.j, &ws.j_pinv, &mut ws.n_proj);
                have_projector = true;
            }
            self.chain
                .point_jacobian(&ws.frames, link, &local, &mut ws.j_o);
            let unit = normal / nn;
            let mut magnitude = m;
            if damped && input.dq.len() == ws.j_o.ncols() {
                let mut v = Vector3::zeros();
                for (k, dq) in input.dq.iter().enumerate() {
                    v += ws.j_o.column(k) * *dq;
                }
                let v_n = unit.dot(&v);
                if v_n.is_finite() {
                    magnitude -= self.normal_damping * v_n;
                }
            }
            let ddx_l = unit * magnitude;
            link_term(
                &ws.j_o,
                &ws.n_proj,
                &ddx_l,
                &self.damping,
                &mut ws.a,
                &mut ws.a_pinv,
                ddq,
            );
        }
    }
}

/// Sum of two coupling terms.
#[derive(Debug, Clone)]
pub struct SumCoupling<A, B> {
    /// First term.
    pub a: A,
    /// Second term.
    pub b: B,
    scratch: DVector<f64>,
}

impl<A, B> SumCoupling<A, B> {
    /// `a + b`.
    pub fn new(a: A, b: B) -> Self {
        Self {
            a,
            b,
            scratch: DVector::zeros(0),
        }
    }
}

impl<A: Coupling, B: Coupling> Coupling for SumCoupling<A, B> {
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        self.a.joint_acceleration(input, ddq);
        if self.scratch.len() != ddq.len() {
            self.scratch = DVector::zeros(ddq.len());
        }
        self.b
            .joint_acceleration(input, self.scratch.as_mut_slice());
        for (o, s) in ddq.iter_mut().zip(self.scratch.iter()) {
            *o += s;
        }
    }
}
