"""The team as separate computers: each defender's ``formpursuit-launch --only d<i>`` (its defender and its
safety layer) in a network namespace of its own, the station (simulator, attacker and its safety layer) in
another, all joined by veth links to a bridge in a further namespace (``formpursuit_nodes.launch.lan``); DDS
only over UDP between the hosts' addresses (each host's Fast DDS profile: UDPv4 on its own address, static
peers, no shared memory).  The team must capture, as on one machine.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.launch.lan import LanHost, run_lan, udp_peers_profile
from formpursuit_nodes.launch.processes import loopback_env, probe_netns

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def team_hosts(tmp_path: Path, defenders: int, seed: int, launch_args: list[str]) -> list[LanHost]:
    """The station (waited for) and one host per defender, every one running the same launcher command
    but for ``--only``."""
    base = [sys.executable, "-m", "formpursuit_nodes.launch.launcher", "--defenders", str(defenders),
            "--seed", str(seed), *launch_args]
    station = LanHost("station", [*base, "--only", "station,a", "--result-file",
                                  str(tmp_path / "result.json")],
                      wait=True, stdout=str(tmp_path / "station.log"))
    robots = [LanHost(f"d{i}", [*base, "--only", f"d{i}"], stdout=str(tmp_path / f"d{i}.log"))
              for i in range(defenders)]
    return [station, *robots]


def test_the_profile_is_udp_only_on_the_hosts_address() -> None:
    text = udp_peers_profile("10.213.0.2", ["10.213.0.1", "10.213.0.2"])
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in text and "SHM" not in text
    assert text.count("<locator>") == 2 and "<address>10.213.0.2</address>" in text
    assert "127.0.0.1" not in text


def test_a_team_of_separate_computers_captures_over_udp(tmp_path: Path) -> None:
    if not probe_netns().available:
        pytest.skip("no network namespace here")
    defenders = 6
    hosts = team_hosts(tmp_path, defenders, seed=0, launch_args=["--policy", "actor", "--timeout", "40"])
    res = run_lan(hosts, timeout_s=150, env=loopback_env(log_dir=tmp_path / "ros_log"), work_dir=tmp_path)
    logs = {h.name: Path(h.stdout).read_text(errors="replace") for h in hosts if h.stdout}
    assert not res.timed_out and res.returncode == 0, (res, logs["station"][-3000:])
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["state"] == "captured", (result, logs["station"][-3000:])
    assert res.returncodes["station"] == 0
    # every robot ran on its own computer: its own launcher started exactly its defender and safety layer
    for i in range(defenders):
        log = logs[f"d{i}"]
        started = [ln.split()[2] for ln in log.splitlines() if ln.startswith("formpursuit-launch: started")]
        assert started == [f"d{i}_safety", f"d{i}"], (i, started, log[-2000:])
        assert "episode running" in log and "episode ended: captured" in log, log[-2000:]
        assert f"[d{i}_safety]" in log and "forwarded" in log
    station = logs["station"]
    assert "[sim]" in station and "[a]" in station and "[d0]" not in station
    print(f"separate computers: captured at t = {result['time_s']:.2f} s by d{result['capturer_id']}")
