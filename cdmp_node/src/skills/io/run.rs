//! Executions: a new action goal or `~/skill_goal` planned through the node's state, its
//! progress from the measured state, cancel, preemption, and the result.

use super::*;

impl Skills {
    pub(super) async fn on_new_goal(
        &mut self,
        h: NewGoalHandle<ExecuteSkillGoal>,
        state: &mut NodeState,
        now: Instant,
    ) -> Vec<Output> {
        let Some(goal) = self.action.get_new_goal(h.clone()) else {
            return Vec::new();
        };
        let accepted = match self.action.accept_goal(h).await {
            Ok(a) => a,
            Err(e) => {
                warn!("{}: accepting the goal failed: {e:?}", self.ep.execute);
                return Vec::new();
            }
        };
        let exec = match self.action.start_executing_goal(accepted).await {
            Ok(e) => e,
            Err(e) => {
                warn!("{}: starting the goal failed: {e:?}", self.ep.execute);
                return Vec::new();
            }
        };
        info!(
            "{}: skill '{}', {} joint goals, duration {} s",
            self.ep.execute,
            goal.skill,
            goal.goal.name.len(),
            goal.duration_s
        );
        match self.start(&goal, Some(exec.clone()), self.ep.execute, state, now) {
            Ok(out) => out,
            Err(message) => {
                warn!("{}: {message}", self.ep.execute);
                self.send_result(exec, GoalEndStatus::Aborted, failed(message.clone()));
                vec![rejected_status(self.ep.execute, message)]
            }
        }
    }

    pub(super) async fn on_cancel(
        &mut self,
        c: CancelHandle,
        state: &mut NodeState,
        now: Instant,
    ) -> Vec<Output> {
        let ours = self
            .active
            .as_ref()
            .and_then(|a| a.handle.clone())
            .filter(|h| c.contains_goal(&h.goal_id()));
        let ids: Vec<_> = ours.iter().map(|h| h.goal_id()).collect();
        if let Err(e) = self
            .action
            .respond_to_cancel_requests(&c, ids.into_iter())
            .await
        {
            warn!("{}: cancel reply failed: {e:?}", self.ep.execute);
        }
        if ours.is_none() {
            return Vec::new();
        }
        // the stop's status comes from this input: observe() leaves the execution to finish here
        let out = state.stop_motion(now, self.ep.execute, "execute_skill canceled");
        self.finish(
            false,
            "canceled: the motion ramps down to rest".into(),
            GoalEndStatus::Canceled,
        );
        out
    }

    /// Plans and starts `goal`; an execution already running is aborted (preempted).
    pub(super) fn start(
        &mut self,
        goal: &ExecuteSkillGoal,
        handle: Option<GoalHandle>,
        input: &'static str,
        state: &mut NodeState,
        now: Instant,
    ) -> Result<Vec<Output>, String> {
        let Some(skill) = self.library.get(&goal.skill).cloned() else {
            return Err(format!(
                "skill = '{}': no such skill in the library ({} skills)",
                goal.skill,
                self.library.names("").len()
            ));
        };
        if skill.joint_names != state.joint_names() {
            return Err(format!(
                "skill '{}' was taught for joints {:?}, the node has {:?}",
                goal.skill,
                skill.joint_names,
                state.joint_names()
            ));
        }
        let duration = if goal.duration_s == 0.0 {
            skill.duration_s
        } else {
            goal.duration_s
        };
        if !(duration.is_finite() && duration > 0.0 && duration <= 600.0) {
            return Err(format!(
                "duration_s = {}: must be finite, in (0, 600] s",
                crate::node::validate::F(goal.duration_s)
            ));
        }
        let measured = state.measured_positions(now).map_err(|r| r.reason)?;
        // the skill's goal for the joints it moves, the measured position for the others
        let base: Vec<f64> = state
            .joint_names()
            .iter()
            .enumerate()
            .map(|(i, j)| {
                if skill.moved_joints.contains(j) {
                    skill.primitive.goal()[i]
                } else {
                    measured[i]
                }
            })
            .collect();
        let use_point = goal.goal.name.is_empty() && !goal.goal_point.header.frame_id.is_empty();
        let (point, q_goal, note) = if use_point {
            let (p, q) = state
                .skill_point_goal(&goal.goal_point, now)
                .map_err(|r| r.reason)?;
            (
                Some(p),
                q,
                format!(
                    "; skill '{}' toward ({}, {}, {})",
                    goal.skill, p[0], p[1], p[2]
                ),
            )
        } else {
            let (q, n) = state
                .skill_joint_goal(&goal.goal, &base)
                .map_err(|r| r.reason)?;
            (None, q, format!("; skill '{}'{n}", goal.skill))
        };
        let planner = Box::new(cdmp::demo::SkillPlanner::new(skill.primitive.clone()));
        let skill_name = goal.skill.clone();
        if self.active.is_some() {
            self.finish(
                false,
                format!("preempted by a newer execution of '{skill_name}'"),
                GoalEndStatus::Aborted,
            );
        }
        let out = state.execute_planner(planner, q_goal.clone(), duration, input, note, now);
        let traj = out.iter().find_map(|o| match o {
            Output::Trajectory(t) => Some(t),
            _ => None,
        });
        let refused = out.iter().find_map(|o| match o {
            Output::Status(s) if s.level == Level::Error => Some(s.message.clone()),
            _ => None,
        });
        if let Some(m) = refused {
            if let Some(h) = handle {
                self.send_result(h, GoalEndStatus::Aborted, failed(m));
            }
            return Ok(out);
        }
        let (duration_s, points) = match traj {
            Some(t) => (
                t.points.last().map_or(duration, |p| {
                    f64::from(p.time_from_start.sec) + 1e-9 * f64::from(p.time_from_start.nanosec)
                }),
                t.points.len() as u32,
            ),
            None => (duration, 0), // online: streamed
        };
        self.active = Some(Active {
            handle,
            exec: Execution {
                skill: skill_name,
                goal: q_goal,
                point,
                started: now,
                duration_s,
                points,
                tolerance: self.cfg.goal_tolerance_rad,
                settle_s: self.cfg.settle_s,
                last: None,
            },
            input,
        });
        Ok(out)
    }

