//! A skill execution as the measured state sees it: progress (the phase, elapsed over the
//! motion's duration), the distance to the goal, and the end: arrived within
//! `skills.goal_tolerance_rad` after the motion's duration, or not within `skills.settle_s` more.

use std::time::Instant;

/// Where an execution stands after a measured state.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// Still moving: phase 0..1 and the largest joint distance to the goal [rad].
    Running {
        /// Phase, 0..1.
        progress: f64,
        /// Largest joint distance [rad].
        distance: f64,
    },
    /// Over.
    Done {
        /// Arrived within the tolerance.
        success: bool,
        /// Largest joint distance at the end [rad].
        final_error: f64,
        /// What happened.
        message: String,
    },
}

/// One execution toward a joint goal.
#[derive(Debug, Clone)]
pub struct Execution {
    /// The skill.
    pub skill: String,
    /// The joint goal (the node's joints).
    pub goal: Vec<f64>,
    /// The end-effector goal of a Cartesian execution [m].
    pub point: Option<[f64; 3]>,
    /// When the motion started.
    pub started: Instant,
    /// The motion's duration [s] (its last point).
    pub duration_s: f64,
    /// Points published.
    pub points: u32,
    /// Arrival tolerance [rad].
    pub tolerance: f64,
    /// How long after the duration the arm may take to arrive [s].
    pub settle_s: f64,
    /// The last measured positions.
    pub last: Option<Vec<f64>>,
}

impl Execution {
    /// The largest distance of `q` to the goal and its joint.
    pub fn distance(&self, q: &[f64]) -> (usize, f64) {
        q.iter()
            .zip(&self.goal)
            .map(|(a, b)| (a - b).abs())
            .enumerate()
            .fold((0, 0.0), |b, (j, d)| if d > b.1 { (j, d) } else { b })
    }

    /// A measured state `q` at `now`.
    pub fn on_state(&mut self, q: &[f64], now: Instant, names: &[String]) -> Progress {
        self.last = Some(q.to_vec());
        let elapsed = now.duration_since(self.started).as_secs_f64();
        let (j, distance) = self.distance(q);
        let progress = (elapsed / self.duration_s.max(1e-9)).clamp(0.0, 1.0);
        if elapsed >= self.duration_s && distance <= self.tolerance {
            return Progress::Done {
                success: true,
                final_error: distance,
                message: format!(
                    "arrived: largest joint error {distance:.2e} rad ({}) after {elapsed:.2} s",
                    names.get(j).map_or("?", String::as_str)
                ),
            };
        }
        if elapsed >= self.duration_s + self.settle_s {
            return Progress::Done {
                success: false,
                final_error: distance,
                message: format!(
                    "did not arrive: {} is {distance:.3e} rad from its goal (tolerance {} rad) \
                     {:.2} s after the motion's end",
                    names.get(j).map_or("?", String::as_str),
                    self.tolerance,
                    elapsed - self.duration_s
                ),
            };
        }
        Progress::Running { progress, distance }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn arrives_within_the_tolerance_or_reports_why_not() {
        let t0 = Instant::now();
        let names = vec!["a".to_string(), "b".to_string()];
        let mut e = Execution {
            skill: "s".into(),
            goal: vec![1.0, 2.0],
            point: None,
            started: t0,
            duration_s: 2.0,
            points: 10,
            tolerance: 0.01,
            settle_s: 1.0,
            last: None,
        };
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        match e.on_state(&[0.5, 2.0], at(1.0), &names) {
            Progress::Running { progress, distance } => {
                assert!((progress - 0.5).abs() < 1e-9 && (distance - 0.5).abs() < 1e-12)
            }
            other => panic!("{other:?}"),
        }
        // close enough, but before the motion's end: still running
        assert!(matches!(
            e.on_state(&[0.995, 2.0], at(1.5), &names),
            Progress::Running { .. }
        ));
        match e.on_state(&[0.995, 2.002], at(2.1), &names) {
            Progress::Done {
                success,
                final_error,
                ..
            } => {
                assert!(success && (final_error - 0.005).abs() < 1e-12)
            }
            other => panic!("{other:?}"),
        }
        // blocked: not there a settle time after the end
        match e.on_state(&[0.5, 2.0], at(3.2), &names) {
            Progress::Done {
                success, message, ..
            } => {
                assert!(
                    !success && message.contains("a is 5.000e-1 rad"),
                    "{message}"
                )
            }
            other => panic!("{other:?}"),
        }
    }
}
