//! Link-obstacle distances: the input of the link coupling term (content of the
//! `cdmp_msgs/LinkDistance` message) and where they come from.
//!
//! The online node feeds the bridge's measurements through [`SharedLinkDistances`]; the
//! model-only check computes them from a capsule model of the links with
//! [`ModelLinkDistances`].

use std::sync::{Arc, Mutex};

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::kinematics::{BoxObstacle, Chain, Frames, LinkId};

/// Closest points between one robot link and one obstacle (`cdmp_msgs/LinkDistance`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LinkDistance {
    /// URDF link name.
    pub link_name: String,
    /// Obstacle id (`"<marker ns>/<marker id>"`).
    pub obstacle_id: String,
    /// Signed distance [m]; negative = penetration.
    pub distance: f64,
    /// Closest point on the link [m, world].
    pub point_on_link: [f64; 3],
    /// The same point in the URDF frame of the link [m].
    pub point_on_link_local: [f64; 3],
    /// Closest point on the obstacle [m, world].
    pub point_on_obstacle: [f64; 3],
    /// Unit normal from the obstacle towards the link [world].
    pub normal: [f64; 3],
}

/// Where the link coupling gets its distances at each step.
pub trait LinkDistanceSource {
    /// Writes the distances for the configuration of `frames` into `out` (replacing its
    /// content; reuse its allocations).
    fn link_distances(&mut self, chain: &Chain, frames: &Frames, out: &mut Vec<LinkDistance>);
}

/// The latest measured distances, shared between a receiver (e.g. the node's
/// `/cdmp/link_distances` subscription) and the coupling term. Cloning shares the value.
#[derive(Debug, Clone, Default)]
pub struct SharedLinkDistances(Arc<Mutex<Vec<LinkDistance>>>);

impl SharedLinkDistances {
    /// An empty shared value.
    pub fn new() -> Self {
        Self::default()
    }

    /// Replaces the measurements.
    pub fn set(&self, distances: Vec<LinkDistance>) {
        let mut g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        *g = distances;
    }

