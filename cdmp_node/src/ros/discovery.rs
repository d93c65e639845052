//! How far the node's and the learner's DDS participants look for peers, as ROS 2 defines
//! it: `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_STATIC_PEERS`, read the way rmw reads them,
//! mapped onto the vendored RustDDS's participant builder (docs/dds.md, "Discovery range").
//!
//! | range | multicast | SPDP by unicast to | interfaces (discovery and data) |
//! |---|---|---|---|
//! | `SUBNET` (unset, empty), `SYSTEM_DEFAULT` | every interface | this host, static peers | all |
//! | `LOCALHOST` | none | this host | loopback only |
//! | `LOCALHOST` + static peers | none | this host, static peers | all |
//! | `OFF` | none | nobody (static peers ignored) | loopback only |

use std::net::{IpAddr, Ipv4Addr, ToSocketAddrs};

use anyhow::{anyhow, bail, Result};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::Context;

/// `ROS_AUTOMATIC_DISCOVERY_RANGE`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Range {
    /// Every peer reachable by multicast (the ROS 2 default).
    Subnet,
    /// Peers on this host only.
    Localhost,
    /// No discovery at all, not even on this host.
    Off,
    /// RustDDS's own defaults (the same as `Subnet` here).
    SystemDefault,
}

/// The discovery settings of a participant.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Discovery {
    /// How far automatic discovery goes.
    pub range: Range,
    /// `ROS_STATIC_PEERS`, resolved to addresses.
    pub static_peers: Vec<IpAddr>,
}

impl Discovery {
    /// The settings of the environment (`ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_STATIC_PEERS`).
    ///
    /// # Errors
    /// An unknown range, an address that does not resolve (each named).
    pub fn from_env() -> Result<Self> {
        let range = std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").ok();
        let peers = std::env::var("ROS_STATIC_PEERS").ok();
        Self::parse(range.as_deref(), peers.as_deref())
    }

    /// Parses the two variables' values (`None`: unset). The range is case-sensitive, as in
    /// rcl; unset or empty is `SUBNET`. Peers are `;`-separated addresses or host names; empty
    /// entries are skipped.
    ///
    /// # Errors
    /// An unknown range, an address that does not resolve (each named).
    pub fn parse(range: Option<&str>, peers: Option<&str>) -> Result<Self> {
        let range = match range.map(str::trim) {
            None | Some("") | Some("SUBNET") => Range::Subnet,
            Some("LOCALHOST") => Range::Localhost,
            Some("OFF") => Range::Off,
            Some("SYSTEM_DEFAULT") => Range::SystemDefault,
            Some(other) => bail!(
                "ROS_AUTOMATIC_DISCOVERY_RANGE = '{other}' is not one of SUBNET, LOCALHOST, OFF, \
                 SYSTEM_DEFAULT"
            ),
        };
        let mut static_peers = Vec::new();
        for entry in peers.unwrap_or("").split(';').map(str::trim) {
            if entry.is_empty() {
                continue;
            }
            let ip = match entry.parse::<IpAddr>() {
                Ok(ip) => ip,
                Err(_) => resolve(entry)?,
            };
            if !static_peers.contains(&ip) {
                static_peers.push(ip);
            }
        }
        Ok(Self {
            range,
            static_peers,
        })
    }

    /// Whether discovery and data stay on the loopback interface.
    pub fn loopback_only(&self) -> bool {
        match self.range {
            Range::Off => true,
            Range::Localhost => self.static_peers.is_empty(),
            Range::Subnet | Range::SystemDefault => false,
        }
    }

    /// One line for the start log: what is used.
    pub fn describe(&self) -> String {
        let peers = if self.static_peers.is_empty() {
            "no static peers".to_string()
        } else {
            let list: Vec<String> = self.static_peers.iter().map(|p| p.to_string()).collect();
            format!("static peers {}", list.join(";"))
        };
        match self.range {
            Range::Subnet => {
                format!("discovery range SUBNET (multicast on every interface), {peers}")
            }
            Range::SystemDefault => {
                format!("discovery range SYSTEM_DEFAULT (RustDDS defaults: multicast on every interface), {peers}")
            }
            Range::Localhost if self.static_peers.is_empty() => {
                "discovery range LOCALHOST (loopback only, for discovery and data: this host by unicast), no static peers"
                    .to_string()
            }
            Range::Localhost => {
                format!("discovery range LOCALHOST (this host by unicast, no multicast), {peers}")
            }
            Range::Off if self.static_peers.is_empty() => {
                "discovery range OFF (no discovery)".to_string()
            }
            Range::Off => format!("discovery range OFF (no discovery; {peers} ignored)"),
        }
    }

