//! Closest points between a link model (segment or capsule) and a box obstacle.
//!
//! The signed distance of a point to a box is convex, and so is its restriction to a segment;
//! the closest (or deepest) point of the segment is found by golden-section search on it,
//! which is robust for every relative placement (parallel, crossing, inside).

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{CdmpError, Result};

/// A box obstacle: pose of its centre in the world and half extents along its own axes [m].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoxObstacle {
    /// World pose of the box centre.
    pub pose: Isometry3<f64>,
    /// Half extents along the box axes [m], each `> 0`.
    pub half_extents: Vector3<f64>,
}

/// Closest points between a link model and an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPoints {
    /// Signed distance [m]; negative inside (penetration depth).
    pub distance: f64,
    /// Closest point on the link surface [m, world].
    pub point_on_link: Point3<f64>,
    /// Closest point on the obstacle surface [m, world].
    pub point_on_obstacle: Point3<f64>,
    /// Unit normal from the obstacle towards the link [world].
    pub normal: Vector3<f64>,
}

impl BoxObstacle {
    /// Checked constructor.
    ///
    /// # Errors
    /// [`CdmpError::InvalidParameter`] for non-finite numbers or a half extent `<= 0`.
    pub fn new(pose: Isometry3<f64>, half_extents: Vector3<f64>) -> Result<Self> {
        for (i, &h) in half_extents.iter().enumerate() {
            if !(h.is_finite() && h > 0.0) {
                return Err(CdmpError::InvalidParameter {
                    field: format!("box.half_extents[{i}]"),
                    value: h,
                    reason: "must be finite and > 0".into(),
                });
            }
        }
        if pose
            .translation
            .vector
            .iter()
            .chain(pose.rotation.coords.iter())
            .any(|v| !v.is_finite())
        {
            return Err(CdmpError::InvalidParameter {
                field: "box.pose".into(),
                value: f64::NAN,
                reason: "must be finite".into(),
            });
        }
        Ok(Self { pose, half_extents })
    }

    /// Signed distance [m] of the world point `p` to the box (negative inside).
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        let local = self.pose.inverse_transform_point(p);
        sd_local(&local.coords, &self.half_extents)
    }

    /// Closest point on the box surface to the world point `p` and the unit normal from the box
    /// towards `p` (outward face normal when `p` is inside); with the signed distance.
    pub fn closest_to_point(&self, p: &Point3<f64>) -> (f64, Point3<f64>, Vector3<f64>) {
        let l = self.pose.inverse_transform_point(p).coords;
        let h = &self.half_extents;
        let d = sd_local(&l, h);
        let (surface, normal_local) = if d > 0.0 {
            let c = Vector3::new(
                l.x.clamp(-h.x, h.x),
                l.y.clamp(-h.y, h.y),
                l.z.clamp(-h.z, h.z),
            );
            let dir = l - c;
            let nrm = dir.norm();
            (c, if nrm > 0.0 { dir / nrm } else { Vector3::z() })
        } else {
            // inside: nearest face
            let gaps = Vector3::new(h.x - l.x.abs(), h.y - l.y.abs(), h.z - l.z.abs());
            let axis = gaps.imin();
            let mut c = l;
            let s = if l[axis] >= 0.0 { 1.0 } else { -1.0 };
            c[axis] = s * h[axis];
            let mut n = Vector3::zeros();
            n[axis] = s;
            (c, n)
        };
        (
            d,
            self.pose * Point3::from(surface),
            self.pose.rotation * normal_local,
        )
    }

    /// Closest points between the capsule of axis `a`-`b` [m, world] and radius `radius` [m]
    /// (0 for a segment) and the box.
    pub fn closest_to_capsule(
        &self,
        a: &Point3<f64>,
        b: &Point3<f64>,
        radius: f64,
    ) -> ClosestPoints {
        // search in the box frame: one transform of the end points, not one per evaluation
        let la = self.pose.inverse_transform_point(a).coords;
        let lb = self.pose.inverse_transform_point(b).coords;
        let h = self.half_extents;
        let f = |t: f64| sd_local(&la.lerp(&lb, t), &h);
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let g = 0.5 * (5.0f64.sqrt() - 1.0);
        let mut x1 = hi - g * (hi - lo);
        let mut x2 = lo + g * (hi - lo);
        let (mut f1, mut f2) = (f(x1), f(x2));
        for _ in 0..60 {
            if f1 <= f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - g * (hi - lo);
                f1 = f(x1);
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + g * (hi - lo);
                f2 = f(x2);
            }
        }
        // the minimum may sit at an end point
        let mut t = 0.5 * (lo + hi);
        let mut best = f(t);
        for cand in [0.0, 1.0] {
            let v = f(cand);
            if v < best {
                best = v;
                t = cand;
            }
        }
        let p: Point3<f64> = a.coords.lerp(&b.coords, t).into();
        let (d, on_box, normal) = self.closest_to_point(&p);
        ClosestPoints {
            distance: d - radius,
            point_on_link: p - normal * radius,
            point_on_obstacle: on_box,
            normal,
        }
    }
}

fn sd_local(l: &Vector3<f64>, h: &Vector3<f64>) -> f64 {
    let q = Vector3::new(l.x.abs() - h.x, l.y.abs() - h.y, l.z.abs() - h.z);
    let outside = Vector3::new(q.x.max(0.0), q.y.max(0.0), q.z.max(0.0)).norm();
    let inside = q.x.max(q.y).max(q.z).min(0.0);
    outside + inside
}
