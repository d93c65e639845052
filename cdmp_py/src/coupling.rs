//! Coupling terms for Python: the core's obstacle terms through a URDF chain
//! ([`PySphereField`]: Eq. 7 with a spherical repulsor on the end effector; [`PyBoxField`]: Eq. 12,
//! link capsules against boxes), a constant joint acceleration, and any Python callable
//! `coupling(t, y, dy) -> ddq`. [`Couplings`] is what a rollout or a step receives: the sum of
//! the terms given, as one [`cdmp::Coupling`].

use std::collections::HashMap;
use std::sync::Arc;

use cdmp::coupling::{
    CartesianField, ConstantCoupling, DistancePotential, EndEffectorCoupling, LinkCapsule,
    LinkCoupling, ModelLinkDistances, SphereRepulsor,
};
use cdmp::kinematics::{base_pose, BoxObstacle, Chain, ChainSpec, RobotModel};
use cdmp::{Coupling, CouplingInput};
use nalgebra::{Isometry3, Vector3};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use crate::{bad, guard, type_name, value_error, vector, ArrayPair};

/// A kinematic chain read from a URDF: the active joints in the order of the joint vector, the
/// other joints held at `home`, the base link placed at `base_position` [m] turned by `base_yaw`
/// [rad] about the world z axis.
#[pyclass(name = "Chain", module = "cdmp", frozen)]
pub struct PyChain {
    pub(crate) chain: Arc<Chain>,
}

fn finite(field: &str, v: f64, positive: bool) -> PyResult<f64> {
    if v.is_finite() && (!positive || v > 0.0) {
        Ok(v)
    } else {
        let want = if positive { "finite and > 0" } else { "finite" };
        Err(bad(format!("{field} = {v} is invalid: must be {want}")))
    }
}

fn point3(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<[f64; 3]> {
    let v = vector(field, obj, Some(3))?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(bad(format!("{field}[{i}] is not finite: {}", v[i])));
    }
    Ok([v[0], v[1], v[2]])
}

#[pymethods]
impl PyChain {
    /// `urdf`: a path to a URDF file, or the URDF text itself (starting with `<`); `joints`: the
    /// active joints; `home`: positions of any joints by name (active ones: the chain's home).
    #[new]
    #[pyo3(signature = (urdf, joints, base_position=None, base_yaw=0.0, base_link="root_link", home=None))]
    fn new(
        urdf: &str,
        joints: Vec<String>,
        base_position: Option<&Bound<'_, PyAny>>,
        base_yaw: f64,
        base_link: &str,
        home: Option<HashMap<String, f64>>,
    ) -> PyResult<Self> {
        guard(|| {
            let (text, source) = if urdf.trim_start().starts_with('<') {
                (urdf.to_string(), "URDF text".to_string())
            } else {
                let text = std::fs::read_to_string(urdf)
                    .map_err(|e| bad(format!("urdf: cannot read '{urdf}': {e}")))?;
                (text, urdf.to_string())
            };
            let model = RobotModel::from_urdf_str(&text, &source).map_err(value_error)?;
            let position = match base_position {
                Some(p) => point3("base_position", p)?,
                None => [0.0; 3],
            };
            let yaw = finite("base_yaw", base_yaw, false)?;
            let spec = ChainSpec::new(joints, home.unwrap_or_default(), position, yaw)
                .with_base_link(base_link);
            let chain = Chain::new(&model, &spec).map_err(value_error)?;
            Ok(Self {
                chain: Arc::new(chain),
            })
        })
    }

    /// Number of active joints.
    #[getter]
    fn n_dofs(&self) -> usize {
        self.chain.n_dofs()
    }

