//! `cdmp node`: the ROS 2 node, a thin async shell around [`state::NodeState`].
//!
//! One local smol executor runs the ros2-client spinner; the main loop `futures::select!`s over
//! the subscriptions, a timer for coalesced goals (and the online loop), and a stop signal set by
//! SIGINT/SIGTERM, so that the DDS participant is dropped cleanly and peers see the node leave.
//! `ROS_DOMAIN_ID` is read here (ros2-client's `Context::new` ignores it).

pub mod config;
pub mod state;
pub mod validate;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context as _, Result};
use futures::{FutureExt, StreamExt};
use log::{info, warn};
use ros2_client::{Context, ContextOptions, NodeName, NodeOptions, Publisher, QosProfile};

use crate::ros::{best_effort, domain_id, reliable, topic_name};
use smol::Timer;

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

/// Runs the node until SIGINT or SIGTERM.
pub fn run(args: &NodeArgs) -> Result<()> {
    let cfg = NodeConfig::load(&args.config)?;
    let domain = domain_id()?;
    // learning (issue 6): /cdmp/learn runs in a thread of its own; a skill file to replay
    let mut learning = crate::learn::service::LearnService::new(
        args.learn_config.as_deref(),
        &args.config,
        domain,
    )?;
    let skill = match &args.skill {
        Some(p) => {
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
            Some(crate::learn::service::skill_trajectory(&s))
        }
        None => None,
    };
    let (stop_tx, stop_rx) = smol::channel::bounded::<()>(1);
    ctrlc::set_handler(move || {
        let _ = stop_tx.try_send(());
    })
    .context("cannot install the SIGINT/SIGTERM handler")?;

    let context = Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| anyhow!("cannot create the DDS participant on domain {domain}: {e:?}"))?;
    let mut node = context
        .new_node(
            NodeName::new(&cfg.node.namespace, &cfg.node.name)
                .map_err(|e| anyhow!("node.name / node.namespace: {e:?}"))?,
            NodeOptions::new().enable_rosout(true),
        )
        .map_err(|e| anyhow!("cannot create the ROS node: {e:?}"))?;

    let dds = |e| anyhow!("DDS: {e:?}");
    let topic = |node: &mut ros2_client::Node, name: &str, ty, qos: &QosProfile| {
        node.create_topic(&topic_name(name)?, ty, qos).map_err(dds)
    };
    let in_qos = reliable(10);
    let sensor_qos = best_effort(1);
    let out_qos = reliable(10);
    let t_goal = topic(&mut node, topics::GOAL, type_names::joint_state(), &in_qos)?;
    let t_point = topic(
        &mut node,
        topics::GOAL_POINT,
        type_names::point_stamped(),
        &in_qos,
    )?;
    let t_obst = topic(
        &mut node,
        topics::OBSTACLES,
        type_names::marker_array(),
        &in_qos,
    )?;
    let t_lim = topic(
        &mut node,
        topics::LIMITS,
        type_names::joint_limits(),
        &in_qos,
    )?;
    let t_js = topic(
        &mut node,
        topics::JOINT_STATES,
        type_names::joint_state(),
        &sensor_qos,
    )?;
    let t_ld = topic(
        &mut node,
        topics::LINK_DISTANCES,
        type_names::link_distance_array(),
        &sensor_qos,
    )?;
    let t_traj = topic(
        &mut node,
        topics::TRAJECTORY,
        type_names::joint_trajectory(),
        &out_qos,
    )?;
    let t_status = topic(
        &mut node,
        topics::STATUS,
        type_names::diagnostic_array(),
        &out_qos,
    )?;

    let s_goal = node
        .create_subscription::<msgs::JointState>(&t_goal, Some(in_qos.clone()))
        .map_err(dds)?;
    let s_point = node
        .create_subscription::<msgs::PointStamped>(&t_point, Some(in_qos.clone()))
        .map_err(dds)?;
    let s_obst = node
        .create_subscription::<msgs::MarkerArray>(&t_obst, Some(in_qos.clone()))
        .map_err(dds)?;
    let s_lim = node
        .create_subscription::<msgs::JointLimits>(&t_lim, Some(in_qos.clone()))
        .map_err(dds)?;
    let s_js = node
        .create_subscription::<msgs::JointState>(&t_js, Some(sensor_qos.clone()))
        .map_err(dds)?;
    let s_ld = node
        .create_subscription::<msgs::LinkDistanceArray>(&t_ld, Some(sensor_qos.clone()))
        .map_err(dds)?;
    let learn_server = node
        .create_server::<msgs::LearnPI2Request, msgs::LearnPI2Response>(
            ros2_client::ServiceMapping::Enhanced,
            &topic_name(crate::learn::service::LEARN_SERVICE)?,
            &ros2_client::ServiceTypeName::new("cdmp_msgs", "LearnPI2"),
            out_qos.clone(),
            out_qos.clone(),
        )
        .map_err(dds)?;
    let t_progress = topic(
        &mut node,
        crate::learn::service::PROGRESS_TOPIC,
        ros2_client::MessageTypeName::new("cdmp_msgs", "LearningProgress"),
        &out_qos,
    )?;
    let progress_pub = node
        .create_publisher::<msgs::LearningProgress>(&t_progress, Some(out_qos.clone()))
        .map_err(dds)?;
    let latched = reliable(1).durability(ros2_client::qos::Durability::TransientLocal);
    let t_learned = topic(
        &mut node,
        crate::learn::service::LEARNED_TOPIC,
        type_names::joint_trajectory(),
        &latched,
    )?;
    let learned_pub = node
        .create_publisher::<msgs::JointTrajectory>(&t_learned, Some(latched.clone()))
        .map_err(dds)?;
    let outputs = Outputs {
        node_name: cfg.node.name.clone(),
        trajectory: node
            .create_publisher(&t_traj, Some(out_qos.clone()))
            .map_err(dds)?,
        status: node
            .create_publisher(&t_status, Some(out_qos.clone()))
            .map_err(dds)?,
    };

    let mode = cfg.node.mode;
    let tick_period = match mode {
        Mode::Plan => Duration::from_millis(50),
        Mode::Online => Duration::from_secs_f64(cfg.online.period_s),
    };
    info!(
        "cdmp node '{}' on ROS_DOMAIN_ID {domain}, mode {mode:?}, {} joints, plans of {} s at dt {} s",
        cfg.node.name,
        cfg.joints.names.len(),
        cfg.plan.duration_s,
        cfg.plan.dt_s
    );
    let planner = cfg.plan.planner.build(cfg.plan.n_basis);
    let kinematics = match &cfg.kinematics {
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
    let solver: Box<dyn GoalSolver + Send> = match &kinematics {
        Some((kin, tol)) => Box::new(kin.ik(*tol)),
        None => Box::new(state::NoKinematics),
    };
    let mut state = NodeState::new(cfg, planner, solver);
    if let Some((kin, _)) = kinematics {
        state.set_link_coupling(Box::new(kin));
    }

    let executor = smol::LocalExecutor::new();
    let spinner = node.spinner().map_err(dds)?;
    let spin_task = executor.spawn(async move {
        if let Err(e) = spinner.spin().await {
            warn!("ros2 spinner stopped: {e:?}");
        }
    });

    let main_loop = async {
        let mut goals = std::pin::pin!(s_goal.async_stream());
        let mut points = std::pin::pin!(s_point.async_stream());
        let mut obstacles = std::pin::pin!(s_obst.async_stream());
        let mut limits = std::pin::pin!(s_lim.async_stream());
        let mut joint_states = std::pin::pin!(s_js.async_stream());
        let mut distances = std::pin::pin!(s_ld.async_stream());
        let mut tick = StreamExt::fuse(Timer::interval(tick_period));
        let mut due = Timer::never();
        let mut stop = std::pin::pin!(stop_rx.recv().fuse());
        let mut learn_requests = learn_server.receive_request_stream();
        let mut learn_events = std::pin::pin!(learning.rx.clone());
        let mut skill_due = match skill {
            Some(_) => Timer::after(Duration::from_secs(1)),
            None => Timer::never(),
        };
        loop {
            match state.due(Instant::now()) {
                Some(t) => due.set_at(t),
                None => due = Timer::never(),
            }
            let out = futures::select! {
                r = goals.select_next_some() => match r {
                    Ok((m, _)) => state.on_goal(&m, Instant::now()),
                    Err(e) => { warn!("{}: {e:?}", topics::GOAL); Vec::new() }
                },
                r = points.select_next_some() => match r {
                    Ok((m, _)) => state.on_goal_point(&m, Instant::now()),
                    Err(e) => { warn!("{}: {e:?}", topics::GOAL_POINT); Vec::new() }
                },
                r = obstacles.select_next_some() => match r {
                    Ok((m, _)) => state.on_obstacles(&m),
                    Err(e) => { warn!("{}: {e:?}", topics::OBSTACLES); Vec::new() }
                },
                r = limits.select_next_some() => match r {
                    Ok((m, _)) => state.on_limits(&m, Instant::now()),
                    Err(e) => { warn!("{}: {e:?}", topics::LIMITS); Vec::new() }
                },
                r = joint_states.select_next_some() => match r {
                    Ok((m, _)) => state.on_joint_state(&m, Instant::now()),
                    Err(e) => { warn!("{}: {e:?}", topics::JOINT_STATES); Vec::new() }
                },
                r = distances.select_next_some() => match r {
                    Ok((m, _)) => state.on_link_distances(&m, Instant::now()),
                    Err(e) => { warn!("{}: {e:?}", topics::LINK_DISTANCES); Vec::new() }
                },
                _ = FutureExt::fuse(&mut due) => state.on_tick(Instant::now()),
                _ = tick.select_next_some() => {
                    let now = Instant::now();
                    let mut out = state.update_coupling(now);
                    out.extend(state.on_tick(now));
                    out
                },
                r = learn_requests.select_next_some() => match r {
                    Ok((id, req)) => {
                        info!("{}: task '{}', {} updates x {} rollouts, seed {}", crate::learn::service::LEARN_SERVICE,
                              req.task, req.updates, req.rollouts_per_update, req.seed);
                        if let Some(resp) = learning.on_request(id, &req) {
                            warn!("{}: {}", crate::learn::service::LEARN_SERVICE, resp.message);
                            if let Err(e) = learn_server.async_send_response(id, resp).await {
                                warn!("{}: reply failed: {e:?}", crate::learn::service::LEARN_SERVICE);
                            }
                        }
                        Vec::new()
                    }
                    Err(e) => { warn!("{}: {e:?}", crate::learn::service::LEARN_SERVICE); Vec::new() }
                },
                ev = learn_events.select_next_some() => {
                    match ev {
                        crate::learn::service::Event::Progress(p) => {
                            if let Err(e) = progress_pub.publish(p) {
                                warn!("publishing {} failed: {e:?}", crate::learn::service::PROGRESS_TOPIC);
                            }
                        }
                        crate::learn::service::Event::Done(id, resp, full) => {
                            if resp.success { info!("{}: {}", crate::learn::service::LEARN_SERVICE, resp.message) }
                            else { warn!("{}: {}", crate::learn::service::LEARN_SERVICE, resp.message) }
                            if let Some(t) = full {
                                if let Err(e) = learned_pub.publish(*t) {
                                    warn!("publishing {} failed: {e:?}", crate::learn::service::LEARNED_TOPIC);
                                }
                            }
                            if let Err(e) = learn_server.async_send_response(id, *resp).await {
                                warn!("{}: reply failed: {e:?}", crate::learn::service::LEARN_SERVICE);
                            }
                        }
                    }
                    Vec::new()
                },
                _ = FutureExt::fuse(&mut skill_due) => {
                    skill_due = Timer::never();
                    skill.clone().map(state::Output::Trajectory).into_iter().collect()
                },
                _ = stop => break,
            };
            outputs.publish(out);
        }
    };
    smol::block_on(executor.run(main_loop));
    learning.shutdown(Duration::from_secs(5));
    drop(learn_server);
    drop(progress_pub);
    drop(learned_pub);
    info!(
        "cdmp node stopping ({} trajectories published)",
        state.trajectories
    );
    // Drop order: readers and writers, then the node (which tells the spinner to stop), then wait
    // for the spinner, then the participant, so that RustDDS can tell its peers we are leaving.
    drop((s_goal, s_point, s_obst, s_lim, s_js, s_ld));
    drop(outputs);
    drop(node);
    let stopped = smol::block_on(executor.run(async {
        futures::select! {
            _ = FutureExt::fuse(spin_task) => true,
            _ = FutureExt::fuse(Timer::after(Duration::from_secs(2))) => false,
        }
    }));
    if !stopped {
        warn!("the ros2 spinner did not stop within 2 s");
    }
    drop(executor);
    drop(context);
    Ok(())
}
