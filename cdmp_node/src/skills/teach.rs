//! Teaching: a `TeachSkill` request (or the last recording) -> [`cdmp::demo::teach`] -> a library
//! skill; and the kinesthetic recorder of `~/record_demonstration` (the node's joints from
//! `/joint_states` between two `SetBool` calls).

use std::time::Instant;

use cdmp::demo::{JointDemonstration, Teaching};
use cdmp::DmpConfig;

use super::library::{check_name, Library, SkillFile, FORMAT};
use super::msgs::{TeachSkillRequest, TeachSkillResponse};
use crate::ros::msgs::{JointState, JointTrajectory};

/// The most samples a recording keeps (10 minutes at 100 Hz); later samples are dropped and
/// counted.
const MAX_RECORDED: usize = 60_000;

/// A demonstration from a `JointTrajectory` (times from `time_from_start`).
pub fn from_trajectory(t: &JointTrajectory) -> JointDemonstration {
    JointDemonstration {
        joint_names: t.joint_names.clone(),
        times: t
            .points
            .iter()
            .map(|p| f64::from(p.time_from_start.sec) + 1e-9 * f64::from(p.time_from_start.nanosec))
            .collect(),
        positions: t.points.iter().map(|p| p.positions.clone()).collect(),
        velocities: t.points.iter().map(|p| p.velocities.clone()).collect(),
        accelerations: t.points.iter().map(|p| p.accelerations.clone()).collect(),
    }
}

/// What the robot gives teaching.
pub struct Robot<'a> {
    /// The node's joints.
    pub joints: &'a [String],
    /// The active limits.
    pub limits: &'a cdmp::Limits,
    /// The measured positions (what the joints the demonstration does not name hold).
    pub measured: &'a [f64],
    /// Pull-inside margin (fraction of the half range).
    pub margin: f64,
    /// Basis functions per joint when the request gives 0.
    pub n_basis: usize,
}

/// Teaches `req` (its demonstration, or `recorded` when it has no points) into `lib`: the reply,
/// and nothing stored on any refusal.
pub fn teach(
    req: &TeachSkillRequest,
    recorded: Option<&JointDemonstration>,
    robot: &Robot<'_>,
    lib: &mut Library,
) -> TeachSkillResponse {
    let refuse = |message: String| TeachSkillResponse {
        success: false,
        message,
        ..Default::default()
    };
    if let Err(e) = check_name(&req.name) {
        return refuse(e);
    }
    if !req.overwrite && lib.get(&req.name).is_some() {
        return refuse(format!(
            "name = '{}': a skill of that name exists (set overwrite to replace it)",
            req.name
        ));
    }
    let given;
    let demo =
        if req.demonstration.points.is_empty() {
            match recorded {
                Some(d) => d,
                None => return refuse(
                    "demonstration.points = 0 entries: no demonstration given and none recorded \
                     (~/record_demonstration true, move the robot, false)"
                        .into(),
                ),
            }
        } else {
            given = from_trajectory(&req.demonstration);
            &given
        };
    let n_basis = if req.n_basis == 0 {
        robot.n_basis
    } else {
        req.n_basis as usize
    };
    if !(2..=1000).contains(&n_basis) {
        return refuse(format!("n_basis = {n_basis}: must be in [2, 1000]"));
    }
    let dmp = DmpConfig::with_basis(n_basis);
    let taught = match cdmp::demo::teach(
        demo,
        &Teaching {
            joints: robot.joints,
            limits: robot.limits,
            hold: robot.measured,
            margin: robot.margin,
            dmp: &dmp,
        },
    ) {
        Ok(t) => t,
        Err(r) => return refuse(format!("rejected: {r}")),
    };
    let pulled = taught.pulled.len();
    let file = SkillFile {
        format: FORMAT.into(),
        version: 1,
        name: req.name.clone(),
        source: "demonstration".into(),
        joint_names: robot.joints.to_vec(),
        moved_joints: taught.moved.clone(),
        duration_s: taught.duration_s,
        rmse_rad: taught.rmse_rad,
        pulled_samples: pulled,
        primitive: taught.primitive,
    };
    match lib.store(file, req.overwrite) {
        Ok(path) => {
            let mut message = format!(
                "taught '{}': {} samples over {:.3} s of {}, imitation RMSE {:.2e} rad",
                req.name,
                demo.times.len(),
                taught.duration_s,
                taught.moved.join(", "),
                taught.rmse_rad
            );
            if let Some(p) = taught.pulled.first() {
                message.push_str(&format!(
                    "; {pulled} samples pulled inside the limits by the margin (first: sample {} \
                     {} = {} -> {})",
                    p.sample, p.joint, p.value, p.used
                ));
            }
            TeachSkillResponse {
                success: true,
                message,
                rmse_rad: taught.rmse_rad,
                skill_file: path.display().to_string(),
            }
        }
        Err(e) => refuse(format!("{e:#}")),
    }
}

