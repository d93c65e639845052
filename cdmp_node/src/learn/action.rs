//! The action form of `/cdmp/learn`: `~/learn_pi2` (cdmp_msgs/action/LearnPI2; with the shipped
//! config `/cdmp/cdmp/learn_pi2`). The goal is the service's request; the run goes to the same
//! learning thread ([`LearnService`], one run at a time for both); feedback after every update
//! (updates done, the latest and the lowest noise-free cost); a cancel stops the run after the
//! update in flight, and what was learned until then is kept: the skill file (resumable) and the
//! library skill. The result carries the reply's small fields, not the learned trajectory (it is
//! on the latched `learned_trajectory` topic and in the skill file).

use std::rc::Rc;

use anyhow::{anyhow, Result};
use futures::future::LocalBoxFuture;
use futures::stream::FuturesUnordered;
use futures::StreamExt;
use log::{info, warn};
use ros2_client::action::{
    ActionServerQosPolicies, AsyncActionServer, CancelHandle, ExecutingGoalHandle, GoalEndStatus,
    NewGoalHandle,
};
use ros2_client::{ActionTypeName, Node, ServiceMapping};
use serde::{Deserialize, Serialize};

use super::service::LearnService;
use crate::ros::msgs::{LearnPI2Request, LearnPI2Response, LearningProgress};
use crate::ros::names::Names;
use crate::ros::topic_name;
use crate::skills::library::Library;

/// `cdmp_msgs/action/LearnPI2` goal: the fields of the service's request.
pub type LearnPI2Goal = LearnPI2Request;

/// `cdmp_msgs/action/LearnPI2` result.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LearnPI2Result {
    /// All updates done.
    pub success: bool,
    /// What happened.
    pub message: String,
    /// Updates done.
    pub updates_done: u32,
    /// Noise-free cost after each update.
    pub eval_costs: Vec<f64>,
    /// The lowest of `eval_costs` (NaN if none).
    pub best_cost: f64,
    /// 1-based index of the first successful rollout, -1 if none.
    pub first_success_rollout: i32,
    /// Where the learned primitive was saved.
    pub skill_file: String,
    /// The library skill it was stored as (empty if not).
    pub library_skill: String,
}
impl ros2_client::Message for LearnPI2Result {}

/// `cdmp_msgs/action/LearnPI2` feedback, after every update.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LearnPI2Feedback {
    /// Updates done.
    pub update: u32,
    /// Updates in total.
    pub updates_total: u32,
    /// Rollouts done.
    pub rollouts_done: u32,
    /// The latest noise-free cost (NaN while pending).
    pub eval_cost: f64,
    /// The lowest noise-free cost so far (NaN if none).
    pub best_cost: f64,
}
impl ros2_client::Message for LearnPI2Feedback {}

type Srv = AsyncActionServer<LearnPI2Goal, LearnPI2Result, LearnPI2Feedback>;
type Handle = ExecutingGoalHandle<LearnPI2Goal>;

/// What the action's endpoints received.
pub enum ActionEvent {
    /// A new goal.
    NewGoal(NewGoalHandle<LearnPI2Goal>),
    /// A cancel request.
    Cancel(CancelHandle),
    /// Nothing to do (a pending send finished, or a DDS error was logged).
    Nothing,
}

/// The running goal.
struct Active {
    handle: Handle,
    best: f64,
    canceled: bool,
}

/// The `~/learn_pi2` action server.
pub struct LearnAction {
    name: &'static str,
    server: Rc<Srv>,
    active: Option<Active>,
    pending: FuturesUnordered<LocalBoxFuture<'static, ()>>,
}

/// The lower of two costs, NaN counting as none.
fn lower(a: f64, b: f64) -> f64 {
    if b.is_nan() || b > a {
        a
    } else {
        b
    }
}

/// The action result of a learning reply.
pub fn result_of(r: &LearnPI2Response) -> LearnPI2Result {
    LearnPI2Result {
        success: r.success,
        message: r.message.chars().take(600).collect(),
        updates_done: r.eval_costs.len() as u32,
        eval_costs: r.eval_costs.clone(),
        best_cost: r.eval_costs.iter().copied().fold(f64::NAN, lower),
        first_success_rollout: r.first_success_rollout,
        skill_file: r.skill_file.clone(),
        library_skill: r.library_skill.clone(),
    }
}

