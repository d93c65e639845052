//! The splice lead: how far ahead of the planning instant a continuing motion, an online
//! segment or a stopping ramp starts. A trajectory must reach the controller before that
//! instant: one that arrives later is sampled at its arrival, past the splice, where it has
//! already diverged from the reference being followed (a velocity step at the controller).
//!
//! Every motion that takes over from a running reference repeats it up to the handover (a plan
//! that preempts a moving arm, a stop, every online segment after the last): a controller that
//! receives it before the handover follows the same reference, and one that receives it up to
//! the lead late still does. (A longer lead *without* that repetition makes the controller
//! blend its own path towards the far first point: measured in preempt.sh, thousands of steps.)
//!
//! The lead is `plan.lead_s` plus twice the largest recent delivery delay of `/joint_states`
//! (its stamp on the node's clock to its handling here: the other process's scheduling, DDS and
//! this node's scheduling, the same path a trajectory takes back), at most `plan.lead_max_s`.
//! The delay peak decays with a half-life of [`DELAY_HALF_LIFE_S`]: a burst of load lengthens
//! the lead for a while, a quiet machine brings it back to `plan.lead_s`. Only stamps on the
//! node's clock count (within 1 s of their arrival; another machine's clock is not compared).

use std::time::{Duration, Instant};

use super::NodeState;

/// Half-life of the delay peak [s].
pub const DELAY_HALF_LIFE_S: f64 = 10.0;

/// Factor on the delay peak in the lead.
const DELAY_FACTOR: f64 = 2.0;

/// The largest recent delivery delay, decaying.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DelayPeak {
    peak_s: f64,
    at: Option<Instant>,
}

impl DelayPeak {
    /// The peak at `now` (decayed since it was set).
    pub fn at(&self, now: Instant) -> f64 {
        match self.at {
            None => 0.0,
            Some(t) => {
                let age = now.saturating_duration_since(t).as_secs_f64();
                self.peak_s * 0.5f64.powf(age / DELAY_HALF_LIFE_S)
            }
        }
    }
    /// Takes one observed delay [s] (negative or non-finite ones are ignored).
    pub fn observe(&mut self, delay_s: f64, now: Instant) {
        if !delay_s.is_finite() || delay_s <= 0.0 {
            return;
        }
        if delay_s >= self.at(now) {
            self.peak_s = delay_s;
            self.at = Some(now);
        }
    }
}

impl NodeState {
    /// The lead at `now` [s] (see the module docs).
    pub(super) fn lead_s(&self, now: Instant) -> f64 {
        let p = &self.cfg.plan;
        let max = p.lead_max_s.max(p.lead_s);
        (p.lead_s + DELAY_FACTOR * self.delay.at(now)).min(max)
    }
    /// [`Self::lead_s`] as a duration.
    pub(super) fn lead(&self, now: Instant) -> Duration {
        Duration::from_secs_f64(self.lead_s(now))
    }
    /// Records the delivery delay of a measured sample stamped `measured_at` (node clock),
    /// handled at `now`.
    pub(super) fn observe_delay(&mut self, measured_at: Instant, now: Instant) {
        if let Some(d) = now.checked_duration_since(measured_at) {
            self.delay.observe(d.as_secs_f64(), now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_keeps_the_largest_delay_and_halves_every_half_life() {
        let t0 = Instant::now();
        let mut p = DelayPeak::default();
        assert_eq!(p.at(t0), 0.0);
        p.observe(0.04, t0);
        p.observe(0.01, t0);
        p.observe(-1.0, t0);
        p.observe(f64::NAN, t0);
        assert_eq!(p.at(t0), 0.04);
        let later = t0 + Duration::from_secs_f64(DELAY_HALF_LIFE_S);
        assert!((p.at(later) - 0.02).abs() < 1e-12);
        // a smaller delay than the decayed peak leaves it; a larger one replaces it
        p.observe(0.015, later);
        assert!((p.at(later) - 0.02).abs() < 1e-12);
        p.observe(0.03, later);
        assert_eq!(p.at(later), 0.03);
    }
}
