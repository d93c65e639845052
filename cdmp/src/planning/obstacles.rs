//! The obstacle model: shapes in the world frame, as the coupling terms see them.
//!
//! One rule set for both sides of the system (node and simulator bridge), documented in
//! `config/README.md`: an obstacle is a CUBE, SPHERE or CYLINDER marker in an accepted frame;
//! a sphere's radius is half its largest scale, a cylinder's radius half the larger of its x/y
//! scales and its height its z scale; the link model sees spheres and cylinders as their
//! bounding boxes.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::kinematics::BoxObstacle;

/// Shape of an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Box with full side lengths [m].
    Box {
        /// Full side lengths along the obstacle's x, y, z [m].
        size: [f64; 3],
    },
    /// Sphere.
    Sphere {
        /// Radius [m].
        radius: f64,
    },
    /// Cylinder along the obstacle's z.
    Cylinder {
        /// Radius [m].
        radius: f64,
        /// Height [m].
        height: f64,
    },
}

impl Shape {
    /// A sphere from marker scales (diameters; the largest is used).
    pub fn sphere_from_scale(scale: [f64; 3]) -> Self {
        Self::Sphere {
            radius: 0.5 * scale[0].max(scale[1]).max(scale[2]),
        }
    }

    /// A cylinder from marker scales (x/y diameters, the larger is used; z height).
    pub fn cylinder_from_scale(scale: [f64; 3]) -> Self {
        Self::Cylinder {
            radius: 0.5 * scale[0].max(scale[1]),
            height: scale[2],
        }
    }

    /// Half extents of the shape's bounding box in its own frame [m].
    pub fn half_extents(&self) -> [f64; 3] {
        match *self {
            Shape::Box { size } => size.map(|v| 0.5 * v),
            Shape::Sphere { radius } => [radius; 3],
            Shape::Cylinder { radius, height } => [radius, radius, 0.5 * height],
        }
    }
}

/// An obstacle in the world frame (plain input of the coupling terms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// The shape.
    pub shape: Shape,
    /// Centre [m], world frame.
    pub position: [f64; 3],
    /// Orientation, unit quaternion `(x, y, z, w)`.
    pub orientation: [f64; 4],
}

impl Obstacle {
    /// The pose of the obstacle's frame in the world.
    pub fn pose(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.orientation;
        Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }

    /// The obstacle as a box for the link model (spheres and cylinders by their bounding boxes);
    /// `None` for a degenerate shape.
    pub fn bounding_box(&self) -> Option<BoxObstacle> {
        BoxObstacle::new(self.pose(), Vector3::from(self.shape.half_extents())).ok()
    }
}

/// The obstacles held by a planner, keyed by `"<ns>/<id>"`.
pub type Obstacles = BTreeMap<String, Obstacle>;

/// The obstacles as boxes for the link model, with their ids (degenerate ones left out).
pub fn obstacle_boxes(obstacles: &Obstacles) -> Vec<(String, BoxObstacle)> {
    obstacles
        .iter()
        .filter_map(|(id, o)| o.bounding_box().map(|b| (id.clone(), b)))
        .collect()
}