/// The kinesthetic recorder: the node's joints from `/joint_states` while on, timed by their
/// header stamps (the instants the robot measured them) when every sample has one, else by
/// their arrival here (which carries the scheduling and transport jitter into the
/// demonstration's derivatives).
#[derive(Debug, Default)]
pub struct Recorder {
    started: Option<Instant>,
    /// The first recorded sample's stamp [ns] (`None`: timed by arrival).
    stamp0_ns: Option<i64>,
    times: Vec<f64>,
    positions: Vec<Vec<f64>>,
    dropped: usize,
    /// The last finished recording.
    pub last: Option<JointDemonstration>,
}

impl Recorder {
    /// Whether it is recording.
    pub fn on(&self) -> bool {
        self.started.is_some()
    }

    /// Starts a recording (a running one restarts).
    pub fn start(&mut self, now: Instant) -> String {
        self.started = Some(now);
        self.stamp0_ns = None;
        self.times.clear();
        self.positions.clear();
        self.dropped = 0;
        "recording the node's joints from /joint_states".into()
    }

    /// A measured state: recorded (the node's joints, by name) while on.
    pub fn on_joint_state(&mut self, msg: &JointState, joints: &[String], now: Instant) {
        let Some(t0) = self.started else {
            return;
        };
        let mut row = Vec::with_capacity(joints.len());
        for j in joints {
            match msg.name.iter().position(|n| n == j) {
                Some(k) if k < msg.position.len() && msg.position[k].is_finite() => {
                    row.push(msg.position[k])
                }
                _ => return,
            }
        }
        if self.times.len() >= MAX_RECORDED {
            self.dropped += 1;
            return;
        }
        let stamp =
            i64::from(msg.header.stamp.sec) * 1_000_000_000 + i64::from(msg.header.stamp.nanosec);
        if self.times.is_empty() {
            self.stamp0_ns = (stamp > 0).then_some(stamp);
        }
        let t = match self.stamp0_ns {
            // a sample without a stamp in a stamped recording is skipped
            Some(s0) if stamp > 0 => (stamp - s0) as f64 * 1e-9,
            Some(_) => return,
            None => now.duration_since(t0).as_secs_f64(),
        };
        if self.times.last().is_some_and(|&last| t <= last) {
            return;
        }
        self.times.push(t);
        self.positions.push(row);
    }