    /// Names of the active joints, in the order of `q`.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.chain
            .joint_names()
            .into_iter()
            .map(String::from)
            .collect()
    }

    /// Home posture of the active joints [rad], shape `(n_dofs,)`.
    #[getter]
    fn home<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.chain.home())
    }

    /// The URDF's limits of the active joints as `(lower, upper)` arrays [rad].
    fn urdf_limits<'py>(&self, py: Python<'py>) -> PyResult<ArrayPair<'py>> {
        let l = self.chain.urdf_limits().map_err(value_error)?;
        Ok((
            PyArray1::from_slice(py, l.lower()),
            PyArray1::from_slice(py, l.upper()),
        ))
    }

    /// World position [m] of the origin of link `link` at joint positions `q` (shape `(3,)`).
    fn link_position<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'_, PyAny>,
        link: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = vector("q", q, Some(self.chain.n_dofs()))?;
        let frames = self.chain.forward(&q).map_err(value_error)?;
        let id = self.chain.link(link).map_err(value_error)?;
        let p = self.chain.link_pose(&frames, id).translation.vector;
        Ok(PyArray1::from_slice(py, &[p.x, p.y, p.z]))
    }

    fn __repr__(&self) -> String {
        format!("Chain(joints={:?})", self.chain.joint_names())
    }
}

/// A constant joint acceleration [rad/s^2] (one per DoF): a test field and a crude bias.
#[pyclass(name = "ConstantCoupling", module = "cdmp", frozen)]
pub struct PyConstantCoupling {
    ddq: Vec<f64>,
}

#[pymethods]
impl PyConstantCoupling {
    #[new]
    fn new(ddq: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self {
            ddq: vector("ddq", ddq, None)?,
        })
    }

    /// The joint accelerations [rad/s^2].
    #[getter]
    fn ddq<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.ddq)
    }
}

/// Eq. 7 of the paper: a sphere at `centre` [m, world] of `radius` [m] repels the end-effector link
/// `end_effector` with `strength (1/d - 1/influence) / d` [m/s^2] (`d` its distance from the
/// surface, floored at `min_gap`) within `influence` [m], mapped into joint space by the damped
/// pseudoinverse of the end effector's position Jacobian.
#[pyclass(name = "SphereField", module = "cdmp", frozen)]
pub struct PySphereField {
    term: EndEffectorCoupling,
    n_dofs: usize,
}

#[pymethods]
impl PySphereField {
    #[new]
    #[pyo3(signature = (chain, end_effector, centre, radius, influence, strength, min_gap=1e-3))]
    fn new(
        chain: &PyChain,
        end_effector: &str,
        centre: &Bound<'_, PyAny>,
        radius: f64,
        influence: f64,
        strength: f64,
        min_gap: f64,
    ) -> PyResult<Self> {
        guard(|| {
            let sphere = SphereRepulsor {
                centre: point3("centre", centre)?,
                radius: finite("radius", radius, false)?.max(0.0),
                influence: finite("influence", influence, true)?,
                strength: finite("strength", strength, false)?,
                min_gap: finite("min_gap", min_gap, true)?,
            };
            if radius < 0.0 {
                return Err(bad(format!("radius = {radius} is invalid: must be >= 0")));
            }
            let term = EndEffectorCoupling::new(
                chain.chain.clone(),
                end_effector,
                vec![CartesianField::Sphere(sphere)],
            )
            .map_err(value_error)?;
            Ok(Self {
                term,
                n_dofs: chain.chain.n_dofs(),
            })
        })
    }
}

/// Eq. 12 of the paper: capsules on links (`capsules`: `(link, from_frame, to_frame, radius)`, the
/// axis joining the origins of two frames on the link) kept away from boxes (`boxes`:
/// `(centre, half_extents)` or `(centre, half_extents, yaw)` [m, rad, world]) by a push of
/// `strength` [m/s^2] along the obstacle normal while closer than `influence` [m] (`potential`
/// `"constant"`, the reaching task's field, or `"linear"`, growing to `strength` at contact), in
/// the null space of the end effector `end_effector`.
#[pyclass(name = "BoxField", module = "cdmp", frozen)]
pub struct PyBoxField {
    term: LinkCoupling<ModelLinkDistances>,
    chain: Arc<Chain>,
    n_dofs: usize,
}

