//! `cdmp node`: the ROS 2 node, a thin async shell around [`state::NodeState`].
//!
//! A tokio runtime (current thread) runs the ros2-client spinner as a task; the main loop
//! `tokio::select!`s over the subscriptions, the learning service and its events, a
//! `tokio::time::interval` for the online loop and coupling freshness (missed ticks are skipped,
//! not bunched), a deadline for coalesced goals, and SIGINT/SIGTERM (`tokio::signal`), so that
//! the DDS participant is dropped cleanly and peers see the node leave. Learning runs in a
//! thread of its own (`learn::service`); plans take about a millisecond and run inline.
//! `ROS_DOMAIN_ID` is read here (ros2-client's `Context::new` ignores it).

pub mod checks;
pub mod config;
pub mod state;
pub mod validate;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context as _, Result};
use futures::StreamExt;
use log::{info, warn};
use ros2_client::{
    Context, ContextOptions, Node, NodeName, NodeOptions, Publisher, QosProfile, Server,
    Subscription,
};

use crate::ros::{best_effort, domain_id, reliable, topic_name};

use crate::ros::msgs::{self as msgs, type_names, DiagnosticArray, DiagnosticStatus, KeyValue};
use cdmp::planning::{ArmModel, GoalSolver};
use config::{Mode, NodeConfig};
use state::{topics, Level, NodeState, Output, Status};

/// Arguments of `cdmp node`.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// Node config (TOML), e.g. config/node.toml.
    #[arg(long)]
    pub config: PathBuf,
    /// Learning config of `/cdmp/learn` (default: learn.toml beside `--config`, else the
    /// repository's config/learn.toml; without either, /cdmp/learn refuses requests).
    #[arg(long)]
    pub learn_config: Option<PathBuf>,
    /// A skill file written by `cdmp learn` or `/cdmp/learn`: validated at start, its learned
    /// trajectory published once on /cdmp/trajectory a second after the start.
    #[arg(long)]
    pub skill: Option<PathBuf>,
}

fn to_diagnostic(node_name: &str, s: &Status) -> DiagnosticArray {
    DiagnosticArray {
        header: Default::default(),
        status: vec![DiagnosticStatus {
            level: s.level as u8,
            name: format!("{node_name}: {}", s.input),
            message: s.message.clone(),
            hardware_id: node_name.to_string(),
            values: std::iter::once(("input".to_string(), s.input.to_string()))
                .chain(s.values.iter().cloned())
                .map(|(key, value)| KeyValue { key, value })
                .collect(),
        }],
    }
}

struct Outputs {
    node_name: String,
    trajectory: Publisher<msgs::JointTrajectory>,
    status: Publisher<DiagnosticArray>,
}

impl Outputs {
    fn publish(&self, out: Vec<Output>) {
        for o in out {
            match o {
                Output::Trajectory(t) => {
                    if let Err(e) = self.trajectory.publish(t) {
                        warn!("publishing {} failed: {e:?}", topics::TRAJECTORY);
                    }
                }
                Output::Status(s) => {
                    match s.level {
                        Level::Error => warn!("{}: {}", s.input, s.message),
                        _ => info!("{}: {}", s.input, s.message),
                    }
                    if let Err(e) = self.status.publish(to_diagnostic(&self.node_name, &s)) {
                        warn!("publishing {} failed: {e:?}", topics::STATUS);
                    }
                }
            }
        }
    }
}

/// The robot's arm model for planning: `robot_toml` (paths in it relative to the repository
/// holding its `config/` directory) and its URDF; the chain's joints must be `joints`, in order.
pub fn load_arm(
    robot_toml: &std::path::Path,
    joints: &[String],
    capsules: &[cdmp::planning::CapsuleSpec],
    field_factor: f64,
) -> Result<ArmModel> {
    let cfg = cdmp::RobotConfig::from_file(robot_toml)
        .with_context(|| format!("kinematics.robot = {}", robot_toml.display()))?;
    let root = crate::paths::repo_root_of(robot_toml);
    let (_, chain) = cfg
        .load_chain(&root)
        .with_context(|| format!("loading the URDF of {}", robot_toml.display()))?;
    ArmModel::new(&cfg, chain, joints, capsules, field_factor)
        .with_context(|| format!("the arm of {}", robot_toml.display()))
}

