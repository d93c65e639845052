//! The skills' ROS side: the services, the action server, the `~/skill_goal` topic and the
//! node's joints from `/joint_states`, polled by the node's main loop ([`Skills::next`]) and
//! handled against its state ([`Skills::handle`]); [`Skills::observe`] ends an execution that
//! another input preempted.

use std::rc::Rc;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Result};
use futures::future::LocalBoxFuture;
use futures::stream::FuturesUnordered;
use futures::StreamExt;
use log::{info, warn};
use ros2_client::action::{
    ActionServerQosPolicies, AsyncActionServer, CancelHandle, ExecutingGoalHandle, GoalEndStatus,
    NewGoalHandle,
};
use ros2_client::{
    ActionTypeName, Node, RmwRequestId, Server, ServiceMapping, ServiceTypeName, Subscription,
};

use super::exec::{Execution, Progress};
use super::library::Library;
use super::msgs::*;
use super::teach::{self, Recorder, Robot};
use super::SkillsSection;
use crate::node::state::{Level, NodeState, Output};
use crate::ros::msgs::{JointState, PointStamped};
use crate::ros::names::Names;
use crate::ros::{best_effort, reliable, topic_name};

type ActionSrv = AsyncActionServer<ExecuteSkillGoal, ExecuteSkillResult, ExecuteSkillFeedback>;
type GoalHandle = ExecutingGoalHandle<ExecuteSkillGoal>;

mod run;

/// Feedback period of a running execution.
const FEEDBACK_PERIOD: Duration = Duration::from_millis(100);

/// The longest list reply [bytes of names] (service replies above ~1.4 KB do not reach rclpy).
const LIST_REPLY_BYTES: usize = 1000;

/// What the skills' endpoints received.
pub enum Event {
    Teach(RmwRequestId, TeachSkillRequest),
    Record(RmwRequestId, SetBoolRequest),
    List(RmwRequestId, ListSkillsRequest),
    Delete(RmwRequestId, DeleteSkillRequest),
    NewGoal(NewGoalHandle<ExecuteSkillGoal>),
    Cancel(CancelHandle),
    Topic(SkillGoal),
    State(JointState),
    Tick,
    Nothing,
}

/// The running execution: its action goal (none for `~/skill_goal`) and its progress.
struct Active {
    handle: Option<GoalHandle>,
    exec: Execution,
    input: &'static str,
}

/// The names of the skills' endpoints, resolved.
struct Endpoints {
    teach: &'static str,
    record: &'static str,
    list: &'static str,
    delete: &'static str,
    execute: &'static str,
    skill_goal: &'static str,
}

/// The skill library and its ROS endpoints.
pub struct Skills {
    ep: Endpoints,
    teach_srv: Server<TeachSkillRequest, TeachSkillResponse>,
    record_srv: Server<SetBoolRequest, SetBoolResponse>,
    list_srv: Server<ListSkillsRequest, ListSkillsResponse>,
    delete_srv: Server<DeleteSkillRequest, DeleteSkillResponse>,
    action: Rc<ActionSrv>,
    topic: Subscription<SkillGoal>,
    states: Subscription<JointState>,
    /// Results waiting for the client's result request.
    pending: FuturesUnordered<LocalBoxFuture<'static, ()>>,
    tick: tokio::time::Interval,
    library: Library,
    recorder: Recorder,
    active: Option<Active>,
    cfg: SkillsSection,
    arm: Option<cdmp::planning::ArmModel>,
}

fn dds(e: impl std::fmt::Debug) -> anyhow::Error {
    anyhow!("DDS: {e:?}")
}

fn leak(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}