    /// A copy of the measurements.
    pub fn get(&self) -> Vec<LinkDistance> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

impl LinkDistanceSource for SharedLinkDistances {
    fn link_distances(&mut self, _chain: &Chain, _frames: &Frames, out: &mut Vec<LinkDistance>) {
        let g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        out.clone_from(&g);
    }
}

/// A fixed list of distances (tests).
impl LinkDistanceSource for Vec<LinkDistance> {
    fn link_distances(&mut self, _chain: &Chain, _frames: &Frames, out: &mut Vec<LinkDistance>) {
        out.clone_from(self);
    }
}

/// A capsule fixed on a link: the segment `a`-`b` [m, link frame] and a radius [m].
#[derive(Debug, Clone, PartialEq)]
pub struct LinkCapsule {
    /// The link.
    pub link: LinkId,
    /// First end point [m, link frame].
    pub a: Point3<f64>,
    /// Second end point [m, link frame].
    pub b: Point3<f64>,
    /// Radius [m] (0: a segment).
    pub radius: f64,
}

impl LinkCapsule {
    /// The capsule on link `link` whose axis joins the origins of the frames `from` and `to`
    /// (links rigidly attached to `link`, or joint frames on it: e.g. the upper arm from
    /// `l_shoulder_3` to `l_elbow_1`), expressed in the frame of `link` at `q`.
    ///
    /// # Errors
    /// [`crate::CdmpError::UnknownName`] for unknown links; errors of [`Chain::update`].
    pub fn between_frames(
        chain: &Chain,
        q: &[f64],
        link: &str,
        from: &str,
        to: &str,
        radius: f64,
    ) -> Result<Self> {
        let frames = chain.forward(q)?;
        let id = chain.link(link)?;
        let inv = chain.link_pose(&frames, id).inverse();
        let pa = chain
            .link_pose(&frames, chain.link(from)?)
            .translation
            .vector;
        let pb = chain.link_pose(&frames, chain.link(to)?).translation.vector;
        Ok(Self {
            link: id,
            a: inv * Point3::from(pa),
            b: inv * Point3::from(pb),
            radius,
        })
    }
}

/// Distances from a geometric model: capsules on links against box obstacles.
#[derive(Debug, Clone, Default)]
pub struct ModelLinkDistances {
    /// The link models.
    pub capsules: Vec<LinkCapsule>,
    /// The obstacles, with their ids.
    pub obstacles: Vec<(String, BoxObstacle)>,
}

impl ModelLinkDistances {
    /// Closest points of `capsule` and `obstacle` at `frames`.
    pub fn distance(
        chain: &Chain,
        frames: &Frames,
        capsule: &LinkCapsule,
        obstacle_id: &str,
        obstacle: &BoxObstacle,
        out: &mut LinkDistance,
    ) {
        let pose = chain.link_pose(frames, capsule.link);
        let a = pose * capsule.a;
        let b = pose * capsule.b;
        let cp = obstacle.closest_to_capsule(&a, &b, capsule.radius);
        let local = pose.inverse_transform_point(&cp.point_on_link);
        out.link_name.clear();
        out.link_name.push_str(chain.link_name(capsule.link));
        out.obstacle_id.clear();
        out.obstacle_id.push_str(obstacle_id);
        out.distance = cp.distance;
        out.point_on_link = cp.point_on_link.coords.into();
        out.point_on_link_local = local.coords.into();
        out.point_on_obstacle = cp.point_on_obstacle.coords.into();
        out.normal = cp.normal.into();
    }
}

impl LinkDistanceSource for ModelLinkDistances {
    fn link_distances(&mut self, chain: &Chain, frames: &Frames, out: &mut Vec<LinkDistance>) {
        let n = self.capsules.len() * self.obstacles.len();
        out.resize_with(n, LinkDistance::default);
        let mut i = 0;
        for c in &self.capsules {
            for (id, o) in &self.obstacles {
                Self::distance(chain, frames, c, id, o, &mut out[i]);
                i += 1;
            }
        }
    }
}

/// Measured distances carried from the configuration they were measured at to the
/// configuration being integrated, to first order: `d(q) = d_m + n . (p(q) - p_m)`, `p(q)` the
/// world position of the measured closest point (`point_on_link_local`, fixed on its link) at
/// `q` and `p_m` the same point at the measured configuration.
///
/// This is the latency compensation of the online loop: a measurement describes the robot as
/// it was a few tens of milliseconds ago (sampling, transport, tracking lag), while the
/// integrator is ahead of it. The measured distance, normal and point stay the simulator's
/// (a link's real geometry, not a model); only their change over that interval comes from the
/// kinematic chain. `p_m` is the chain's own position of the point at the measured joint
/// positions when they are known (so that a model-to-world offset cancels), else the
/// measured world point.
///
/// # Examples
/// ```
/// use cdmp::coupling::{LinkDistance, LinkDistanceSource, PredictedLinkDistances};
/// use cdmp::kinematics::{Chain, ChainSpec, RobotModel};
/// let urdf = r#"<robot name="arm">
///   <link name="root_link"/><link name="a"/><link name="b"/>
///   <joint name="j1" type="revolute"><parent link="root_link"/><child link="a"/>
///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
///   <joint name="j2" type="revolute"><origin xyz="0.3 0 0"/><parent link="a"/><child link="b"/>
///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
/// </robot>"#;
/// let model = RobotModel::from_urdf_str(urdf, "arm").unwrap();
/// let names = ["j1", "j2"].map(String::from).to_vec();
/// let chain = Chain::new(&model, &ChainSpec::new(names, Default::default(), [0.0; 3], 0.0)).unwrap();
/// // measured at q = 0: a wall 2 cm beyond the point 0.2 m along link b, normal towards -y
/// let q_measured = [0.0, 0.0];
/// let measured = vec![LinkDistance {
///     link_name: "b".into(),
///     distance: 0.02,
///     point_on_link: [0.5, 0.0, 0.0],
///     point_on_link_local: [0.2, 0.0, 0.0],
///     normal: [0.0, -1.0, 0.0],
///     ..Default::default()
/// }];
/// let mut source = PredictedLinkDistances::new(&chain, measured, Some(&q_measured));
/// let mut out = Vec::new();
/// // at the measured configuration the prediction is the measurement
/// source.link_distances(&chain, &chain.forward(&q_measured).unwrap(), &mut out);
/// assert!((out[0].distance - 0.02).abs() < 1e-12);
/// // j2 turned by 0.05 rad: the point moved 0.2 * sin(0.05) m towards the wall
/// source.link_distances(&chain, &chain.forward(&[0.0, 0.05]).unwrap(), &mut out);
/// assert!((out[0].distance - (0.02 - 0.2 * 0.05f64.sin())).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, Default)]
pub struct PredictedLinkDistances {
    measured: Vec<LinkDistance>,
    /// Per measurement: its link and the world position of its point at the measured state
    /// (`None`: unknown link, skipped).
    anchors: Vec<Option<(LinkId, Point3<f64>)>>,
}

impl PredictedLinkDistances {
    /// The measurements `measured`, taken at joint positions `q_measured` (`None` or a wrong
    /// length: anchored at the measured world points). Entries naming links outside `chain`
    /// are passed through unchanged.
    pub fn new(chain: &Chain, measured: Vec<LinkDistance>, q_measured: Option<&[f64]>) -> Self {
        let frames = q_measured.and_then(|q| {
            if q.len() == chain.n_dofs() && q.iter().all(|v| v.is_finite()) {
                chain.forward(q).ok()
            } else {
                None
            }
        });
        let anchors = measured
            .iter()
            .map(|d| {
                let link = chain.link(&d.link_name).ok()?;
                let local = Point3::from(d.point_on_link_local);
                let p = match &frames {
                    Some(f) => chain.point_position(f, link, &local),
                    None => Point3::from(d.point_on_link),
                };
                p.coords.iter().all(|v| v.is_finite()).then_some((link, p))
            })
            .collect();
        Self { measured, anchors }
    }

    /// The measurements as received.
    pub fn measured(&self) -> &[LinkDistance] {
        &self.measured
    }
}

impl LinkDistanceSource for PredictedLinkDistances {
    fn link_distances(&mut self, chain: &Chain, frames: &Frames, out: &mut Vec<LinkDistance>) {
        out.clone_from(&self.measured);
        for (d, anchor) in out.iter_mut().zip(&self.anchors) {
            let Some((link, p_m)) = anchor else {
                continue;
            };
            let local = Point3::from(d.point_on_link_local);
            let p = chain.point_position(frames, *link, &local);
            let n = nalgebra::Vector3::from(d.normal);
            let moved = n.dot(&(p - p_m));
            if moved.is_finite() {
                d.distance += moved;
                d.point_on_link = p.coords.into();
            }
        }
    }
}
