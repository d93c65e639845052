//! Coupling terms: accelerations added to the transformation system (the `P` of Eq. 13 and the
//! `P_xi` of Eq. 21).
//!
//! A coupling term is given as a **joint-space acceleration** `ddq_c` [rad/s^2] (length `n_dofs`).
//! The integrator adds it to the acceleration of the DMP state: for a plain DMP
//! `ddy += ddq_c`; for a CDMP it is first mapped into exogenous space through the diagonal
//! Jacobian of Eq. 28, `ddxi += ddq_c / (d (1 - tanh^2 xi))`, with the guards of
//! [`crate::bounded`]. Potential fields in Cartesian space (Eq. 7, 12, 30-31) are mapped to joint
//! accelerations by the kinematics and then enter through this same interface.

/// What a coupling term sees at one integration step. All slices have length `n_dofs`.
#[derive(Debug, Clone, Copy)]
pub struct CouplingInput<'a> {
    /// Time since the start of the motion [s].
    pub t: f64,
    /// Phase of the canonical system, in (0, 1].
    pub s: f64,
    /// Joint positions [rad] (the bounded output for a CDMP).
    pub q: &'a [f64],
    /// Joint velocities [rad/s].
    pub dq: &'a [f64],
}

/// A coupling term: one method that writes joint accelerations.
///
/// Implementations must write every entry of `ddq` (length `n_dofs`). Non-finite values are
/// treated as zero by the integrator, so a faulty term cannot make the output NaN.
pub trait Coupling {
    /// Writes the coupling joint accelerations [rad/s^2] for `input` into `ddq`.
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]);
}

/// No coupling at all.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoCoupling;

impl Coupling for NoCoupling {
    fn joint_acceleration(&mut self, _input: &CouplingInput<'_>, ddq: &mut [f64]) {
        ddq.fill(0.0);
    }
}

/// A constant joint acceleration (tests, and a crude bias field).
#[derive(Debug, Clone, PartialEq)]
pub struct ConstantCoupling {
    ddq: Vec<f64>,
}

impl ConstantCoupling {
    /// Joint accelerations [rad/s^2], one per DoF. DoFs beyond its length get 0.
    pub fn new(ddq: Vec<f64>) -> Self {
        Self { ddq }
    }
}

impl Coupling for ConstantCoupling {
    fn joint_acceleration(&mut self, _input: &CouplingInput<'_>, ddq: &mut [f64]) {
        for (i, v) in ddq.iter_mut().enumerate() {
            *v = self.ddq.get(i).copied().unwrap_or(0.0);
        }
    }
}

/// Any closure `FnMut(&CouplingInput, &mut [f64])` is a coupling term.
impl<F> Coupling for F
where
    F: FnMut(&CouplingInput<'_>, &mut [f64]),
{
    fn joint_acceleration(&mut self, input: &CouplingInput<'_>, ddq: &mut [f64]) {
        self(input, ddq)
    }
}

mod link_distance;
mod obstacle;
mod potentials;

pub use link_distance::{
    LinkCapsule, LinkDistance, LinkDistanceSource, ModelLinkDistances, PredictedLinkDistances,
    SharedLinkDistances,
};
pub use obstacle::{end_effector_term, link_term, EndEffectorCoupling, LinkCoupling, SumCoupling};
pub use potentials::{
    board_field, constant_field, sphere_repulsion, BoardField, BoardRegion, CartesianField,
    DistancePotential, SphereRepulsor,
};
