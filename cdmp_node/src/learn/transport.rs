//! Rollouts to several sim bridges at once: a [`Transport`] (one `ExecuteRollout` call to one
//! bridge) and [`dispatch`], which spreads a batch over the live bridges with a per-request
//! timeout, retries a rollout whose bridge died or hung on another live bridge, and fails with a
//! clear error when none is left. It never waits longer than `timeout` per attempt, and every
//! failed attempt retires a bridge, so a batch ends after at most `n_bridges` failures.
//!
//! [`RosTransport`] is the real one (ros2-client service clients, `ServiceMapping::Enhanced` for
//! rclpy servers, one client per bridge namespace, one request in flight per client); tests use a
//! fake.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::future::Future;
use std::time::Duration;

use anyhow::{anyhow, Result};
use futures::FutureExt;
use ros2_client::qos::{History, Reliability, WhenFull};
use ros2_client::{Name, Node, ServiceMapping, ServiceTypeName};

use crate::ros::msgs::{ExecuteRolloutRequest, ExecuteRolloutResponse};

/// Why one call failed.
#[derive(Debug, Clone, PartialEq)]
pub enum CallError {
    /// The bridge could not be reached or the DDS call failed (the bridge is retired).
    Transport(String),
    /// The bridge answered `success = false` (the request itself is bad: not retried).
    Rejected(String),
}

/// One `ExecuteRollout` call to bridge `bridge` (an index into the configured namespaces).
pub trait Transport {
    /// Number of bridges.
    fn n_bridges(&self) -> usize;
    /// Name of bridge `i` (its namespace) for messages.
    fn name(&self, i: usize) -> String;
    /// Sends `req` to bridge `i` and waits for its reply (no timeout here: [`dispatch`] adds it).
    fn call(
        &self,
        i: usize,
        req: &ExecuteRolloutRequest,
    ) -> impl Future<Output = std::result::Result<ExecuteRolloutResponse, CallError>>;
}

/// What happened to one attempt (for the log and the tests).
#[derive(Debug, Clone, PartialEq)]
pub struct Attempt {
    /// Index of the rollout in the batch.
    pub rollout: usize,
    /// Bridge index.
    pub bridge: usize,
    /// `None`: replied; `Some(reason)`: failed (timed out, transport error).
    pub failure: Option<String>,
}

