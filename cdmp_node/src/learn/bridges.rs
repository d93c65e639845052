//! The learner's DDS side ([`RosBridges`]): a participant, a node and one `ExecuteRollout`
//! client per bridge namespace, with the spinner on a tokio runtime of its own.

use std::time::Duration;

use anyhow::{anyhow, Context as _, Result};
use ros2_client::{Context, Node, NodeName, NodeOptions};

use super::transport::RosTransport;

/// A DDS participant and node with one `ExecuteRollout` client per bridge namespace; the
/// spinner runs on a tokio runtime of its own until this is dropped.
pub struct RosBridges {
    /// The clients.
    pub transport: RosTransport,
    node: Node,
    runtime: tokio::runtime::Runtime,
    _context: Context,
}

impl RosBridges {
    /// Connects to the bridges `namespaces` on the domain `domain` as node `name`.
    ///
    /// # Errors
    /// DDS errors, bad names.
    pub fn new(domain: u16, name: &str, namespaces: &[String]) -> Result<Self> {
        let (context, discovery) = crate::ros::discovery::context(domain)?;
        log::info!(
            "learner's DDS participant on ROS_DOMAIN_ID {domain}: {}",
            discovery.describe()
        );
        let mut node = context
            .new_node(
                NodeName::new("/", name).map_err(|e| anyhow!("node name '{name}': {e:?}"))?,
                NodeOptions::new().enable_rosout(false),
            )
            .map_err(|e| anyhow!("cannot create the ROS node: {e:?}"))?;
        let transport = RosTransport::new(&mut node, namespaces)?;
        let spinner = node.spinner().map_err(|e| anyhow!("DDS: {e:?}"))?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("cdmp-learn-spin")
            .enable_all()
            .build()
            .context("cannot start the learner's tokio runtime")?;
        runtime.spawn(async move {
            if let Err(e) = spinner.spin().await {
                log::warn!("ros2 spinner of the learner stopped: {e:?}");
            }
        });
        Ok(Self {
            transport,
            node,
            runtime,
            _context: context,
        })
    }

    /// Waits for the bridges' services (at most `deadline`); returns which answered.
    pub fn wait(&self, deadline: Duration) -> Vec<bool> {
        self.runtime.block_on(self.transport.wait_for_bridges(
            &self.node,
            deadline,
            Duration::from_millis(500),
        ))
    }
}
