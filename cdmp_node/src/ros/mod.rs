//! The ROS 2 side shared by the node and the learner: message types, conversions, QoS profiles,
//! names, the DDS domain id and logging.

pub mod args;
pub mod convert;
pub mod discovery;
pub mod msgs;
pub mod names;

use std::time::Duration;

use anyhow::{anyhow, bail, Result};
use ros2_client::qos::{History, Reliability, WhenFull};
use ros2_client::{Name, QosProfile};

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

/// Reliable QoS keeping the last `depth` samples (writers wait up to 100 ms when full).
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(Duration::from_millis(100)),
        })
        .history(History::KeepLast { depth })
}

/// Best-effort QoS keeping the last `depth` samples (sensor data).
pub fn best_effort(depth: usize) -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast { depth })
}

/// A topic or service name, checked.
pub fn topic_name(full: &str) -> Result<Name> {
    Name::parse(full).map_err(|e| anyhow!("bad topic name {full}: {e:?}"))
}

/// Logs to stderr at `level` (`--ros-args --log-level`; `fatal` logs errors; default `info`);
/// `RUST_LOG` overrides the filter.
pub fn init_logging(level: Option<&str>) {
    let level = match level {
        Some("fatal") => "error",
        Some(l) => l,
        None => "info",
    };
    let filter = format!("{level},rustdds=warn,ros2_client=warn,ros2_client::distributions=error");
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(filter)).init();
}

/// Runs `fut` to completion on this thread's tokio runtime (current-thread, with timers; made
/// on first use). For the synchronous callers of async ROS code: the learner's thread and the
/// PI² evaluator. Not to be called from inside a tokio runtime.
pub fn block_on<F: std::future::Future>(fut: F) -> F::Output {
    thread_local! {
        static RUNTIME: tokio::runtime::Runtime = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .expect("a current-thread tokio runtime with timers");
    }
    RUNTIME.with(|rt| rt.block_on(fut))
}
