//! Potential fields as free functions: Cartesian accelerations of a point [m/s^2].
//!
//! * The constant field of the reaching task (paper IV-B): a constant acceleration along the
//!   obstacle normal while the link is within an influence distance of the obstacle.
//! * The piecewise board field of Eq. 30-31 for the end effector.
//! * A spherical repulsor.
//!
//! Every function returns finite values for every input (non-finite input gives 0); the
//! `1/dz` singularities of Eq. 30 are evaluated at `max(dz, min_gap)` and the result is capped
//! at `max_acceleration`.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A scalar potential of the signed link-obstacle distance: the magnitude [m/s^2] of the
/// acceleration pushing the link point along the normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum DistancePotential {
    /// `strength` while `distance < influence`, 0 beyond (the reaching task's field).
    Constant {
        /// Acceleration [m/s^2].
        strength: f64,
        /// Influence distance [m].
        influence: f64,
    },
    /// `strength (1 - distance / influence)` while `distance < influence` (grows through
    /// contact), 0 beyond.
    Linear {
        /// Acceleration at contact [m/s^2].
        strength: f64,
        /// Influence distance [m], `> 0`.
        influence: f64,
    },
}

impl DistancePotential {
    /// Magnitude [m/s^2] for the signed `distance` [m]; 0 for non-finite input.
    pub fn magnitude(&self, distance: f64) -> f64 {
        match *self {
            DistancePotential::Constant {
                strength,
                influence,
            } => constant_field(distance, influence, strength),
            DistancePotential::Linear {
                strength,
                influence,
            } => {
                if !(distance.is_finite() && influence > 0.0) || distance >= influence {
                    0.0
                } else {
                    finite_or_zero(strength * (1.0 - distance / influence))
                }
            }
        }
    }

    /// The influence distance [m]: the potential is 0 at and beyond it.
    pub fn influence(&self) -> f64 {
        match *self {
            DistancePotential::Constant { influence, .. }
            | DistancePotential::Linear { influence, .. } => influence,
        }
    }

    /// The same potential with its strength multiplied by `factor`.
    pub fn scaled(&self, factor: f64) -> Self {
        match *self {
            DistancePotential::Constant {
                strength,
                influence,
            } => DistancePotential::Constant {
                strength: strength * factor,
                influence,
            },
            DistancePotential::Linear {
                strength,
                influence,
            } => DistancePotential::Linear {
                strength: strength * factor,
                influence,
            },
        }
    }
}

#[inline]
fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

#[inline]
fn finite_vec(v: Vector3<f64>) -> Vector3<f64> {
    if v.iter().all(|x| x.is_finite()) {
        v
    } else {
        Vector3::zeros()
    }
}

/// The constant field: `strength` [m/s^2] when the signed `distance` [m] is below `influence`
/// [m], else 0 (0 for non-finite input).
///
/// # Examples
/// ```
/// use cdmp::coupling::constant_field;
/// assert_eq!(constant_field(-0.01, 0.02, 5.0), 5.0);
/// assert_eq!(constant_field(0.05, 0.02, 5.0), 0.0);
/// assert_eq!(constant_field(f64::NAN, 0.02, 5.0), 0.0);
/// ```
pub fn constant_field(distance: f64, influence: f64, strength: f64) -> f64 {
    if distance.is_finite() && distance < influence {
        finite_or_zero(strength)
    } else {
        0.0
    }
}

/// A sphere that repels a point: `strength (1/d - 1/influence) / d` along the outward
/// direction, `d` the distance [m] from the sphere surface, for `d < influence`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SphereRepulsor {
    /// Centre [m, world].
    pub centre: [f64; 3],
    /// Radius [m].
    pub radius: f64,
    /// Influence distance from the surface [m], `> 0`.
    pub influence: f64,
    /// Strength [m^2/s^2].
    pub strength: f64,
    /// Smallest surface distance used in the formula [m] (inside the sphere acts as at it).
    pub min_gap: f64,
}

/// Acceleration [m/s^2] of the point `p` [m] repelled by `s`; finite, 0 outside the influence.
pub fn sphere_repulsion(p: &Vector3<f64>, s: &SphereRepulsor) -> Vector3<f64> {
    let c = Vector3::from(s.centre);
    let r = p - c;
    let dist_c = r.norm();
    if !dist_c.is_finite() || s.influence.is_nan() || s.influence <= 0.0 {
        return Vector3::zeros();
    }
    let d = dist_c - s.radius;
    if d >= s.influence {
        return Vector3::zeros();
    }
    let dir = if dist_c > 1e-12 {
        r / dist_c
    } else {
        Vector3::z()
    };
    let de = d.max(s.min_gap.max(1e-6));
    finite_vec(dir * (s.strength * (1.0 / de - 1.0 / s.influence) / de))
}