/// The node's state from its config: planner, IK (with `[kinematics]`) and link coupling. With a
/// kinematic model the hardware limits are the URDF's, exactly (`[joints]` may only narrow them).
fn build_state(mut cfg: NodeConfig) -> Result<NodeState> {
    let planner = cfg.plan.planner.build(cfg.plan.n_basis);
    let arm = match &cfg.kinematics {
        Some(k) => Some((
            load_arm(
                &k.robot,
                &cfg.joints.names,
                &k.capsules,
                k.link_field_factor,
            )?,
            k.ik_tolerance_m,
        )),
        None => None,
    };
    if let Some((a, _)) = &arm {
        let urdf = a.chain().urdf_limits()?;
        for note in cfg.clip_to_urdf(&urdf) {
            info!("{note}");
        }
    }
    let solver: Box<dyn GoalSolver + Send> = match &arm {
        Some((a, tol)) => Box::new(a.ik(*tol)),
        None => Box::new(state::NoKinematics),
    };
    let mut state = NodeState::new(cfg, planner, solver);
    if let Some((a, _)) = arm {
        if let Some(k) = a.kinematic_limits() {
            info!(
                "velocity limits {:?} rad/s, acceleration limits {:?} rad/s^2 on every plan",
                k.v_max(),
                k.a_max()
            );
        }
        state.set_kinematic_limits(a.kinematic_limits().cloned());
        state.set_link_coupling(Box::new(a));
    }
    Ok(state)
}

/// The skill of `--skill`, checked against the node's joints, as the trajectory to replay.
fn load_skill(args: &NodeArgs, cfg: &NodeConfig) -> Result<Option<msgs::JointTrajectory>> {
    let Some(p) = &args.skill else {
        return Ok(None);
    };
    let s = crate::learn::skill::load(p)?;
    if s.joint_names != cfg.joints.names {
        bail!(
            "--skill {}: joints {:?} differ from the node's joints.names {:?}",
            p.display(),
            s.joint_names,
            cfg.joints.names
        );
    }
    info!(
        "skill {} loaded: task {}, seed {}, {} updates, final policy {}",
        p.display(),
        s.task,
        s.seed,
        s.updates_done,
        if s.eval_success.last().copied().unwrap_or(false) {
            "succeeds"
        } else {
            "fails"
        }
    );
    Ok(Some(crate::learn::service::skill_trajectory(&s)))
}

type LearnServer = Server<msgs::LearnPI2Request, msgs::LearnPI2Response>;

/// The node's subscriptions, publishers and the learning server.
struct Io {
    goal: Subscription<msgs::JointState>,
    point: Subscription<msgs::PointStamped>,
    obstacles: Subscription<msgs::MarkerArray>,
    limits: Subscription<msgs::JointLimits>,
    joint_states: Subscription<msgs::JointState>,
    distances: Subscription<msgs::LinkDistanceArray>,
    learn_server: LearnServer,
    progress: Publisher<msgs::LearningProgress>,
    learned: Publisher<msgs::JointTrajectory>,
    outputs: Outputs,
}

fn dds(e: impl std::fmt::Debug) -> anyhow::Error {
    anyhow!("DDS: {e:?}")
}

fn subscribe<M: 'static + serde::de::DeserializeOwned>(
    node: &mut Node,
    name: &str,
    ty: ros2_client::MessageTypeName,
    qos: &QosProfile,
) -> Result<Subscription<M>> {
    let t = node
        .create_topic(&topic_name(name)?, ty, qos)
        .map_err(dds)?;
    node.create_subscription::<M>(&t, Some(qos.clone()))
        .map_err(dds)
}

fn publisher<M: serde::Serialize>(
    node: &mut Node,
    name: &str,
    ty: ros2_client::MessageTypeName,
    qos: &QosProfile,
) -> Result<Publisher<M>> {
    let t = node
        .create_topic(&topic_name(name)?, ty, qos)
        .map_err(dds)?;
    node.create_publisher::<M>(&t, Some(qos.clone()))
        .map_err(dds)
}