/// Runs the batch `reqs` over the bridges marked alive in `alive` (at most one request in
/// flight per bridge). A bridge that times out (after `timeout`) or fails is marked dead and
/// its rollout goes back to the queue for another live bridge. Returns the replies in order.
///
/// # Errors
/// A rejected request (the bridge's message, not retried), or no live bridge left (naming every
/// failure).
pub async fn dispatch<T: Transport>(
    t: &T,
    alive: &mut [bool],
    reqs: &[ExecuteRolloutRequest],
    timeout: Duration,
    attempts: &mut Vec<Attempt>,
) -> Result<Vec<ExecuteRolloutResponse>> {
    if alive.len() != t.n_bridges() {
        return Err(anyhow!(
            "{} alive flags for {} bridges",
            alive.len(),
            t.n_bridges()
        ));
    }
    let results: RefCell<Vec<Option<ExecuteRolloutResponse>>> =
        RefCell::new(vec![None; reqs.len()]);
    let queue: RefCell<VecDeque<usize>> = RefCell::new((0..reqs.len()).collect());
    let rejected: RefCell<Option<String>> = RefCell::new(None);
    let log: RefCell<Vec<Attempt>> = RefCell::new(Vec::new());
    let mut failures: Vec<String> = Vec::new();
    loop {
        if queue.borrow().is_empty() {
            break;
        }
        let live: Vec<usize> = (0..alive.len()).filter(|&b| alive[b]).collect();
        if live.is_empty() {
            attempts.extend(log.into_inner());
            let left = queue.borrow().len();
            return Err(anyhow!(
                "no live sim bridge left ({} of {} rollouts of the update not executed): {}",
                left,
                reqs.len(),
                if failures.is_empty() {
                    "no bridge configured or alive".to_string()
                } else {
                    failures.join("; ")
                }
            ));
        }
        // one worker per live bridge, each taking rollouts from the queue until it is empty or
        // its bridge fails
        let workers = live.iter().map(|&b| {
            let (results, queue, rejected, log) = (&results, &queue, &rejected, &log);
            async move {
                loop {
                    if rejected.borrow().is_some() {
                        return None;
                    }
                    let i = queue.borrow_mut().pop_front()?;
                    let call = t.call(b, &reqs[i]).fuse();
                    let mut timer = Box::pin(tokio::time::sleep(timeout)).fuse();
                    futures::pin_mut!(call);
                    let outcome = futures::select! {
                        r = call => r,
                        _ = timer => Err(CallError::Transport(format!(
                            "no reply within {:.1} s", timeout.as_secs_f64()))),
                    };
                    match outcome {
                        Ok(resp) => {
                            log.borrow_mut().push(Attempt {
                                rollout: i,
                                bridge: b,
                                failure: None,
                            });
                            results.borrow_mut()[i] = Some(resp);
                        }
                        Err(CallError::Rejected(m)) => {
                            log.borrow_mut().push(Attempt {
                                rollout: i,
                                bridge: b,
                                failure: Some(format!("rejected: {m}")),
                            });
                            *rejected.borrow_mut() = Some(format!(
                                "sim bridge '{}' rejected rollout {}: {m}",
                                t.name(b),
                                i + 1
                            ));
                            return None;
                        }
                        Err(CallError::Transport(m)) => {
                            log.borrow_mut().push(Attempt {
                                rollout: i,
                                bridge: b,
                                failure: Some(m.clone()),
                            });
                            queue.borrow_mut().push_front(i);
                            return Some((b, m));
                        }
                    }
                }
            }
        });
        let dead = futures::future::join_all(workers).await;
        for (b, m) in dead.into_iter().flatten() {
            alive[b] = false;
            let msg = format!("bridge '{}' retired: {m}", t.name(b));
            log::warn!("{msg}");
            failures.push(msg);
        }
        if let Some(m) = rejected.borrow_mut().take() {
            attempts.extend(log.into_inner());
            return Err(anyhow!(m));
        }
    }
    attempts.extend(log.into_inner());
    results
        .into_inner()
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.ok_or_else(|| anyhow!("rollout {} has no reply", i + 1)))
        .collect()
}

/// The service type of the bridge.
pub fn execute_rollout_type() -> ServiceTypeName {
    ServiceTypeName::new("cdmp_msgs", "ExecuteRollout")
}

/// ros2-client service clients of `<ns>/sim/execute_rollout`, one per bridge namespace.
pub struct RosTransport {
    names: Vec<String>,
    clients: Vec<ros2_client::Client<ExecuteRolloutRequest, ExecuteRolloutResponse>>,
}

/// `<ns>/sim/execute_rollout` as an absolute name (`""` or `"/"`: no namespace).
pub fn service_name(ns: &str) -> String {
    let ns = ns.trim().trim_matches('/');
    if ns.is_empty() {
        "/sim/execute_rollout".into()
    } else {
        format!("/{ns}/sim/execute_rollout")
    }
}

impl RosTransport {
    /// One client per namespace in `namespaces`, created on `node`.
    ///
    /// # Errors
    /// A bad namespace (named) or a DDS error.
    pub fn new(node: &mut Node, namespaces: &[String]) -> Result<Self> {
        let qos = ros2_client::QosProfile::publisher_default()
            .reliability(Reliability::Reliable {
                when_full: WhenFull::Wait(Duration::from_millis(100)),
            })
            .history(History::KeepLast { depth: 10 });
        let mut clients = Vec::with_capacity(namespaces.len());
        for ns in namespaces {
            let full = service_name(ns);
            let name = Name::parse(&full)
                .map_err(|e| anyhow!("bridge namespace '{ns}': bad service name {full}: {e:?}"))?;
            let c = node
                .create_client::<ExecuteRolloutRequest, ExecuteRolloutResponse>(
                    ServiceMapping::Enhanced,
                    &name,
                    &execute_rollout_type(),
                    qos.clone(),
                    qos.clone(),
                )
                .map_err(|e| anyhow!("cannot create the client of {full}: {e:?}"))?;
            clients.push(c);
        }
        Ok(Self {
            names: namespaces.to_vec(),
            clients,
        })
    }