impl LearnAction {
    /// Creates the action server at `~/learn_pi2`.
    ///
    /// # Errors
    /// A bad name or a DDS error.
    pub fn open(node: &mut Node, names: &Names) -> Result<Self> {
        use ros2_client::qos::{Durability, History};
        let name: &'static str = Box::leak(names.resolve("~/learn_pi2")?.into_boxed_str());
        let volatile = ros2_client::QosProfile::publisher_default()
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 10 });
        let status = ros2_client::QosProfile::publisher_default()
            .history(History::KeepLast { depth: 1 })
            .durability(Durability::TransientLocal);
        let server = node
            .create_action_server::<LearnPI2Goal, LearnPI2Result, LearnPI2Feedback>(
                ServiceMapping::Enhanced,
                &topic_name(name)?,
                &ActionTypeName::new("cdmp_msgs", "LearnPI2"),
                ActionServerQosPolicies {
                    goal_service: volatile.clone(),
                    result_service: volatile.clone(),
                    cancel_service: volatile.clone(),
                    feedback_publisher: volatile,
                    status_publisher: status,
                },
            )
            .map_err(|e| anyhow!("DDS: {e:?}"))?;
        info!("learning action {name} (cdmp_msgs/action/LearnPI2)");
        Ok(Self {
            name,
            server: Rc::new(AsyncActionServer::new(server)),
            active: None,
            pending: FuturesUnordered::new(),
        })
    }

    /// The next event (cancel-safe).
    pub async fn next(&mut self) -> ActionEvent {
        tokio::select! {
            r = self.server.receive_new_goal() => match r {
                Ok(h) => ActionEvent::NewGoal(h),
                Err(e) => { warn!("{}: {e:?}", self.name); ActionEvent::Nothing }
            },
            r = self.server.receive_cancel_request() => match r {
                Ok(c) => ActionEvent::Cancel(c),
                Err(e) => { warn!("{} cancel: {e:?}", self.name); ActionEvent::Nothing }
            },
            Some(()) = self.pending.next(), if !self.pending.is_empty() => ActionEvent::Nothing,
        }
    }

    /// Handles `ev`: a goal starts a run in `learning` (or ends at once, refused), a cancel of
    /// the running goal asks the run to stop after its update in flight.
    pub async fn handle(
        &mut self,
        ev: ActionEvent,
        learning: &mut LearnService,
        library: &Library,
    ) {
        match ev {
            ActionEvent::NewGoal(h) => {
                let Some(goal) = self.server.get_new_goal(h.clone()) else {
                    return;
                };
                let accepted = match self.server.accept_goal(h).await {
                    Ok(a) => a,
                    Err(e) => return warn!("{}: accepting the goal failed: {e:?}", self.name),
                };
                let handle = match self.server.start_executing_goal(accepted).await {
                    Ok(x) => x,
                    Err(e) => return warn!("{}: starting the goal failed: {e:?}", self.name),
                };
                info!(
                    "{}: task '{}', {} updates x {} rollouts, seed {}, from_skill '{}'",
                    self.name,
                    goal.task,
                    goal.updates,
                    goal.rollouts_per_update,
                    goal.seed,
                    goal.from_skill
                );
                // a goal whose run has ended but whose reply is still on its way counts as running
                let refused = if self.active.is_some() {
                    Some(LearnPI2Response {
                        message: "a learning run is in progress: one at a time".into(),
                        first_success_rollout: -1,
                        ..Default::default()
                    })
                } else {
                    learning.on_request(None, &goal, library)
                };
                match refused {
                    Some(resp) => {
                        warn!("{}: {}", self.name, resp.message);
                        self.send(handle, GoalEndStatus::Aborted, result_of(&resp));
                    }
                    None => {
                        self.active = Some(Active {
                            handle,
                            best: f64::NAN,
                            canceled: false,
                        })
                    }
                }
            }
            ActionEvent::Cancel(c) => {
                let ours = self
                    .active
                    .as_mut()
                    .filter(|a| c.contains_goal(&a.handle.goal_id()));
                let ids: Vec<_> = ours.iter().map(|a| a.handle.goal_id()).collect();
                if let Some(a) = ours {
                    a.canceled = true;
                    learning.request_stop();
                    info!(
                        "{}: canceled: stopping after the update in flight",
                        self.name
                    );
                }
                if let Err(e) = self
                    .server
                    .respond_to_cancel_requests(&c, ids.into_iter())
                    .await
                {
                    warn!("{}: cancel reply failed: {e:?}", self.name);
                }
            }
            ActionEvent::Nothing => {}
        }
    }

    /// Publishes the feedback of an update of the running goal.
    pub fn on_progress(&mut self, p: &LearningProgress) {
        let Some(a) = self.active.as_mut() else {
            return;
        };
        a.best = lower(a.best, p.eval_cost);
        let fb = LearnPI2Feedback {
            update: p.update,
            updates_total: p.updates_total,
            rollouts_done: p.rollouts_done,
            eval_cost: p.eval_cost,
            best_cost: a.best,
        };
        let (srv, h) = (self.server.clone(), a.handle.clone());
        self.pending.push(Box::pin(async move {
            let _ = srv.publish_feedback(h, fb).await;
        }));
    }

    /// Ends the running goal with the run's reply: succeeded, canceled (what was learned is
    /// kept) or aborted.
    pub fn on_done(&mut self, resp: &LearnPI2Response) {
        let Some(a) = self.active.take() else {
            return;
        };
        let status = if resp.success {
            GoalEndStatus::Succeeded
        } else if a.canceled {
            GoalEndStatus::Canceled
        } else {
            GoalEndStatus::Aborted
        };
        info!("{}: {status:?}: {}", self.name, resp.message);
        self.send(a.handle, status, result_of(resp));
    }

    fn send(&mut self, h: Handle, status: GoalEndStatus, result: LearnPI2Result) {
        let (srv, name) = (self.server.clone(), self.name);
        self.pending.push(Box::pin(async move {
            if let Err(e) = srv.send_result_response(h, status, result).await {
                warn!("{name}: sending the result failed: {e:?}");
            }
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Field names of the three parts of `action/LearnPI2.action`.
    fn spec() -> Vec<Vec<String>> {
        let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../msgs_spec/cdmp_msgs/action/LearnPI2.action");
        std::fs::read_to_string(p)
            .expect("LearnPI2.action")
            .split("\n---")
            .map(|part| {
                part.lines()
                    .map(|l| l.split('#').next().unwrap_or("").trim())
                    .filter(|l| !l.is_empty())
                    .map(|l| l.split_whitespace().nth(1).unwrap_or_default().to_string())
                    .collect()
            })
            .collect()
    }

    /// Field names of `T` in serialisation order (flat structs: the keys of its JSON text).
    fn names<T: Serialize + Default>() -> Vec<String> {
        let text = serde_json::to_string(&T::default()).unwrap();
        let parts: Vec<&str> = text.split('"').collect();
        (1..parts.len() - 1)
            .filter(|&k| {
                parts[k + 1].starts_with(':')
                    && (parts[k - 1].ends_with('{') || parts[k - 1].ends_with(','))
            })
            .map(|k| parts[k].to_string())
            .collect()
    }

    #[test]
    fn the_structs_follow_the_action_file() {
        let s = spec();
        assert_eq!(s.len(), 3);
        // the goal is the service's request (same fields, same order)
        assert_eq!(s[0], names::<LearnPI2Goal>());
        assert_eq!(s[1], names::<LearnPI2Result>());
        assert_eq!(s[2], names::<LearnPI2Feedback>());
        let srv = std::fs::read_to_string(
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../msgs_spec/cdmp_msgs/srv/LearnPI2.srv"),
        )
        .unwrap();
        let req: Vec<String> = srv
            .split("\n---")
            .next()
            .unwrap()
            .lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .filter(|l| !l.is_empty())
            .map(|l| l.split_whitespace().nth(1).unwrap_or_default().to_string())
            .collect();
        assert_eq!(req, s[0]);
    }

    #[test]
    fn the_result_keeps_the_small_fields_and_the_best_cost() {
        let r = LearnPI2Response {
            success: false,
            message: "learning stopped after 2 of 5 updates".into(),
            eval_costs: vec![3.0, f64::NAN, 1.5, 2.0],
            first_success_rollout: 4,
            skill_file: "/tmp/s.json".into(),
            library_skill: "ball_drop_seed1".into(),
            ..Default::default()
        };
        let x = result_of(&r);
        assert_eq!((x.updates_done, x.best_cost), (4, 1.5));
        assert_eq!(x.library_skill, "ball_drop_seed1");
        assert!(!x.success && x.first_success_rollout == 4);
        assert!(result_of(&LearnPI2Response::default()).best_cost.is_nan());
        assert_eq!(lower(f64::NAN, 2.0), 2.0);
        assert_eq!(lower(1.0, f64::NAN), 1.0);
    }
}