    pub(super) fn on_state(&mut self, m: &JointState, state: &NodeState, now: Instant) {
        let Some(a) = &mut self.active else {
            return;
        };
        let names = state.joint_names();
        let mut q = Vec::with_capacity(names.len());
        for j in names {
            match m.name.iter().position(|n| n == j) {
                Some(k) if k < m.position.len() => q.push(m.position[k]),
                _ => return,
            }
        }
        if let Progress::Done {
            success, message, ..
        } = a.exec.on_state(&q, now, names)
        {
            let status = if success {
                GoalEndStatus::Succeeded
            } else {
                GoalEndStatus::Aborted
            };
            self.finish(success, message, status);
        }
    }

    pub(super) fn feedback(&mut self) {
        let Some(a) = &self.active else {
            return;
        };
        let (Some(h), Some(q)) = (a.handle.clone(), a.exec.last.as_ref()) else {
            return;
        };
        let elapsed = a.exec.started.elapsed().as_secs_f64();
        let fb = ExecuteSkillFeedback {
            progress: (elapsed / a.exec.duration_s.max(1e-9)).clamp(0.0, 1.0),
            distance_to_goal_rad: a.exec.distance(q).1,
        };
        let srv = self.action.clone();
        self.pending.push(Box::pin(async move {
            let _ = srv.publish_feedback(h, fb).await;
        }));
    }

    /// Ends the running execution with its result (measured error, end-effector error).
    pub(super) fn finish(&mut self, success: bool, message: String, status: GoalEndStatus) {
        let Some(a) = self.active.take() else {
            return;
        };
        let final_error = a
            .exec
            .last
            .as_ref()
            .map_or(f64::NAN, |q| a.exec.distance(q).1);
        let ee_error = match (&a.exec.point, &a.exec.last, &self.arm) {
            (Some(p), Some(q), Some(arm)) => arm.end_effector_position(q).map_or(f64::NAN, |x| {
                ((x[0] - p[0]).powi(2) + (x[1] - p[1]).powi(2) + (x[2] - p[2]).powi(2)).sqrt()
            }),
            _ => 0.0,
        };
        let line = format!("skill '{}': {message}", a.exec.skill);
        if success {
            info!("{}: {line}", a.input);
        } else {
            warn!("{}: {line}", a.input);
        }
        if let Some(h) = a.handle {
            let result = ExecuteSkillResult {
                success,
                message: line.chars().take(400).collect(),
                final_error_rad: final_error,
                ee_error_m: ee_error,
                points: a.exec.points,
            };
            self.send_result(h, status, result);
        }
    }

    pub(super) fn send_result(
        &mut self,
        h: GoalHandle,
        status: GoalEndStatus,
        result: ExecuteSkillResult,
    ) {
        let srv = self.action.clone();
        self.pending.push(Box::pin(async move {
            if let Err(e) = srv.send_result_response(h, status, result).await {
                warn!("execute_skill: sending the result failed: {e:?}");
            }
        }));
    }
}