fn parse_box(k: usize, item: &Bound<'_, PyAny>) -> PyResult<BoxObstacle> {
    let field = format!("boxes[{k}]");
    let t = item.cast::<PyTuple>().cloned().or_else(|_| {
        item.cast::<PyList>().map(|l| l.to_tuple()).map_err(|_| {
            bad(format!(
                "{field}: expected (centre, half_extents[, yaw]), got {}",
                type_name(item)
            ))
        })
    })?;
    if !(t.len() == 2 || t.len() == 3) {
        return Err(bad(format!(
            "{field}: expected (centre, half_extents[, yaw]), got {} items",
            t.len()
        )));
    }
    let c = point3(&format!("{field}.centre"), &t.get_item(0)?)?;
    let h = point3(&format!("{field}.half_extents"), &t.get_item(1)?)?;
    let yaw = if t.len() == 3 {
        let y: f64 = t
            .get_item(2)?
            .extract()
            .map_err(|_| bad(format!("{field}.yaw: expected a number")))?;
        finite(&format!("{field}.yaw"), y, false)?
    } else {
        0.0
    };
    let pose: Isometry3<f64> = base_pose(c, yaw);
    BoxObstacle::new(pose, Vector3::from(h)).map_err(|e| bad(format!("{field}: {e}")))
}

#[pymethods]
impl PyBoxField {
    #[new]
    #[pyo3(signature = (chain, end_effector, capsules, boxes, strength, influence, potential="constant"))]
    fn new(
        chain: &PyChain,
        end_effector: &str,
        capsules: Vec<(String, String, String, f64)>,
        boxes: &Bound<'_, PyAny>,
        strength: f64,
        influence: f64,
        potential: &str,
    ) -> PyResult<Self> {
        guard(|| {
            let c = &chain.chain;
            let caps = capsules
                .iter()
                .enumerate()
                .map(|(k, (link, from, to, r))| {
                    finite(&format!("capsules[{k}].radius"), *r, false)?;
                    LinkCapsule::between_frames(c, c.home(), link, from, to, r.max(0.0))
                        .map_err(|e| bad(format!("capsules[{k}]: {e}")))
                })
                .collect::<PyResult<Vec<_>>>()?;
            let obstacles = boxes
                .try_iter()
                .map_err(|_| bad("boxes: expected a list of (centre, half_extents[, yaw])"))?
                .enumerate()
                .map(|(k, item)| Ok((format!("box/{k}"), parse_box(k, &item?)?)))
                .collect::<PyResult<Vec<_>>>()?;
            let strength = finite("strength", strength, false)?;
            let influence = finite("influence", influence, true)?;
            let potential = match potential {
                "constant" => DistancePotential::Constant {
                    strength,
                    influence,
                },
                "linear" => DistancePotential::Linear {
                    strength,
                    influence,
                },
                other => {
                    return Err(bad(format!(
                        "potential = '{other}' is invalid: expected 'constant' or 'linear'"
                    )))
                }
            };
            let source = ModelLinkDistances {
                capsules: caps,
                obstacles,
            };
            let term = LinkCoupling::new(c.clone(), end_effector, source, potential)
                .map_err(value_error)?;
            Ok(Self {
                term,
                chain: c.clone(),
                n_dofs: c.n_dofs(),
            })
        })
    }

    /// Smallest signed capsule-box distance [m] at joint positions `q`.
    fn min_distance(&self, q: &Bound<'_, PyAny>) -> PyResult<f64> {
        let chain = &self.chain;
        let q = vector("q", q, Some(chain.n_dofs()))?;
        let frames = chain.forward(&q).map_err(value_error)?;
        let mut d = cdmp::coupling::LinkDistance::default();
        let mut best = f64::INFINITY;
        for c in &self.term.source.capsules {
            for (id, b) in &self.term.source.obstacles {
                ModelLinkDistances::distance(chain, &frames, c, id, b, &mut d);
                best = best.min(d.distance);
            }
        }
        Ok(best)
    }
}

/// A Python callable `coupling(t, y, dy) -> ddq` as a [`Coupling`]. The first exception it raises
/// (or a result of the wrong length) is kept and raised after the rollout or step; from then on
/// the term is 0.
pub struct CallableCoupling {
    f: Py<PyAny>,
    error: Option<PyErr>,
}

impl Coupling for CallableCoupling {
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        ddq.fill(0.0);
        if self.error.is_some() {
            return;
        }
        let n = ddq.len();
        let r = Python::attach(|py| -> PyResult<Vec<f64>> {
            let y = PyArray1::from_slice(py, input.q);
            let dy = PyArray1::from_slice(py, input.dq);
            let out = self.f.bind(py).call1((input.t, y, dy))?;
            vector("coupling(t, y, dy)", &out, Some(n))
        });
        match r {
            Ok(v) => ddq.copy_from_slice(&v),
            Err(e) => self.error = Some(e),
        }
    }
}

