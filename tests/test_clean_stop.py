"""Clean stops with a peer connected: the node started and stopped again and again (SIGINT and
SIGTERM in turn) next to one rclpy client that stays up. Every stop exits 0, logs no ERROR, and the
client sees the node's participant leave the graph (its SPDP dispose goes out before the exit).

Cycles: 10 by default; `CDMP_CLEAN_STOP_CYCLES=50 pytest tests/test_clean_stop.py` for the long run.
Run with `source launch_scripts/env.sh` (needs target/release/cdmp).
"""
from __future__ import annotations

import os
import signal
from typing import Any

import pytest

from sim_bridge.testing import wait_for

from node_helpers import start_node

cdmp_client = pytest.importorskip("sim_bridge.client", reason="rclpy missing: source launch_scripts/env.sh")

CYCLES = int(os.environ.get("CDMP_CLEAN_STOP_CYCLES", "10"))


def node_in_graph(client: Any) -> bool:
    """Whether the client's graph holds the node /cdmp/cdmp (config/node.toml)."""
    return ("cdmp", "/cdmp") in client.node.get_node_names_and_namespaces()


def answered(client: Any) -> bool:
    """Whether the node answers a goal now (a refusal is an answer): it has matched the client."""
    st = client.wait_status(client.publish_goal(["no_such_joint"], [0.0]), timeout=1.0)
    return st is not None


def test_stops_cleanly_with_a_peer_connected(processes, cdmp_bin, tmp_path, domain_id):
    client = cdmp_client.CdmpClient(domain_id=domain_id, name="clean_stop_peer")
    failures = []
    try:
        for i in range(CYCLES):
            sig = signal.SIGINT if i % 2 == 0 else signal.SIGTERM
            node = start_node(processes, cdmp_bin, tmp_path, name=f"cdmp_node_{i}")
            wait_for(lambda: answered(client) or not node.alive(), 30.0, f"cycle {i}: the node answering")
            assert node.alive(), node.output()
            rc = node.stop(sig, timeout=10.0)
            out = node.output()
            if rc != 0 or "ERROR" in out or "cdmp node stopping" not in out:
                failures.append(f"cycle {i} ({sig.name}): exit {rc}\n{out}")
            # the participant's dispose reached the peer: it left the graph before its lease ended
            try:
                wait_for(lambda: not node_in_graph(client), 10.0, f"cycle {i}: the node leaving the graph")
            except AssertionError as e:
                failures.append(str(e))
    finally:
        client.close()
    assert not failures, f"{len(failures)} of {CYCLES} stops unclean:\n" + "\n".join(failures)