/// Creates every topic, subscription, publisher and the learning server of the node.
fn open(node: &mut Node, node_name: &str) -> Result<Io> {
    use crate::learn::service::{LEARNED_TOPIC, LEARN_SERVICE, PROGRESS_TOPIC};
    let (in_qos, sensor_qos, out_qos) = (reliable(10), best_effort(1), reliable(10));
    let latched = reliable(1).durability(ros2_client::qos::Durability::TransientLocal);
    let learn_server = node
        .create_server::<msgs::LearnPI2Request, msgs::LearnPI2Response>(
            ros2_client::ServiceMapping::Enhanced,
            &topic_name(LEARN_SERVICE)?,
            &ros2_client::ServiceTypeName::new("cdmp_msgs", "LearnPI2"),
            out_qos.clone(),
            out_qos.clone(),
        )
        .map_err(dds)?;
    Ok(Io {
        goal: subscribe(node, topics::GOAL, type_names::joint_state(), &in_qos)?,
        point: subscribe(
            node,
            topics::GOAL_POINT,
            type_names::point_stamped(),
            &in_qos,
        )?,
        obstacles: subscribe(node, topics::OBSTACLES, type_names::marker_array(), &in_qos)?,
        limits: subscribe(node, topics::LIMITS, type_names::joint_limits(), &in_qos)?,
        joint_states: subscribe(
            node,
            topics::JOINT_STATES,
            type_names::joint_state(),
            &sensor_qos,
        )?,
        distances: subscribe(
            node,
            topics::LINK_DISTANCES,
            type_names::link_distance_array(),
            &sensor_qos,
        )?,
        learn_server,
        progress: publisher(
            node,
            PROGRESS_TOPIC,
            ros2_client::MessageTypeName::new("cdmp_msgs", "LearningProgress"),
            &out_qos,
        )?,
        learned: publisher(
            node,
            LEARNED_TOPIC,
            type_names::joint_trajectory(),
            &latched,
        )?,
        outputs: Outputs {
            node_name: node_name.to_string(),
            trajectory: publisher(
                node,
                topics::TRAJECTORY,
                type_names::joint_trajectory(),
                &out_qos,
            )?,
            status: publisher(
                node,
                topics::STATUS,
                type_names::diagnostic_array(),
                &out_qos,
            )?,
        },
    })
}

/// Resolves when SIGINT or SIGTERM arrives.
async fn stop_signal() -> Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate()).context("cannot install the SIGTERM handler")?;
    tokio::select! {
        r = tokio::signal::ctrl_c() => r.context("cannot install the SIGINT handler")?,
        _ = term.recv() => {}
    }
    Ok(())
}

/// Answers a `/cdmp/learn` request: refused at once (a reply now), or started in the learning
/// thread (the reply comes as an event).
async fn on_learn_request(
    learning: &mut crate::learn::service::LearnService,
    server: &LearnServer,
    id: ros2_client::RmwRequestId,
    req: &msgs::LearnPI2Request,
) {
    use crate::learn::service::LEARN_SERVICE;
    info!(
        "{LEARN_SERVICE}: task '{}', {} updates x {} rollouts, seed {}",
        req.task, req.updates, req.rollouts_per_update, req.seed
    );
    if let Some(resp) = learning.on_request(id, req) {
        warn!("{LEARN_SERVICE}: {}", resp.message);
        if let Err(e) = server.async_send_response(id, resp).await {
            warn!("{LEARN_SERVICE}: reply failed: {e:?}");
        }
    }
}

/// Publishes a learning event: progress, or the end of a run (reply and learned trajectory).
async fn on_learn_event(io: &Io, ev: crate::learn::service::Event) {
    use crate::learn::service::{Event, LEARNED_TOPIC, LEARN_SERVICE, PROGRESS_TOPIC};
    match ev {
        Event::Progress(p) => {
            if let Err(e) = io.progress.publish(p) {
                warn!("publishing {PROGRESS_TOPIC} failed: {e:?}");
            }
        }
        Event::Done(id, resp, full) => {
            if resp.success {
                info!("{LEARN_SERVICE}: {}", resp.message)
            } else {
                warn!("{LEARN_SERVICE}: {}", resp.message)
            }
            if let Some(t) = full {
                if let Err(e) = io.learned.publish(*t) {
                    warn!("publishing {LEARNED_TOPIC} failed: {e:?}");
                }
            }
            if let Err(e) = io.learn_server.async_send_response(id, *resp).await {
                warn!("{LEARN_SERVICE}: reply failed: {e:?}");
            }
        }
    }
}

/// A sleep until `at`, or forever.
async fn sleep_until(at: Option<Instant>) {
    match at {
        Some(t) => tokio::time::sleep_until(t.into()).await,
        None => std::future::pending().await,
    }
}