impl Skills {
    /// Loads the library (corrupt files logged and skipped) and creates the endpoints.
    pub fn open(
        node: &mut Node,
        names: &Names,
        cfg: &SkillsSection,
        node_config: &std::path::Path,
        arm: Option<cdmp::planning::ArmModel>,
    ) -> Result<Self> {
        cfg.validate()?;
        let dir = cfg.resolve_dir(node_config);
        let (library, skipped) = Library::load(&dir)?;
        for s in skipped {
            warn!("{s}");
        }
        let ep = Endpoints {
            teach: leak(names.resolve("~/teach_skill")?),
            record: leak(names.resolve("~/record_demonstration")?),
            list: leak(names.resolve("~/list_skills")?),
            delete: leak(names.resolve("~/delete_skill")?),
            execute: leak(names.resolve("~/execute_skill")?),
            skill_goal: leak(names.resolve("~/skill_goal")?),
        };
        let q = reliable(10);
        macro_rules! server {
            ($name:expr, $pkg:expr, $ty:expr) => {
                node.create_server(
                    ServiceMapping::Enhanced,
                    &topic_name($name)?,
                    &ServiceTypeName::new($pkg, $ty),
                    q.clone(),
                    q.clone(),
                )
                .map_err(dds)?
            };
        }
        let teach_srv = server!(ep.teach, "cdmp_msgs", "TeachSkill");
        let record_srv = server!(ep.record, "std_srvs", "SetBool");
        let list_srv = server!(ep.list, "cdmp_msgs", "ListSkills");
        let delete_srv = server!(ep.delete, "cdmp_msgs", "DeleteSkill");
        use ros2_client::qos::{Durability, History};
        let volatile = ros2_client::QosProfile::publisher_default()
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 10 });
        let status = ros2_client::QosProfile::publisher_default()
            .history(History::KeepLast { depth: 1 })
            .durability(Durability::TransientLocal);
        let action = node
            .create_action_server::<ExecuteSkillGoal, ExecuteSkillResult, ExecuteSkillFeedback>(
                ServiceMapping::Enhanced,
                &topic_name(ep.execute)?,
                &ActionTypeName::new("cdmp_msgs", "ExecuteSkill"),
                ActionServerQosPolicies {
                    goal_service: volatile.clone(),
                    result_service: volatile.clone(),
                    cancel_service: volatile.clone(),
                    feedback_publisher: volatile,
                    status_publisher: status,
                },
            )
            .map_err(dds)?;
        let sub = |node: &mut Node, name: &str, ty, qos: &ros2_client::QosProfile| {
            let t = node
                .create_topic(&topic_name(name)?, ty, qos)
                .map_err(dds)?;
            anyhow::Ok(t)
        };
        let t = sub(
            node,
            ep.skill_goal,
            ros2_client::MessageTypeName::new("cdmp_msgs", "SkillGoal"),
            &q,
        )?;
        let topic = node.create_subscription(&t, Some(q.clone())).map_err(dds)?;
        let sensor = best_effort(1);
        let t = sub(
            node,
            &names.resolve("joint_states")?,
            crate::ros::msgs::type_names::joint_state(),
            &sensor,
        )?;
        let states = node.create_subscription(&t, Some(sensor)).map_err(dds)?;
        let mut tick = tokio::time::interval(FEEDBACK_PERIOD);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        info!(
            "skills: {} in {}; services {}, {}, {}, {}; action {}; topic {}",
            library.names("").len(),
            library.dir().display(),
            ep.teach,
            ep.record,
            ep.list,
            ep.delete,
            ep.execute,
            ep.skill_goal
        );
        Ok(Self {
            ep,
            teach_srv,
            record_srv,
            list_srv,
            delete_srv,
            action: Rc::new(AsyncActionServer::new(action)),
            topic,
            states,
            pending: FuturesUnordered::new(),
            tick,
            library,
            recorder: Recorder::default(),
            active: None,
            cfg: cfg.clone(),
            arm,
        })
    }

    /// The skill library.
    pub fn library(&self) -> &Library {
        &self.library
    }

    /// Stores a PI²-learned skill in the library (atomically, replacing a PI² skill of its name;
    /// it can be listed and executed at once); returns its file.
    ///
    /// # Errors
    /// A taught skill of that name, a bad name, a failed write.
    pub fn store_learned(
        &mut self,
        skill: super::library::SkillFile,
    ) -> Result<std::path::PathBuf> {
        if let Some(s) = self.library.get(&skill.name) {
            if s.source != "pi2" {
                anyhow::bail!(
                    "skill_name = '{}': a {} skill of that name is in the library",
                    skill.name,
                    s.source
                );
            }
        }
        self.library.store(skill, true)
    }

    /// The next event of the skills' endpoints (cancel-safe: every branch takes its sample only
    /// when it completes).
    pub async fn next(&mut self) -> Event {
        let ticking = self.active.is_some();
        tokio::select! {
            r = self.teach_srv.async_receive_request() => match r {
                Ok((id, req)) => Event::Teach(id, req),
                Err(e) => { warn!("{}: {e:?}", self.ep.teach); Event::Nothing }
            },
            r = self.record_srv.async_receive_request() => match r {
                Ok((id, req)) => Event::Record(id, req),
                Err(e) => { warn!("{}: {e:?}", self.ep.record); Event::Nothing }
            },
            r = self.list_srv.async_receive_request() => match r {
                Ok((id, req)) => Event::List(id, req),
                Err(e) => { warn!("{}: {e:?}", self.ep.list); Event::Nothing }
            },
            r = self.delete_srv.async_receive_request() => match r {
                Ok((id, req)) => Event::Delete(id, req),
                Err(e) => { warn!("{}: {e:?}", self.ep.delete); Event::Nothing }
            },
            r = self.action.receive_new_goal() => match r {
                Ok(h) => Event::NewGoal(h),
                Err(e) => { warn!("{}: {e:?}", self.ep.execute); Event::Nothing }
            },
            r = self.action.receive_cancel_request() => match r {
                Ok(h) => Event::Cancel(h),
                Err(e) => { warn!("{} cancel: {e:?}", self.ep.execute); Event::Nothing }
            },
            r = self.topic.async_take() => match r {
                Ok((m, _)) => Event::Topic(m),
                Err(e) => { warn!("{}: {e:?}", self.ep.skill_goal); Event::Nothing }
            },
            r = self.states.async_take() => match r {
                Ok((m, _)) => Event::State(m),
                Err(_) => Event::Nothing,
            },
            _ = self.tick.tick(), if ticking => Event::Tick,
            Some(()) = self.pending.next(), if !self.pending.is_empty() => Event::Nothing,
        }
    }

    /// Handles `ev` against the node's state; returns what the node publishes.
    pub async fn handle(&mut self, ev: Event, state: &mut NodeState, now: Instant) -> Vec<Output> {
        match ev {
            Event::Teach(id, req) => {
                let resp = self.on_teach(&req, state, now);
                if resp.success {
                    info!("{}: {}", self.ep.teach, resp.message);
                } else {
                    warn!("{}: {}", self.ep.teach, resp.message);
                }
                reply(&self.teach_srv, id, resp, self.ep.teach);
                Vec::new()
            }
            Event::Record(id, req) => {
                let (success, message) = if req.data {
                    (true, self.recorder.start(now))
                } else {
                    self.recorder.stop(state.joint_names())
                };
                info!("{}: {message}", self.ep.record);
                reply(
                    &self.record_srv,
                    id,
                    SetBoolResponse { success, message },
                    self.ep.record,
                );
                Vec::new()
            }
            Event::List(id, req) => {
                reply(&self.list_srv, id, self.list(&req.prefix), self.ep.list);
                Vec::new()
            }
            Event::Delete(id, req) => {
                let resp = match self.library.delete(&req.name) {
                    Ok(p) => DeleteSkillResponse {
                        success: true,
                        message: format!("deleted '{}' ({})", req.name, p.display()),
                    },
                    Err(e) => DeleteSkillResponse {
                        success: false,
                        message: format!("{e:#}"),
                    },
                };
                info!("{}: {}", self.ep.delete, resp.message);
                reply(&self.delete_srv, id, resp, self.ep.delete);
                Vec::new()
            }
            Event::NewGoal(h) => self.on_new_goal(h, state, now).await,
            Event::Cancel(c) => self.on_cancel(c, state, now).await,
            Event::Topic(m) => {
                let goal = ExecuteSkillGoal {
                    skill: m.skill,
                    goal: m.goal,
                    goal_point: PointStamped::default(),
                    duration_s: m.duration_s,
                };
                match self.start(&goal, None, self.ep.skill_goal, state, now) {
                    Ok(out) => out,
                    Err(message) => vec![rejected_status(self.ep.skill_goal, message)],
                }
            }
            Event::State(m) => {
                self.recorder.on_joint_state(&m, state.joint_names(), now);
                self.on_state(&m, state, now);
                Vec::new()
            }
            Event::Tick => {
                self.feedback();
                Vec::new()
            }
            Event::Nothing => Vec::new(),
        }
    }

    /// Ends the running execution when an output of another input replaced or stopped its
    /// motion (a planned goal, an online start or retarget, a stop).
    pub fn observe(&mut self, out: &[Output]) {
        let Some(input) = self.active.as_ref().map(|a| a.input) else {
            return;
        };
        for o in out {
            let Output::Status(s) = o else { continue };
            if s.input == input || s.level == Level::Error {
                continue;
            }
            let key = |k: &str| {
                s.values
                    .iter()
                    .find(|(n, _)| n == k)
                    .map(|(_, v)| v.as_str())
            };
            let stopped = key("stop").is_some();
            let replaced = key("points").is_some()
                || matches!(key("online"), Some("start") | Some("retarget"));
            if stopped || replaced {
                let why = format!("preempted by {}: {}", s.input, s.message);
                self.finish(false, why, GoalEndStatus::Aborted);
                return;
            }
        }
    }

    fn robot_teach(
        &mut self,
        req: &TeachSkillRequest,
        state: &NodeState,
        now: Instant,
    ) -> TeachSkillResponse {
        let measured = match state.measured_positions(now) {
            Ok(q) => q,
            // without a measured state the joints the demonstration does not name have no hold
            // position: only a demonstration of every joint can be taught
            Err(_) => state
                .active_limits()
                .lower()
                .iter()
                .zip(state.active_limits().upper())
                .map(|(l, u)| 0.5 * (l + u))
                .collect(),
        };
        let robot = Robot {
            joints: state.joint_names(),
            limits: state.active_limits(),
            measured: &measured,
            margin: state.pull_margin(),
            n_basis: state.config().plan.n_basis,
        };
        teach::teach(req, self.recorder.last.as_ref(), &robot, &mut self.library)
    }

    fn on_teach(
        &mut self,
        req: &TeachSkillRequest,
        state: &NodeState,
        now: Instant,
    ) -> TeachSkillResponse {
        if self.recorder.on() && req.demonstration.points.is_empty() {
            return TeachSkillResponse {
                message: "still recording: stop ~/record_demonstration (data = false) first".into(),
                ..Default::default()
            };
        }
        self.robot_teach(req, state, now)
    }

    fn list(&self, prefix: &str) -> ListSkillsResponse {
        let all = self.library.names(prefix);
        let mut names = Vec::new();
        let mut bytes = 0;
        for n in &all {
            bytes += n.len() + 8;
            if bytes > LIST_REPLY_BYTES {
                break;
            }
            names.push(n.to_string());
        }
        let message = if names.len() < all.len() {
            format!(
                "{} of {} names (reply size limit): ask with a longer prefix",
                names.len(),
                all.len()
            )
        } else {
            String::new()
        };
        ListSkillsResponse {
            names,
            total: all.len() as u32,
            message,
        }
    }
}

fn failed(message: String) -> ExecuteSkillResult {
    ExecuteSkillResult {
        success: false,
        message: message.chars().take(400).collect(),
        final_error_rad: f64::NAN,
        ..Default::default()
    }
}

fn rejected_status(input: &'static str, message: String) -> Output {
    Output::Status(crate::node::state::Status {
        input,
        level: Level::Error,
        message: format!("rejected: {message}"),
        values: vec![("result".into(), "rejected".into())],
    })
}

fn reply<Req: ros2_client::Message + 'static, Resp: ros2_client::Message + 'static>(
    srv: &Server<Req, Resp>,
    id: RmwRequestId,
    resp: Resp,
    name: &str,
) {
    if let Err(e) = srv.send_response(id, resp) {
        warn!("{name}: reply failed: {e:?}");
    }
}