/// The board field of Eq. 30-31, for a board whose lower horizontal surface is at height
/// `surface_z` and which covers the side `side * (y - edge_y) > 0` of its vertical edge at
/// `y = edge_y` (world frame, [m]).
///
/// * Below the board (`z < surface_z`, on the covered side), Eq. 30:
///   horizontally `beta_y dy / dz` towards the edge, vertically `beta_z / dz` downwards, away
///   from the surface, with `dy = |y - edge_y|`, `dz = surface_z - z`.
/// * Elsewhere, Eq. 31: `alpha sqrt(|dz|)` vertically towards the goal height, `dz = goal_z - z`.
///
/// The paper does not fix the directions; these are the ones that make a point under the board
/// escape past its edge and then settle to the goal height. `dz` is floored at `min_gap` and
/// the norm of the result capped at `max_acceleration`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoardField {
    /// Height of the board's lower surface [m].
    pub surface_z: f64,
    /// Position of the vertical edge along y [m].
    pub edge_y: f64,
    /// `+1` if the board extends towards +y from its edge, `-1` towards -y.
    pub side: f64,
    /// Goal height [m] of Eq. 31.
    pub goal_z: f64,
    /// `beta_y` [m/s^2].
    pub beta_y: f64,
    /// `beta_z` [m^2/s^2].
    pub beta_z: f64,
    /// `alpha` [m^0.5/s^2].
    pub alpha: f64,
    /// Floor on `dz` [m], `> 0`.
    pub min_gap: f64,
    /// Cap on the norm of the acceleration [m/s^2].
    pub max_acceleration: f64,
}

/// The region of [`BoardField`] a point is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoardRegion {
    /// Under the board (Eq. 30).
    Below,
    /// Out of the region framed by the edge and the surface (Eq. 31).
    Outside,
}

impl BoardField {
    /// Region of the point `p` [m].
    pub fn region(&self, p: &Vector3<f64>) -> BoardRegion {
        let side = if self.side >= 0.0 { 1.0 } else { -1.0 };
        if p.z < self.surface_z && side * (p.y - self.edge_y) > 0.0 {
            BoardRegion::Below
        } else {
            BoardRegion::Outside
        }
    }
}

/// Acceleration [m/s^2] of the point `p` [m] in the board field `b` (Eq. 30-31); finite.
pub fn board_field(p: &Vector3<f64>, b: &BoardField) -> Vector3<f64> {
    if !p.iter().all(|v| v.is_finite()) {
        return Vector3::zeros();
    }
    let side = if b.side >= 0.0 { 1.0 } else { -1.0 };
    let gap = b.min_gap.max(1e-9);
    let acc = match b.region(p) {
        BoardRegion::Below => {
            let dz = (b.surface_z - p.z).max(gap);
            let dy = (p.y - b.edge_y).abs();
            Vector3::new(0.0, -side * b.beta_y * dy / dz, -b.beta_z / dz)
        }
        BoardRegion::Outside => {
            let dz = b.goal_z - p.z;
            Vector3::new(0.0, 0.0, b.alpha * dz.signum() * dz.abs().sqrt())
        }
    };
    let acc = finite_vec(acc);
    let n = acc.norm();
    if b.max_acceleration.is_finite() && b.max_acceleration >= 0.0 && n > b.max_acceleration {
        acc * (b.max_acceleration / n)
    } else {
        acc
    }
}

/// A Cartesian field acting on the end effector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CartesianField {
    /// The board field of Eq. 30-31.
    Board(BoardField),
    /// A spherical repulsor.
    Sphere(SphereRepulsor),
    /// A constant acceleration [m/s^2, world].
    Constant {
        /// The acceleration [m/s^2].
        acceleration: [f64; 3],
    },
}

impl CartesianField {
    /// Acceleration [m/s^2] at the point `p` [m]; finite.
    pub fn acceleration(&self, p: &Vector3<f64>) -> Vector3<f64> {
        match self {
            CartesianField::Board(b) => board_field(p, b),
            CartesianField::Sphere(s) => sphere_repulsion(p, s),
            CartesianField::Constant { acceleration } => finite_vec(Vector3::from(*acceleration)),
        }
    }
}