    /// Waits until every bridge's service is matched or `deadline` passes; returns which ones
    /// matched (then waits `settle` for the first samples, see recipes/ros2.md).
    pub async fn wait_for_bridges(
        &self,
        node: &Node,
        deadline: Duration,
        settle: Duration,
    ) -> Vec<bool> {
        let waits = self.clients.iter().map(|c| async move {
            let w = c.wait_for_service(node).fuse();
            let mut timer = Box::pin(tokio::time::sleep(deadline)).fuse();
            futures::pin_mut!(w);
            futures::select! {
                _ = w => true,
                _ = timer => false,
            }
        });
        let ok = futures::future::join_all(waits).await;
        if ok.iter().any(|&b| b) {
            tokio::time::sleep(settle).await;
        }
        ok
    }
}

impl Transport for RosTransport {
    fn n_bridges(&self) -> usize {
        self.clients.len()
    }

    fn name(&self, i: usize) -> String {
        self.names.get(i).cloned().unwrap_or_default()
    }

    async fn call(
        &self,
        i: usize,
        req: &ExecuteRolloutRequest,
    ) -> std::result::Result<ExecuteRolloutResponse, CallError> {
        let c = self
            .clients
            .get(i)
            .ok_or_else(|| CallError::Transport(format!("no bridge {i}")))?;
        let id = c
            .async_send_request(req.clone())
            .await
            .map_err(|e| CallError::Transport(format!("sending the request failed: {e:?}")))?;
        let resp = c
            .async_receive_response(id)
            .await
            .map_err(|e| CallError::Transport(format!("receiving the reply failed: {e:?}")))?;
        if resp.success {
            Ok(resp)
        } else {
            Err(CallError::Rejected(resp.message))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// Bridge behaviours of the fake.
    #[derive(Clone, Copy, PartialEq)]
    enum Mode {
        Ok,
        Hang,
        Fail,
        Reject,
    }

    struct Fake {
        modes: Vec<Mode>,
        calls: Cell<usize>,
        /// in flight per bridge, to check "one request at a time"
        busy: RefCell<Vec<bool>>,
    }

    impl Fake {
        fn new(modes: Vec<Mode>) -> Self {
            let n = modes.len();
            Self {
                modes,
                calls: Cell::new(0),
                busy: RefCell::new(vec![false; n]),
            }
        }
    }

    impl Transport for Fake {
        fn n_bridges(&self) -> usize {
            self.modes.len()
        }
        fn name(&self, i: usize) -> String {
            format!("b{i}")
        }
        async fn call(
            &self,
            i: usize,
            req: &ExecuteRolloutRequest,
        ) -> std::result::Result<ExecuteRolloutResponse, CallError> {
            assert!(
                !self.busy.borrow()[i],
                "two requests in flight on bridge {i}"
            );
            self.busy.borrow_mut()[i] = true;
            self.calls.set(self.calls.get() + 1);
            tokio::time::sleep(Duration::from_millis(5)).await;
            let r = match self.modes[i] {
                Mode::Ok => Ok(ExecuteRolloutResponse {
                    success: true,
                    message: req.scene.clone(), // echo, to check the order of replies
                    ..Default::default()
                }),
                Mode::Hang => {
                    tokio::time::sleep(Duration::from_secs(3600)).await;
                    unreachable!()
                }
                Mode::Fail => Err(CallError::Transport("connection lost".into())),
                Mode::Reject => Err(CallError::Rejected("trajectory: bad".into())),
            };
            self.busy.borrow_mut()[i] = false;
            r
        }
    }

    fn reqs(n: usize) -> Vec<ExecuteRolloutRequest> {
        (0..n)
            .map(|i| ExecuteRolloutRequest {
                scene: format!("r{i}"),
                ..Default::default()
            })
            .collect()
    }

    fn run(
        modes: Vec<Mode>,
        n: usize,
    ) -> (Result<Vec<ExecuteRolloutResponse>>, Vec<bool>, Vec<Attempt>) {
        let f = Fake::new(modes);
        let mut alive = vec![true; f.n_bridges()];
        let mut att = Vec::new();
        let r = crate::ros::block_on(dispatch(
            &f,
            &mut alive,
            &reqs(n),
            Duration::from_millis(200),
            &mut att,
        ));
        (r, alive, att)
    }

    #[test]
    fn all_replies_in_order_over_all_bridges() {
        let (r, alive, att) = run(vec![Mode::Ok, Mode::Ok, Mode::Ok], 5);
        let r = r.unwrap();
        let names: Vec<_> = r.iter().map(|x| x.message.as_str()).collect();
        assert_eq!(names, ["r0", "r1", "r2", "r3", "r4"]);
        assert_eq!(alive, [true; 3]);
        // every bridge took part
        for b in 0..3 {
            assert!(att.iter().any(|a| a.bridge == b));
        }
    }

    #[test]
    fn a_hanging_bridge_times_out_and_its_rollout_moves() {
        let t0 = std::time::Instant::now();
        let (r, alive, att) = run(vec![Mode::Hang, Mode::Ok], 4);
        assert_eq!(r.unwrap().len(), 4);
        assert_eq!(alive, [false, true]);
        assert!(t0.elapsed() < Duration::from_secs(2));
        let failed: Vec<_> = att.iter().filter(|a| a.failure.is_some()).collect();
        assert_eq!(failed.len(), 1);
        assert!(failed[0]
            .failure
            .as_ref()
            .unwrap()
            .contains("no reply within"));
        // the rollout of the hung bridge was done by the other one
        assert!(att
            .iter()
            .any(|a| a.rollout == failed[0].rollout && a.bridge == 1 && a.failure.is_none()));
    }

    #[test]
    fn no_bridge_left_is_a_clear_error() {
        let (r, alive, _) = run(vec![Mode::Fail, Mode::Hang], 3);
        let e = r.unwrap_err().to_string();
        assert!(e.contains("no live sim bridge left"), "{e}");
        assert!(e.contains("'b0'") && e.contains("connection lost"), "{e}");
        assert!(e.contains("'b1'") && e.contains("no reply within"), "{e}");
        assert_eq!(alive, [false, false]);
        // dead bridges are not called again
        let f = Fake::new(vec![Mode::Ok]);
        let mut alive = vec![false];
        let r = crate::ros::block_on(dispatch(
            &f,
            &mut alive,
            &reqs(2),
            Duration::from_millis(100),
            &mut Vec::new(),
        ));
        assert!(r.is_err());
        assert_eq!(f.calls.get(), 0);
    }

    #[test]
    fn a_rejection_is_not_retried() {
        let (r, alive, _) = run(vec![Mode::Reject, Mode::Ok], 1);
        let e = r.unwrap_err().to_string();
        assert!(
            e.contains("rejected rollout 1") && e.contains("trajectory: bad"),
            "{e}"
        );
        assert_eq!(alive, [true, true]);
    }

    #[test]
    fn service_names() {
        assert_eq!(service_name(""), "/sim/execute_rollout");
        assert_eq!(service_name("/"), "/sim/execute_rollout");
        assert_eq!(service_name("ns1"), "/ns1/sim/execute_rollout");
        assert_eq!(service_name("/a/b/"), "/a/b/sim/execute_rollout");
    }
}
