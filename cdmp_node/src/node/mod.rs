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
mod param_changes;
pub mod params;
pub mod state;
pub mod validate;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context as _, Result};
use futures::StreamExt;
use log::{info, warn};
use ros2_client::{Node, NodeName, Publisher, QosProfile, Server, Subscription};

use crate::ros::args::RosArgs;
use crate::ros::names::{Names, Remap};
use crate::ros::{best_effort, domain_id, reliable, topic_name};

use crate::ros::msgs::{self as msgs, type_names, DiagnosticArray, DiagnosticStatus, KeyValue};
use cdmp::planning::{ArmModel, GoalSolver};
use config::{Mode, NodeConfig};
use param_changes::ParamChanges;
use state::{Level, NodeState, Output, Status, Topics};

/// Arguments of `cdmp node`; the standard ROS 2 arguments follow `--ros-args` (see
/// [`crate::ros::args`]).
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "ROS 2 arguments: --ros-args [-r from:=to] [-r __ns:=/ns] \
[-r __node:=name] [-p name:=value] [--params-file file.yaml] [--log-level level] [--]"
)]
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
    topics: Topics,
    trajectory: Publisher<msgs::JointTrajectory>,
    status: Publisher<DiagnosticArray>,
}

impl Outputs {
    fn publish(&self, out: Vec<Output>) {
        for o in out {
            match o {
                Output::Trajectory(t) => {
                    if let Err(e) = self.trajectory.publish(t) {
                        warn!("publishing {} failed: {e:?}", self.topics.trajectory);
                    }
                }
                Output::Status(s) => {
                    match s.level {
                        Level::Error => warn!("{}: {}", s.input, s.message),
                        _ => info!("{}: {}", s.input, s.message),
                    }
                    if let Err(e) = self.status.publish(to_diagnostic(&self.node_name, &s)) {
                        warn!("publishing {} failed: {e:?}", self.topics.status);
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
    let cfg = crate::paths::load(robot_toml, cdmp::RobotConfig::from_toml_str)
        .with_context(|| format!("kinematics.robot = {}", robot_toml.display()))?;
    let root = crate::paths::repo_root_of(robot_toml);
    let (_, chain) = crate::paths::load_chain(&cfg, &root)
        .with_context(|| format!("loading the URDF of {}", robot_toml.display()))?;
    ArmModel::new(&cfg, chain, joints, capsules, field_factor)
        .with_context(|| format!("the arm of {}", robot_toml.display()))
}

/// The node's state from its config: planner, IK (with `[kinematics]`) and link coupling. With a
/// kinematic model the hardware limits are the URDF's, exactly (`[joints]` may only narrow them).
fn build_state(mut cfg: NodeConfig) -> Result<(NodeState, Option<ArmModel>)> {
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
    let model = arm.as_ref().map(|(a, _)| a.clone());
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
    Ok((state, model))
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
    cancel: Subscription<msgs::Empty>,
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
fn open(node: &mut Node, node_name: &str, t: Topics) -> Result<Io> {
    // commands and their answers keep up to 1000 samples: every goal of a flood reaches the
    // node (which coalesces them, each with its answer) and every answer a slow client
    let (in_qos, sensor_qos, out_qos) = (reliable(10), best_effort(1), reliable(10));
    let (commands, answers) = (reliable(1000), reliable(1000));
    let latched = reliable(1).durability(ros2_client::qos::Durability::TransientLocal);
    let learn_server = node
        .create_server::<msgs::LearnPI2Request, msgs::LearnPI2Response>(
            ros2_client::ServiceMapping::Enhanced,
            &topic_name(t.learn)?,
            &ros2_client::ServiceTypeName::new("cdmp_msgs", "LearnPI2"),
            out_qos.clone(),
            out_qos.clone(),
        )
        .map_err(dds)?;
    Ok(Io {
        goal: subscribe(node, t.goal, type_names::joint_state(), &commands)?,
        point: subscribe(node, t.goal_point, type_names::point_stamped(), &commands)?,
        obstacles: subscribe(node, t.obstacles, type_names::marker_array(), &in_qos)?,
        limits: subscribe(node, t.limits, type_names::joint_limits(), &commands)?,
        joint_states: subscribe(node, t.joint_states, type_names::joint_state(), &sensor_qos)?,
        distances: subscribe(
            node,
            t.link_distances,
            type_names::link_distance_array(),
            &sensor_qos,
        )?,
        cancel: subscribe(node, t.cancel, type_names::empty(), &commands)?,
        learn_server,
        progress: publisher(
            node,
            t.learning_progress,
            ros2_client::MessageTypeName::new("cdmp_msgs", "LearningProgress"),
            &out_qos,
        )?,
        learned: publisher(
            node,
            t.learned_trajectory,
            type_names::joint_trajectory(),
            &latched,
        )?,
        outputs: Outputs {
            node_name: node_name.to_string(),
            topics: t,
            trajectory: publisher(node, t.trajectory, type_names::joint_trajectory(), &out_qos)?,
            status: publisher(node, t.status, type_names::diagnostic_array(), &answers)?,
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
    io_topics: &Topics,
    learning: &mut crate::learn::service::LearnService,
    server: &LearnServer,
    id: ros2_client::RmwRequestId,
    req: &msgs::LearnPI2Request,
    library: &crate::skills::library::Library,
) {
    let name = io_topics.learn;
    info!(
        "{name}: task '{}', {} updates x {} rollouts, seed {}, from_skill '{}'",
        req.task, req.updates, req.rollouts_per_update, req.seed, req.from_skill
    );
    if let Some(resp) = learning.on_request(Some(id), req, library) {
        warn!("{name}: {}", resp.message);
        if let Err(e) = server.async_send_response(id, resp).await {
            warn!("{name}: reply failed: {e:?}");
        }
    }
}

/// Publishes a learning event: progress, or the end of a run (the learned skill stored in the
/// library, the reply and the learned trajectory).
async fn on_learn_event(
    io: &Io,
    ev: crate::learn::service::Event,
    skills: &mut crate::skills::Skills,
    learning: &mut crate::learn::service::LearnService,
) {
    use crate::learn::service::Event;
    let t = &io.outputs.topics;
    let (learn, progress, learned) = (t.learn, t.learning_progress, t.learned_trajectory);
    match ev {
        Event::Progress(p) => {
            if let Some(a) = learning.action.as_mut() {
                a.on_progress(&p);
            }
            if let Err(e) = io.progress.publish(p) {
                warn!("publishing {progress} failed: {e:?}");
            }
        }
        Event::Done(id, mut resp, full, file) => {
            if let Some(file) = file {
                let name = file.name.clone();
                match skills.store_learned(*file) {
                    Ok(p) => {
                        resp.message += &format!("; library skill '{name}' ({})", p.display());
                        resp.library_skill = name;
                    }
                    Err(e) => resp.message += &format!("; not stored in the library: {e:#}"),
                }
            }
            if resp.success {
                info!("{learn}: {}", resp.message)
            } else {
                warn!("{learn}: {}", resp.message)
            }
            if let Some(t) = full {
                if let Err(e) = io.learned.publish(*t) {
                    warn!("publishing {learned} failed: {e:?}");
                }
            }
            match (id, learning.action.as_mut()) {
                (Some(id), _) => {
                    if let Err(e) = io.learn_server.async_send_response(id, *resp).await {
                        warn!("{learn}: reply failed: {e:?}");
                    }
                }
                (None, Some(a)) => a.on_done(&resp),
                (None, None) => {}
            }
        }
    }
}

/// A sleep until `at`, or forever.
/// How long the skill of `--skill` waits for a subscriber of `/cdmp/trajectory`.
const SKILL_WAIT: Duration = Duration::from_secs(30);

async fn sleep_until(at: Option<Instant>) {
    match at {
        Some(t) => tokio::time::sleep_until(t.into()).await,
        None => std::future::pending().await,
    }
}

/// The main loop: every input to the state, every output published, until a stop signal.
#[allow(clippy::too_many_arguments)]
async fn main_loop(
    node: &ros2_client::Node,
    io: &Io,
    state: &mut NodeState,
    learning: &mut crate::learn::service::LearnService,
    tick_period: Duration,
    mut skill: Option<msgs::JointTrajectory>,
    params: &mut ParamChanges,
    skills: &mut crate::skills::Skills,
) -> Result<()> {
    let t = io.outputs.topics;
    let mut goals = std::pin::pin!(io.goal.async_stream());
    let mut points = std::pin::pin!(io.point.async_stream());
    let mut obstacles = std::pin::pin!(io.obstacles.async_stream());
    let mut limits = std::pin::pin!(io.limits.async_stream());
    let mut joint_states = std::pin::pin!(io.joint_states.async_stream());
    let mut distances = std::pin::pin!(io.distances.async_stream());
    let mut cancels = std::pin::pin!(io.cancel.async_stream());
    let mut learn_requests = std::pin::pin!(io.learn_server.receive_request_stream());
    let mut tick = tokio::time::interval(tick_period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    // the skill of --skill goes out 1 s after start, once /cdmp/trajectory has a subscriber
    // (it is published once, volatile: a subscriber discovered later would miss it), or after
    // SKILL_WAIT without one
    let started = Instant::now();
    let skill_at = skill.as_ref().map(|_| started + Duration::from_secs(1));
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
            r = goals.next() => input!(r, t.goal, m => state.on_goal(&m, Instant::now())),
            r = points.next() => {
                input!(r, t.goal_point, m => state.on_goal_point(&m, Instant::now()))
            }
            r = obstacles.next() => input!(r, t.obstacles, m => state.on_obstacles(&m)),
            r = limits.next() => input!(r, t.limits, m => state.on_limits(&m, Instant::now())),
            r = joint_states.next() => {
                input!(r, t.joint_states, m => state.on_joint_state(&m, Instant::now()))
            }
            r = distances.next() => {
                input!(r, t.link_distances, m => state.on_link_distances(&m, Instant::now()))
            }
            r = cancels.next() => {
                input!(r, t.cancel, _m => state.stop_motion(Instant::now(), t.cancel, "cancel"))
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
                    Some(Ok((id, req))) => on_learn_request(&io.outputs.topics, learning, &io.learn_server, id, &req, skills.library()).await,
                    Some(Err(e)) => warn!("{}: {e:?}", t.learn),
                    None => {}
                }
                Vec::new()
            }
            ev = learning.next() => {
                match ev {
                    crate::learn::service::Next::Run(ev) => on_learn_event(io, ev, skills, learning).await,
                    crate::learn::service::Next::Action(ev) => learning.on_action(ev, skills.library()).await,
                }
                Vec::new()
            }
            Some(change) = params.rx.recv() => params.apply(state, change),
            ev = skills.next() => skills.handle(ev, state, Instant::now()).await,
            _ = &mut skill_due => {
                let unheard = io.outputs.trajectory.get_subscription_count(node) == 0;
                if unheard && started.elapsed() < SKILL_WAIT {
                    skill_due.set(sleep_until(Some(Instant::now() + Duration::from_millis(200))));
                    Vec::new()
                } else {
                    skill_due.set(sleep_until(None));
                    skill.take().map(Output::Trajectory).into_iter().collect()
                }
            }
            r = &mut stop => {
                r?;
                // a moving arm ramps down before the node goes (then DDS has a moment to send)
                let out = state.stop_motion(Instant::now(), "signal", "SIGINT/SIGTERM");
                let moving = !out.is_empty();
                io.outputs.publish(out);
                if moving {
                    tokio::time::sleep(Duration::from_millis(300)).await;
                }
                break;
            }
        };
        skills.observe(&out);
        io.outputs.publish(out);
    }
    Ok(())
}

/// Runs the node until SIGINT or SIGTERM.
pub fn run(args: &NodeArgs, ros: &RosArgs) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    runtime.block_on(run_async(args, ros))
}

/// `[node] name` and `namespace` of the TOML file (defaults when absent), before any checks:
/// the node's fully qualified name selects the entries of `--params-file` files.
fn toml_node_names(path: &std::path::Path) -> Result<(String, String)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read node config {}", path.display()))?;
    let v: toml::Value =
        toml::from_str(&text).with_context(|| format!("invalid node config {}", path.display()))?;
    let get = |k: &str, d: &str| {
        v.get("node")
            .and_then(|n| n.get(k))
            .and_then(|x| x.as_str())
            .unwrap_or(d)
            .to_string()
    };
    Ok((get("name", "cdmp"), get("namespace", "/cdmp")))
}

/// The node config with the ROS arguments applied: `__node` and `__ns` over `[node]`, then
/// `--params-file` files and `-p` over the TOML values (see [`params`]), and the node's names
/// (the command line's remap rules first, then `[node] remaps`).
pub fn configure(args: &NodeArgs, ros: &RosArgs) -> Result<(NodeConfig, Names)> {
    let (toml_name, toml_ns) = toml_node_names(&args.config)?;
    let name = ros.node_name.clone().unwrap_or(toml_name);
    let namespace = ros.namespace.clone().unwrap_or(toml_ns);
    let fqn = Names::new(&namespace, &name, Vec::new())
        .context("node.name / node.namespace")?
        .fully_qualified();
    let mut overrides = Vec::new();
    for f in &ros.params_files {
        overrides.extend(params::load_params_file(f, &fqn)?);
    }
    for (n, v) in &ros.params {
        overrides.push(params::Override {
            name: n.clone(),
            value: v.clone(),
            source: "--ros-args -p".into(),
        });
    }
    if let Some(o) = overrides
        .iter()
        .find(|o| o.name == "node.name" || o.name == "node.namespace")
    {
        bail!(
            "parameter {} (from {}): the node's name and namespace are set with \
             --ros-args -r __node:=NAME / -r __ns:=/NS",
            o.name,
            o.source
        );
    }
    let mut cfg = NodeConfig::load_with(&args.config, &overrides)?;
    cfg.node.name = name;
    cfg.node.namespace = namespace;
    let mut remaps = ros.remaps.clone();
    for (i, r) in cfg.node.remaps.iter().enumerate() {
        remaps.push(Remap::parse(r, &format!("node.remaps[{i}]"))?);
    }
    let names = Names::new(&cfg.node.namespace, &cfg.node.name, remaps)?;
    Ok((cfg, names))
}

async fn run_async(args: &NodeArgs, ros: &RosArgs) -> Result<()> {
    let (cfg, names) = configure(args, ros)?;
    let topics = Topics::resolve(&names)?;
    let domain = domain_id()?;
    // learning: the learn service runs in a thread of its own; a skill file to replay
    let mut learning = crate::learn::service::LearnService::new(
        args.learn_config.as_deref(),
        &args.config,
        domain,
    )?;
    let skill = load_skill(args, &cfg)?;
    let (mut state, arm) = build_state(cfg.clone())?;
    state.set_topics(topics);
    let (options, mut param_changes) = ParamChanges::serve(state.config(), arm.clone());
    let (context, discovery) = crate::ros::discovery::context(domain)?;
    info!(
        "DDS participant on ROS_DOMAIN_ID {domain}: {}",
        discovery.describe()
    );
    let mut node = context
        .new_node(
            NodeName::new(&cfg.node.namespace, &cfg.node.name)
                .map_err(|e| anyhow!("node.name / node.namespace: {e:?}"))?,
            options,
        )
        .map_err(|e| anyhow!("cannot create the ROS node: {e:?}"))?;
    let io = open(&mut node, &cfg.node.name, topics)?;
    let mut skills =
        crate::skills::Skills::open(&mut node, &names, &cfg.skills, &args.config, arm)?;
    learning.action = Some(crate::learn::action::LearnAction::open(&mut node, &names)?);
    let tick_period = match cfg.node.mode {
        Mode::Plan => Duration::from_millis(50),
        Mode::Online => Duration::from_secs_f64(cfg.online.period_s),
    };
    info!(
        "cdmp node {} on ROS_DOMAIN_ID {domain}, mode {:?}, {} joints, plans of {} s at dt {} s; \
         in: {}, {}, {}, {}, {}, {}; out: {}, {}; service {}",
        names.fully_qualified(),
        cfg.node.mode,
        cfg.joints.names.len(),
        cfg.plan.duration_s,
        cfg.plan.dt_s,
        topics.goal,
        topics.goal_point,
        topics.obstacles,
        topics.limits,
        topics.joint_states,
        topics.link_distances,
        topics.trajectory,
        topics.status,
        topics.learn
    );
    let spinner = node.spinner().map_err(dds)?;
    let spin_task = tokio::spawn(async move {
        if let Err(e) = spinner.spin().await {
            warn!("ros2 spinner stopped: {e:?}");
        }
    });
    let result = main_loop(
        &node,
        &io,
        &mut state,
        &mut learning,
        tick_period,
        skill,
        &mut param_changes,
        &mut skills,
    )
    .await;
    learning.shutdown(Duration::from_secs(5));
    info!(
        "cdmp node stopping ({} trajectories published)",
        state.trajectories
    );
    // Drop order: readers and writers, then the node (which tells the spinner to stop), then wait
    // for the spinner, then the participant, so that RustDDS can tell its peers we are leaving.
    drop(skills);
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