/// One term of [`Couplings`].
enum Term {
    Constant(ConstantCoupling),
    Sphere(Box<EndEffectorCoupling>),
    Box(Box<LinkCoupling<ModelLinkDistances>>),
    Callable(CallableCoupling),
}

impl Term {
    fn coupling(&mut self) -> &mut dyn Coupling {
        match self {
            Term::Constant(c) => c,
            Term::Sphere(c) => c.as_mut(),
            Term::Box(c) => c.as_mut(),
            Term::Callable(c) => c,
        }
    }
}

/// The coupling of one rollout or step: the sum of the terms the caller gave (none: 0).
pub struct Couplings {
    terms: Vec<Term>,
    scratch: Vec<f64>,
}

const COUPLING_KINDS: &str =
    "None, a cdmp coupling (ConstantCoupling, SphereField, BoxField), a callable \
     coupling(t, y, dy) -> ddq, or a list of them";

impl Couplings {
    /// No coupling.
    pub fn none() -> Self {
        Self {
            terms: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// The terms of the Python argument `obj` for a primitive of `n_dofs` DoFs.
    pub fn from_py(obj: Option<&Bound<'_, PyAny>>, n_dofs: usize) -> PyResult<Self> {
        let mut out = Self::none();
        let Some(obj) = obj else {
            return Ok(out);
        };
        if obj.is_none() {
            return Ok(out);
        }
        if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
            for (k, item) in obj.try_iter()?.enumerate() {
                out.push(&item?, n_dofs, &format!("coupling[{k}]"))?;
            }
        } else {
            out.push(obj, n_dofs, "coupling")?;
        }
        Ok(out)
    }

    fn push(&mut self, obj: &Bound<'_, PyAny>, n_dofs: usize, field: &str) -> PyResult<()> {
        let check = |kind: &str, n: usize| {
            if n == n_dofs {
                Ok(())
            } else {
                Err(bad(format!(
                    "{field}: the {kind} acts on {n} joints, the primitive has {n_dofs} DoFs"
                )))
            }
        };
        let term = if let Ok(c) = obj.cast::<PyConstantCoupling>() {
            check("ConstantCoupling", c.get().ddq.len())?;
            Term::Constant(ConstantCoupling::new(c.get().ddq.clone()))
        } else if let Ok(c) = obj.cast::<PySphereField>() {
            check("SphereField", c.get().n_dofs)?;
            Term::Sphere(Box::new(c.get().term.clone()))
        } else if let Ok(c) = obj.cast::<PyBoxField>() {
            check("BoxField", c.get().n_dofs)?;
            Term::Box(Box::new(c.get().term.clone()))
        } else if obj.is_callable() {
            Term::Callable(CallableCoupling {
                f: obj.clone().unbind(),
                error: None,
            })
        } else {
            return Err(bad(format!(
                "{field}: expected {COUPLING_KINDS}; got {}",
                type_name(obj)
            )));
        };
        self.terms.push(term);
        Ok(())
    }

    /// True when a term calls into Python (then the GIL must stay held).
    pub fn needs_python(&self) -> bool {
        self.terms.iter().any(|t| matches!(t, Term::Callable(_)))
    }

    /// The first exception a Python term raised, if any (taken: the next call starts clean).
    pub fn take_error(&mut self) -> Option<PyErr> {
        self.terms.iter_mut().find_map(|t| match t {
            Term::Callable(c) => c.error.take(),
            _ => None,
        })
    }

    /// `Err` with the first exception a Python term raised.
    pub fn check(&mut self) -> PyResult<()> {
        match self.take_error() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Coupling for Couplings {
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        match self.terms.as_mut_slice() {
            [] => ddq.fill(0.0),
            [one] => one.coupling().joint_acceleration(input, ddq),
            [first, rest @ ..] => {
                first.coupling().joint_acceleration(input, ddq);
                self.scratch.resize(ddq.len(), 0.0);
                for t in rest {
                    t.coupling().joint_acceleration(input, &mut self.scratch);
                    for (o, s) in ddq.iter_mut().zip(&self.scratch) {
                        *o += s;
                    }
                }
            }
        }
    }
}
