//! Discrete DMPs in the form of Ijspeert et al. (2013), the paper's ref. [3]:
//!
//! ```text
//! tau dz = a_z (b_z (g - x) - z) + f(s) + C      transformation system (Eq. 13 / 21)
//! tau dx = z
//! tau ds = -a_s s                                canonical system      (Eq. 18 / 26)
//! tau dg = a_g (g0 - g)                          goal system           (Eq. 14 / 22)
//! f(s)   = sum_j psi_j(s) w_j / sum_j psi_j(s) * s * k,   psi_j = exp(-h_j (s - c_j)^2)
//! ```
//!
//! with `k = (g - x0) / A` (A the demonstrated amplitude `g_demo - x0_demo`, so that the weights are
//! in the units of the forcing term and Eq. 16's `(g - y0)` scaling is kept) or `k = 1` when the
//! demonstration starts where it ends (the degenerate case of `(g - y0)` scaling, see
//! [`ForcingScaling`]). One canonical system drives all degrees of freedom.
//!
//! `x` is the DMP state: the joint position `y` for a plain DMP, the exogenous state `xi` of
//! [`crate::bounded`] for a CDMP. The same integrator ([`Integrator`]) serves both; the bound is a
//! wrapper at its input (start, goal, demonstration) and output (Eq. 27-29).

mod basis;
mod imitation;
mod integrator;
mod phase;
mod primitive;
mod rollout;
mod trajectory;

pub use basis::Basis;
pub use imitation::{Demonstration, ImitationReport, Regression};
pub use integrator::{Integrator, StepOutput};
pub use phase::{PhaseTable, MAX_TABLE_STEPS};
pub use primitive::{Primitive, RolloutOptions, Space};
pub use trajectory::Trajectory;

use serde::{Deserialize, Serialize};

use crate::bounded::BoundaryPolicy;
use crate::error::{CdmpError, Result};

/// How the forcing term scales with the distance between start and goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ForcingScaling {
    /// `k = (g - x0) / (g_demo - x0_demo)` (Ijspeert 2013, Eq. 16): the motion is rescaled with
    /// the goal. A DoF whose demonstration starts where it ends (|amplitude| below
    /// [`DmpConfig::min_amplitude`]) falls back to [`ForcingScaling::Fixed`]; the imitation report
    /// lists those DoFs.
    #[default]
    GoalMinusStart,
    /// `k = 1`: the forcing term keeps its demonstrated size whatever the goal (for motions that
    /// return to their start, or to avoid mirrored shapes when the goal crosses the start).
    Fixed,
}

/// Per-DoF forcing scaling actually in use (after the degenerate-amplitude fallback).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum DofScaling {
    /// `k = (g - x0) / amplitude`.
    Amplitude {
        /// Demonstrated `g - x0` in DMP space.
        amplitude: f64,
    },
    /// `k = 1`.
    Fixed,
}

impl DofScaling {
    /// The factor `k` for the current goal `g` and start `x0` (DMP space).
    #[inline]
    pub fn factor(&self, g: f64, x0: f64) -> f64 {
        match *self {
            DofScaling::Amplitude { amplitude } => (g - x0) / amplitude,
            DofScaling::Fixed => 1.0,
        }
    }
}

/// Parameters of a DMP. Defaults are those of Ijspeert et al. 2013.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DmpConfig {
    /// Number of basis functions per DoF (`p` of Eq. 16).
    pub n_basis: usize,
    /// Spring constant `a_z` (25).
    pub alpha_z: f64,
    /// Damping ratio term `b_z` (`a_z / 4`, critical damping).
    pub beta_z: f64,
    /// Goal system gain `a_g` (`a_z / 2`).
    pub alpha_g: f64,
    /// Canonical system gain `a_s` (`a_z / 3`).
    pub alpha_s: f64,
    /// Width factor of the basis functions: `h_j = width_factor / (c_{j+1} - c_j)^2`.
    pub width_factor: f64,
    /// Forcing-term scaling with the goal.
    pub scaling: ForcingScaling,
    /// Smallest demonstrated |g - x0| (DMP space) for which `GoalMinusStart` scaling is used.
    pub min_amplitude: f64,
    /// Regression used by imitation.
    pub regression: Regression,
    /// What to do with starts, goals and demonstration samples on or beyond a CDMP limit.
    pub boundary: BoundaryPolicy,
}

impl Default for DmpConfig {
    fn default() -> Self {
        let alpha_z = 25.0;
        Self {
            n_basis: 50,
            alpha_z,
            beta_z: alpha_z / 4.0,
            alpha_g: alpha_z / 2.0,
            alpha_s: alpha_z / 3.0,
            width_factor: 1.0,
            scaling: ForcingScaling::GoalMinusStart,
            min_amplitude: 1e-6,
            regression: Regression::default(),
            boundary: BoundaryPolicy::Reject,
        }
    }
}

impl DmpConfig {
    /// Defaults with `n_basis` basis functions.
    pub fn with_basis(n_basis: usize) -> Self {
        Self {
            n_basis,
            ..Self::default()
        }
    }

    /// Checks every parameter; names the first one that is wrong.
    pub fn validate(&self) -> Result<()> {
        if self.n_basis == 0 || self.n_basis > 10_000 {
            return Err(CdmpError::InvalidParameter {
                field: "dmp.n_basis".into(),
                value: self.n_basis as f64,
                reason: "must be in 1..=10000".into(),
            });
        }
        for (field, v) in [
            ("dmp.alpha_z", self.alpha_z),
            ("dmp.beta_z", self.beta_z),
            ("dmp.alpha_g", self.alpha_g),
            ("dmp.alpha_s", self.alpha_s),
            ("dmp.width_factor", self.width_factor),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CdmpError::InvalidParameter {
                    field: field.into(),
                    value: v,
                    reason: "must be finite and > 0".into(),
                });
            }
        }
        if let Some(j) =
            Basis::new(self.n_basis, self.alpha_s, self.width_factor).degenerate_kernel()
        {
            return Err(CdmpError::InvalidParameter {
                field: "dmp.alpha_s".into(),
                value: self.alpha_s,
                reason: format!(
                    "with n_basis = {} and width_factor = {}, basis function {j} is degenerate in \
                     floating point (its centre exp(-alpha_s j / (n_basis - 1)) underflows or \
                     coincides with its neighbour): use alpha_s <= 700 or fewer basis functions",
                    self.n_basis, self.width_factor
                ),
            });
        }
        if !(self.min_amplitude.is_finite() && self.min_amplitude >= 0.0) {
            return Err(CdmpError::InvalidParameter {
                field: "dmp.min_amplitude".into(),
                value: self.min_amplitude,
                reason: "must be finite and >= 0".into(),
            });
        }
        self.regression.validate()?;
        self.boundary.validate()
    }
}
