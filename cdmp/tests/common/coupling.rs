//! Helpers of the coupling tests.

use cdmp::CouplingInput;

/// The coupling input at positions `q` and velocities `dq` (t = 0, s = 1).
pub fn input<'a>(q: &'a [f64], dq: &'a [f64]) -> CouplingInput<'a> {
    CouplingInput {
        t: 0.0,
        s: 1.0,
        q,
        dq,
    }
}