/// The main loop: every input to the state, every output published, until a stop signal.
async fn main_loop(
    io: &Io,
    state: &mut NodeState,
    learning: &mut crate::learn::service::LearnService,
    tick_period: Duration,
    mut skill: Option<msgs::JointTrajectory>,
) -> Result<()> {
    let mut goals = std::pin::pin!(io.goal.async_stream());
    let mut points = std::pin::pin!(io.point.async_stream());
    let mut obstacles = std::pin::pin!(io.obstacles.async_stream());
    let mut limits = std::pin::pin!(io.limits.async_stream());
    let mut joint_states = std::pin::pin!(io.joint_states.async_stream());
    let mut distances = std::pin::pin!(io.distances.async_stream());
    let mut learn_requests = std::pin::pin!(io.learn_server.receive_request_stream());
    let mut tick = tokio::time::interval(tick_period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let skill_at = skill
        .as_ref()
        .map(|_| Instant::now() + Duration::from_secs(1));
    let mut skill_due = std::pin::pin!(sleep_until(skill_at));
    let mut stop = std::pin::pin!(stop_signal());
    macro_rules! input {
        ($r:expr, $topic:expr, $m:ident => $call:expr) => {
            match $r {
                Some(Ok(($m, _))) => $call,
                Some(Err(e)) => {
                    warn!("{}: {e:?}", $topic);
                    Vec::new()
                }
                None => Vec::new(),
            }
        };
    }
    loop {
        let due = state.due(Instant::now());
        let out = tokio::select! {
            r = goals.next() => input!(r, topics::GOAL, m => state.on_goal(&m, Instant::now())),
            r = points.next() => {
                input!(r, topics::GOAL_POINT, m => state.on_goal_point(&m, Instant::now()))
            }
            r = obstacles.next() => input!(r, topics::OBSTACLES, m => state.on_obstacles(&m)),
            r = limits.next() => input!(r, topics::LIMITS, m => state.on_limits(&m, Instant::now())),
            r = joint_states.next() => {
                input!(r, topics::JOINT_STATES, m => state.on_joint_state(&m, Instant::now()))
            }
            r = distances.next() => {
                input!(r, topics::LINK_DISTANCES, m => state.on_link_distances(&m, Instant::now()))
            }
            _ = sleep_until(due) => state.on_tick(Instant::now()),
            _ = tick.tick() => {
                let now = Instant::now();
                let mut out = state.update_coupling(now);
                out.extend(state.on_tick(now));
                out
            }
            r = learn_requests.next() => {
                match r {
                    Some(Ok((id, req))) => on_learn_request(learning, &io.learn_server, id, &req).await,
                    Some(Err(e)) => warn!("{}: {e:?}", crate::learn::service::LEARN_SERVICE),
                    None => {}
                }
                Vec::new()
            }
            Some(ev) = learning.rx.recv() => {
                on_learn_event(io, ev).await;
                Vec::new()
            }
            _ = &mut skill_due => {
                skill_due.set(sleep_until(None));
                skill.take().map(Output::Trajectory).into_iter().collect()
            }
            r = &mut stop => {
                r?;
                break;
            }
        };
        io.outputs.publish(out);
    }
    Ok(())
}

/// Runs the node until SIGINT or SIGTERM.
pub fn run(args: &NodeArgs) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    runtime.block_on(run_async(args))
}

async fn run_async(args: &NodeArgs) -> Result<()> {
    let cfg = NodeConfig::load(&args.config)?;
    let domain = domain_id()?;
    // learning: /cdmp/learn runs in a thread of its own; a skill file to replay
    let mut learning = crate::learn::service::LearnService::new(
        args.learn_config.as_deref(),
        &args.config,
        domain,
    )?;
    let skill = load_skill(args, &cfg)?;
    let context = Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| anyhow!("cannot create the DDS participant on domain {domain}: {e:?}"))?;
    let mut node = context
        .new_node(
            NodeName::new(&cfg.node.namespace, &cfg.node.name)
                .map_err(|e| anyhow!("node.name / node.namespace: {e:?}"))?,
            NodeOptions::new().enable_rosout(true),
        )
        .map_err(|e| anyhow!("cannot create the ROS node: {e:?}"))?;
    let io = open(&mut node, &cfg.node.name)?;
    let tick_period = match cfg.node.mode {
        Mode::Plan => Duration::from_millis(50),
        Mode::Online => Duration::from_secs_f64(cfg.online.period_s),
    };
    info!(
        "cdmp node '{}' on ROS_DOMAIN_ID {domain}, mode {:?}, {} joints, plans of {} s at dt {} s",
        cfg.node.name,
        cfg.node.mode,
        cfg.joints.names.len(),
        cfg.plan.duration_s,
        cfg.plan.dt_s
    );
    let mut state = build_state(cfg)?;
    let spinner = node.spinner().map_err(dds)?;
    let spin_task = tokio::spawn(async move {
        if let Err(e) = spinner.spin().await {
            warn!("ros2 spinner stopped: {e:?}");
        }
    });
    let result = main_loop(&io, &mut state, &mut learning, tick_period, skill).await;
    learning.shutdown(Duration::from_secs(5));
    info!(
        "cdmp node stopping ({} trajectories published)",
        state.trajectories
    );
    // Drop order: readers and writers, then the node (which tells the spinner to stop), then wait
    // for the spinner, then the participant, so that RustDDS can tell its peers we are leaving.
    drop(io);
    drop(node);
    if tokio::time::timeout(Duration::from_secs(2), spin_task)
        .await
        .is_err()
    {
        warn!("the ros2 spinner did not stop within 2 s");
    }
    drop(context);
    result
}
