"""Two ROS 2 processes in one network namespace exchange shape estimates through the codec.

Process A (``loopback_peers.py pub``) publishes at 15 Hz, with every 10th message in a wrong layout version;
process B (``loopback_peers.py sub``) decodes with ``ShapeEstimateFilter`` and writes what it got to a file.
Both run under ``python -m formpursuit_nodes.launch.processes group`` inside one ``unshare -n`` namespace, so
the only interface they can reach is ``lo``; the group also records ``ip -o addr`` and ``ip -o link`` there.
"""

from __future__ import annotations

import importlib.util
import json
import sys
import warnings
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, probe_netns, run_isolated_group

pytestmark = pytest.mark.ros

PEERS = Path(__file__).with_name("loopback_peers.py")
COUNT = 30  # valid estimates B must receive (2 s of traffic at 15 Hz)
SUB_MAX_S = 15.0  # B gives up after this long
GROUP_TIMEOUT_S = 20.0


def _load_peers() -> ModuleType:
    spec = importlib.util.spec_from_file_location("loopback_peers", PEERS)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _interface_names(ip_output: str) -> set[str]:
    """Interface names in ``ip -o addr`` / ``ip -o link`` output (``<index>: <name>[@peer][:] ...``)."""
    names = set()
    for line in ip_output.splitlines():
        parts = line.split()
        if len(parts) >= 2:
            names.add(parts[1].rstrip(":").split("@")[0])
    return names


def test_shape_estimates_cross_processes_in_one_namespace(tmp_path: Path) -> None:
    peers = _load_peers()
    out = tmp_path / "received.json"
    specs = [
        ProcessSpec("ip_addr", ["ip", "-o", "addr"], wait=True, stdout=str(tmp_path / "ip_addr.txt")),
        ProcessSpec("ip_link", ["ip", "-o", "link"], wait=True, stdout=str(tmp_path / "ip_link.txt")),
        ProcessSpec(
            "sub",
            [
                sys.executable,
                str(PEERS),
                "sub",
                "--out",
                str(out),
                "--count",
                str(COUNT),
                "--max-seconds",
                str(SUB_MAX_S),
            ],
            wait=True,
            stderr=str(tmp_path / "sub.err"),
        ),
        ProcessSpec(
            "pub",
            [sys.executable, str(PEERS), "pub", "--rate", "15", "--bad-every", "10", "--max-seconds", "25"],
            stderr=str(tmp_path / "pub.err"),
        ),
    ]
    env = loopback_env(log_dir=tmp_path / "ros_log")
    result = run_isolated_group(specs, timeout_s=GROUP_TIMEOUT_S, grace_s=2.0, env=env, work_dir=tmp_path)

    logs = {p.name: p.read_text() for p in tmp_path.glob("*.err")}
    assert result.returncode == 0, (result, logs)
    assert not result.group.timed_out, (result.group, logs)
    assert result.group.returncodes["sub"] == 0, logs
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in result.env
    assert 1 <= int(result.env["ROS_DOMAIN_ID"]) <= 101

    if result.namespaced:
        # Inside the namespace there is no interface but lo: no packet can leave the machine.
        assert _interface_names((tmp_path / "ip_addr.txt").read_text()) == {"lo"}
        assert _interface_names((tmp_path / "ip_link.txt").read_text()) == {"lo"}
    else:
        warnings.warn(f"ran without a network namespace: {result.note}", stacklevel=1)

    report = json.loads(out.read_text())
    received = report["received"]
    assert len(received) >= COUNT, report
    assert report["env"]["ROS_DOMAIN_ID"] == result.env["ROS_DOMAIN_ID"]
    ticks = [peers.tick_from_stamp(r["stamp"]) for r in received]
    assert ticks == sorted(set(ticks)), "estimates arrive once each and in order"
    for tick, r in zip(ticks, received, strict=True):
        assert tick % 10 != 9, "a wrong-version message was accepted"
        stamp, position, theta = peers.expected_estimate(tick)
        assert r["sender_id"] == peers.SENDER_ID
        assert r["stamp"] == stamp
        assert np.array_equal(r["position"], position)
        assert np.array_equal(r["theta"], theta)
    # The wrong-version messages were dropped, counted, and warned about at most once per 5 s period.
    assert report["rejected"].get("version", 0) >= 1, report["rejected"]
    assert set(report["rejected"]) == {"version"}
    assert 1 <= len(report["warnings"]) <= 1 + int(report["elapsed_s"] // 5.0)


def test_probe_reports_a_reason() -> None:
    probe = probe_netns()
    assert probe.note
    if not probe.available:
        pytest.skip(f"unshare -n unavailable here: {probe.note}")