    /// The RustDDS participant builder for `domain` with these settings.
    pub fn builder(&self, domain: u16) -> DomainParticipantBuilder {
        let b = DomainParticipantBuilder::new(domain);
        let b = match self.range {
            Range::Subnet | Range::SystemDefault => b.static_peers(self.static_peers.clone()),
            Range::Localhost if self.static_peers.is_empty() => b.multicast(false),
            Range::Localhost => b.multicast(false).static_peers(self.static_peers.clone()),
            Range::Off => b.multicast(false).same_host_loopback(false),
        };
        if self.loopback_only() {
            b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
        } else {
            b
        }
    }
}

fn resolve(host: &str) -> Result<IpAddr> {
    let addrs = (host, 0).to_socket_addrs().map_err(|e| {
        anyhow!("ROS_STATIC_PEERS: '{host}' is not an address and does not resolve: {e}")
    })?;
    let all: Vec<IpAddr> = addrs.map(|a| a.ip()).collect();
    all.iter()
        .find(|a| a.is_ipv4())
        .or(all.first())
        .copied()
        .ok_or_else(|| anyhow!("ROS_STATIC_PEERS: '{host}' resolves to no address"))
}

/// A ROS 2 context on `domain` whose participant follows the environment's discovery
/// settings, and those settings (for the start log).
///
/// # Errors
/// Bad `ROS_AUTOMATIC_DISCOVERY_RANGE` / `ROS_STATIC_PEERS` (named), DDS errors.
pub fn context(domain: u16) -> Result<(Context, Discovery)> {
    let discovery = Discovery::from_env()?;
    let participant = discovery
        .builder(domain)
        .build()
        .map_err(|e| anyhow!("cannot create the DDS participant on domain {domain}: {e:?}"))?;
    let context = Context::from_domain_participant(participant)
        .map_err(|e| anyhow!("cannot create the ROS 2 context on domain {domain}: {e:?}"))?;
    Ok((context, discovery))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_as_rcl_names_them() {
        let d = |r: Option<&str>| Discovery::parse(r, None).unwrap().range;
        assert_eq!(d(None), Range::Subnet);
        assert_eq!(d(Some("")), Range::Subnet);
        assert_eq!(d(Some("SUBNET")), Range::Subnet);
        assert_eq!(d(Some("LOCALHOST")), Range::Localhost);
        assert_eq!(d(Some("OFF")), Range::Off);
        assert_eq!(d(Some("SYSTEM_DEFAULT")), Range::SystemDefault);
        let e = Discovery::parse(Some("localhost"), None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("ROS_AUTOMATIC_DISCOVERY_RANGE = 'localhost'"),
            "{e}"
        );
    }

    #[test]
    fn static_peers_are_addresses_or_names() {
        let d =
            Discovery::parse(Some("LOCALHOST"), Some("10.0.0.2; ;localhost;10.0.0.2;")).unwrap();
        assert_eq!(
            d.static_peers,
            vec![
                "10.0.0.2".parse::<IpAddr>().unwrap(),
                "127.0.0.1".parse::<IpAddr>().unwrap()
            ]
        );
        let e = Discovery::parse(None, Some("no-such-host.invalid"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("ROS_STATIC_PEERS: 'no-such-host.invalid'"),
            "{e}"
        );
    }

    #[test]
    fn loopback_only_unless_static_peers_need_the_network() {
        let d = |r: &str, p: &str| Discovery::parse(Some(r), Some(p)).unwrap();
        assert!(d("LOCALHOST", "").loopback_only());
        assert!(!d("LOCALHOST", "10.0.0.2").loopback_only());
        assert!(d("OFF", "10.0.0.2").loopback_only());
        assert!(!d("SUBNET", "").loopback_only());
        assert!(d("OFF", "10.0.0.2").describe().contains("ignored"));
        assert!(d("LOCALHOST", "").describe().contains("loopback only"));
    }
}