    /// Stops the recording: it becomes [`Recorder::last`]; the reply says how many samples and
    /// seconds (or that nothing was recorded).
    pub fn stop(&mut self, joints: &[String]) -> (bool, String) {
        if self.started.take().is_none() {
            return (false, "not recording (call with data = true first)".into());
        }
        let n = self.times.len();
        let secs =
            self.times.last().copied().unwrap_or(0.0) - self.times.first().copied().unwrap_or(0.0);
        if n < 3 {
            return (
                false,
                format!("recorded {n} samples: a demonstration needs at least 3 (is /joint_states published?)"),
            );
        }
        let t0 = self.times[0];
        self.last = Some(JointDemonstration {
            joint_names: joints.to_vec(),
            times: self.times.iter().map(|t| t - t0).collect(),
            positions: std::mem::take(&mut self.positions),
            velocities: Vec::new(),
            accelerations: Vec::new(),
        });
        self.times.clear();
        let mut msg = format!("recorded {n} samples over {secs:.3} s");
        if self.dropped > 0 {
            msg.push_str(&format!(
                " ({} later samples dropped: at most {MAX_RECORDED})",
                self.dropped
            ));
        }
        (true, msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::JointTrajectoryPoint;
    use std::time::Duration;

    fn joints() -> Vec<String> {
        vec!["a".into(), "b".into()]
    }

    fn traj(n: usize) -> JointTrajectory {
        JointTrajectory {
            joint_names: vec!["b".into()],
            points: (0..n)
                .map(|k| {
                    let t = k as f64 * 0.02;
                    JointTrajectoryPoint {
                        positions: vec![0.2 + 0.5 * t * t],
                        time_from_start: crate::ros::msgs::Duration {
                            sec: t.floor() as i32,
                            nanosec: ((t - t.floor()) * 1e9).round() as u32,
                        },
                        ..Default::default()
                    }
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn a_request_is_taught_or_refused_with_nothing_stored() {
        let dir = tempfile::tempdir().unwrap();
        let (mut lib, _) = Library::load(dir.path()).unwrap();
        let l = cdmp::Limits::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
        let j = joints();
        let robot = Robot {
            joints: &j,
            limits: &l,
            measured: &[0.3, 0.0],
            margin: 1e-3,
            n_basis: 20,
        };
        let mut req = TeachSkillRequest {
            name: "lift".into(),
            demonstration: traj(51),
            ..Default::default()
        };
        let r = teach(&req, None, &robot, &mut lib);
        assert!(r.success, "{}", r.message);
        assert!(r.rmse_rad < 0.01 && r.skill_file.ends_with("lift.json"));
        // the same name again without overwrite: refused
        let r = teach(&req, None, &robot, &mut lib);
        assert!(
            !r.success && r.message.contains("overwrite"),
            "{}",
            r.message
        );
        // a malformed demonstration: refused naming the sample, nothing stored
        req.name = "bad".into();
        req.demonstration.points[4].positions[0] = f64::NAN;
        let r = teach(&req, None, &robot, &mut lib);
        assert!(
            !r.success && r.message.contains("points[4].positions[0] (b) = NaN"),
            "{}",
            r.message
        );
        assert!(lib.get("bad").is_none() && !dir.path().join("bad.json").exists());
        req.name = "no way".into();
        assert!(!teach(&req, None, &robot, &mut lib).success);
        // no points and no recording
        req.name = "rec".into();
        req.demonstration.points.clear();
        let r = teach(&req, None, &robot, &mut lib);
        assert!(
            !r.success && r.message.contains("none recorded"),
            "{}",
            r.message
        );
        assert_eq!(lib.names(""), ["lift"]);
    }

    #[test]
    fn the_recorder_keeps_the_nodes_joints_by_name() {
        let mut rec = Recorder::default();
        let j = joints();
        let t0 = Instant::now();
        assert!(!rec.stop(&j).0);
        rec.start(t0);
        for k in 0..10 {
            let msg = JointState {
                name: vec!["b".into(), "x".into(), "a".into()],
                position: vec![k as f64, 9.0, -(k as f64)],
                ..Default::default()
            };
            rec.on_joint_state(&msg, &j, t0 + Duration::from_millis(10 * k));
        }
        // a state without joint a is skipped
        let partial = JointState {
            name: vec!["b".into()],
            position: vec![1.0],
            ..Default::default()
        };
        rec.on_joint_state(&partial, &j, t0 + Duration::from_millis(200));
        let (ok, msg) = rec.stop(&j);
        assert!(ok && msg.contains("10 samples over 0.090 s"), "{msg}");
        let d = rec.last.as_ref().unwrap();
        assert_eq!(d.positions[3], [-3.0, 3.0]);
        assert_eq!(d.times[0], 0.0);
        assert!(!rec.on());
    }

    #[test]
    fn stamped_samples_are_timed_by_their_stamps_not_their_arrival() {
        let mut rec = Recorder::default();
        let j = joints();
        let t0 = Instant::now();
        rec.start(t0);
        // measured every 10 ms, arriving in bursts (0, 0, 25, 25, 50, ... ms): the stamps rule
        for k in 0..12u32 {
            let mut msg = JointState {
                name: vec!["a".into(), "b".into()],
                position: vec![k as f64, 0.0],
                ..Default::default()
            };
            msg.header.stamp.sec = 100;
            msg.header.stamp.nanosec = 10_000_000 * k;
            rec.on_joint_state(&msg, &j, t0 + Duration::from_millis(25 * u64::from(k / 2)));
        }
        assert!(rec.stop(&j).0);
        let d = rec.last.as_ref().unwrap();
        assert_eq!(d.times.len(), 12);
        for (k, t) in d.times.iter().enumerate() {
            assert!((t - 0.01 * k as f64).abs() < 1e-9, "{k}: {t}");
        }
    }
}
