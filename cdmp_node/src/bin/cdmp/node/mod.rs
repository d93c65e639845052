//! `cdmp node`: the ROS 2 node, a thin async shell around [`state::NodeState`].
//!
//! One local smol executor runs the ros2-client spinner; the main loop `futures::select!`s over
//! the subscriptions, a timer for coalesced goals (and the online loop), and a stop signal set by
//! SIGINT/SIGTERM, so that the DDS participant is dropped cleanly and peers see the node leave.
//! `ROS_DOMAIN_ID` is read here (ros2-client's `Context::new` ignores it).

pub mod config;
pub mod msgs;
pub mod plan;
pub mod state;
pub mod validate;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context as _, Result};
use futures::{FutureExt, StreamExt};
use log::{info, warn};
use ros2_client::qos::{History, Reliability, WhenFull};
use ros2_client::{Context, ContextOptions, Name, NodeName, NodeOptions, Publisher, QosProfile};
use smol::Timer;

use config::{Mode, NodeConfig};
use msgs::{type_names, DiagnosticArray, DiagnosticStatus, KeyValue};
use state::{topics, Level, NodeState, Output, Status};

/// Arguments of `cdmp node`.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// Node config (TOML), e.g. config/node.toml.
    #[arg(long)]
    pub config: PathBuf,
}

/// The DDS domain id: `ROS_DOMAIN_ID` if set (0..=232), else 0.
pub fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => {
            let id: u16 = s
                .trim()
                .parse()
                .map_err(|_| anyhow!("ROS_DOMAIN_ID = '{s}' is not an integer in 0..=232"))?;
            if id > 232 {
                bail!("ROS_DOMAIN_ID = {id} is out of range 0..=232");
            }
            Ok(id)
        }
    }
}

fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(Duration::from_millis(100)),
        })
        .history(History::KeepLast { depth })
}

fn best_effort(depth: usize) -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast { depth })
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

fn topic_name(full: &str) -> Result<Name> {
    Name::parse(full).map_err(|e| anyhow!("bad topic name {full}: {e:?}"))
}

/// Logs to stderr (`RUST_LOG` overrides the default filter).
pub fn init_logging() {
    env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or(
            "info,rustdds=warn,ros2_client=warn,ros2_client::distributions=error",
        ),
    )
    .init();
}

/// Runs the node until SIGINT or SIGTERM.
pub fn run(args: &NodeArgs) -> Result<()> {
    let cfg = NodeConfig::load(&args.config)?;
    let domain = domain_id()?;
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
    let planner: Box<dyn plan::Planner> = match cfg.plan.planner {
        config::PlannerKind::Cdmp => Box::new(plan::CdmpPlanner::new(cfg.plan.n_basis)),
        config::PlannerKind::CdmpCached => Box::new(plan::CdmpCachedPlanner::new(cfg.plan.n_basis)),
        config::PlannerKind::MinJerk => Box::new(plan::MinJerkExogenous),
    };
    let kinematics = match &cfg.kinematics {
        Some(k) => Some((
            plan::Kinematics::load(
                &k.robot,
                &cfg.joints.names,
                &k.capsules,
                k.link_field_factor,
            )?,
            k.ik_tolerance_m,
        )),
        None => None,
    };
    let solver: Box<dyn plan::GoalSolver> = match &kinematics {
        Some((kin, tol)) => Box::new(kin.ik(*tol)),
        None => Box::new(plan::NoKinematics),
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
                _ = stop => break,
            };
            outputs.publish(out);
        }
    };
    smol::block_on(executor.run(main_loop));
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
