"""The loopback harness: environment, profile check, namespace command line and process groups (no ROS
traffic here; ``test_loopback_pubsub.py`` runs real nodes)."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_msgs_py import loopback

REPO = Path(__file__).resolve().parents[2]


def test_profile_is_the_repository_copy_and_is_loopback_only() -> None:
    path = loopback.find_loopback_profile()
    assert path == REPO / "ros" / "fastdds_loopback.xml"
    loopback.check_loopback_profile(path)


def test_profile_check_refuses_other_addresses(tmp_path: Path) -> None:
    text = (REPO / "ros" / "fastdds_loopback.xml").read_text()
    wide = tmp_path / "wide.xml"
    wide.write_text(text.replace("<address>127.0.0.1</address>", "<address>0.0.0.0</address>"))
    with pytest.raises(ValueError, match="whitelist"):
        loopback.check_loopback_profile(wide)
    builtin = tmp_path / "builtin.xml"
    builtin.write_text(text.replace("<useBuiltinTransports>false", "<useBuiltinTransports>true"))
    with pytest.raises(ValueError, match="useBuiltinTransports"):
        loopback.check_loopback_profile(builtin)


def test_env_sets_loopback_variables_and_removes_discovery_widening_ones(tmp_path: Path) -> None:
    base = {
        "PATH": "somewhere",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_STATIC_PEERS": "peer.invalid",
        "ROS_LOCALHOST_ONLY": "1",
        "ROS_DOMAIN_ID": "0",
        "RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp",
    }
    env = loopback.loopback_env(base, domain_id=42, log_dir=tmp_path)
    for name in loopback.REMOVED_VARIABLES:
        assert name not in env
    profile = str(REPO / "ros" / "fastdds_loopback.xml")
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == profile
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == profile
    assert env["ROS_LOG_DIR"] == str(tmp_path)
    assert env["PATH"] == "somewhere"
    assert base["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"  # the input is not modified


@pytest.mark.parametrize("domain_id", [0, 102, -1])
def test_env_refuses_domain_ids_outside_1_to_101(domain_id: int) -> None:
    with pytest.raises(ValueError):
        loopback.loopback_env({}, domain_id=domain_id)


def test_allocated_domain_ids_lie_in_1_to_101_and_successive_ones_differ() -> None:
    ids = [loopback.allocate_domain_id(pid) for pid in range(0, 5000, 7)]
    assert min(ids) >= 1 and max(ids) <= 101
    assert loopback.allocate_domain_id(1234) != loopback.allocate_domain_id(1234)
    assert 1 <= int(loopback.loopback_env({})["ROS_DOMAIN_ID"]) <= 101


def test_netns_command_line() -> None:
    assert loopback.netns_argv(["python", "-c", "pass"]) == [
        "unshare",
        "-n",
        "sh",
        "-c",
        'ip link set lo up && exec "$@"',
        "sh",
        "python",
        "-c",
        "pass",
    ]
    with pytest.raises(ValueError):
        loopback.netns_argv([])


def test_group_stops_background_processes_when_waited_ones_exit(tmp_path: Path) -> None:
    specs = [
        loopback.ProcessSpec(
            "done", [sys.executable, "-c", "print('hi')"], wait=True, stdout=str(tmp_path / "o")
        ),
        loopback.ProcessSpec("background", ["sleep", "30"]),
    ]
    result = loopback.run_group(specs, timeout_s=10.0, grace_s=2.0)
    assert not result.timed_out
    assert result.returncodes["done"] == 0
    assert result.returncodes["background"] == -signal.SIGINT
    assert (tmp_path / "o").read_text() == "hi\n"


def test_group_times_out_and_escalates_to_sigkill() -> None:
    ignore_signals = (
        "import signal, time; [signal.signal(s, signal.SIG_IGN) for s in (2, 15)]; time.sleep(30)"
    )
    specs = [loopback.ProcessSpec("stubborn", [sys.executable, "-c", ignore_signals], wait=True)]
    result = loopback.run_group(specs, timeout_s=1.0, grace_s=0.3)
    assert result.timed_out
    assert result.returncodes["stubborn"] == -signal.SIGKILL


def test_group_refuses_duplicate_names() -> None:
    specs = [loopback.ProcessSpec("a", ["true"]), loopback.ProcessSpec("a", ["true"])]
    with pytest.raises(ValueError):
        loopback.run_group(specs, timeout_s=1.0)


def test_isolated_group_without_namespace_still_gets_the_loopback_env(tmp_path: Path) -> None:
    out = tmp_path / "env.txt"
    show = "import os; print(os.environ['ROS_DOMAIN_ID'], os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'))"
    specs = [loopback.ProcessSpec("show", [sys.executable, "-c", show], wait=True, stdout=str(out))]
    base = loopback.loopback_env(
        {"PATH": os.environ["PATH"], "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, domain_id=7
    )
    result = loopback.run_isolated_group(specs, timeout_s=10.0, netns=False, env=base, work_dir=tmp_path)
    assert result.returncode == 0 and not result.namespaced and "disabled" in result.note
    assert result.group.returncodes == {"show": 0}
    assert out.read_text().split() == ["7", "None"]
