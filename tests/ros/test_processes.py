"""The process harness (``formpursuit_nodes.launch.processes``): loopback environment, profile check,
namespace command line, stopping rules and process groups (no ROS traffic here; ``test_loopback_pubsub.py``
runs real nodes)."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from formpursuit_nodes.kit.shutdown import StopFlag
from formpursuit_nodes.launch import processes as loopback
from formpursuit_nodes.launch.processes import wait_until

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


def _gone(pid: int) -> bool:
    """The process ``pid`` has exited (a zombie not yet reaped by its new parent counts as exited)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return True
    return "\nState:\tZ" in status or "\nState:\tX" in status


def _wait_for_file(path: Path, bound_s: float = 10.0) -> str:
    return wait_until(lambda: path.is_file() and path.read_text().strip() and path.read_text(),
                      timeout_s=bound_s, what=f"{path} written")


def test_stop_processes_reaches_the_children_of_a_group_leader(tmp_path: Path) -> None:
    pid_file = tmp_path / "child.pid"
    # the leader starts a child that ignores nothing and sleeps; only a signal to the group reaches it
    script = ("import subprocess, sys, time; c = subprocess.Popen(['sleep', '30']); "
              f"open({str(pid_file)!r}, 'w').write(str(c.pid)); time.sleep(30)")
    leader = subprocess.Popen([sys.executable, "-c", script], start_new_session=True,
                              preexec_fn=loopback.restore_stop_signals)  # as the harness starts its children
    child = int(_wait_for_file(pid_file))
    loopback.stop_processes([leader], grace_s=2.0, whole_group=True)
    assert leader.returncode == -signal.SIGINT
    wait_until(lambda: _gone(child), timeout_s=5.0, what="the leader's child gone after the group's SIGINT")


def test_stop_processes_by_pid_escalates_per_signal() -> None:
    ignore_int = ("import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); print(flush=True); "
                  "time.sleep(30)")
    proc = subprocess.Popen([sys.executable, "-c", ignore_int], stdout=subprocess.PIPE)
    assert proc.stdout is not None and proc.stdout.readline() == b"\n"  # the handler is in place
    loopback.stop_processes([proc], grace_s=0.3, whole_group=False)
    assert proc.returncode == -signal.SIGTERM  # SIGINT ignored, SIGTERM ended it; SIGKILL never needed
    loopback.stop_processes([proc], grace_s=0.3, whole_group=False)  # already gone: nothing to do
    assert proc.returncode == -signal.SIGTERM


def test_run_bounded_kills_the_group_at_its_bound() -> None:
    ignore = "import signal, time; [signal.signal(s, signal.SIG_IGN) for s in (2, 15)]; time.sleep(30)"
    run = loopback.run_bounded([sys.executable, "-c", ignore], env=None, timeout_s=0.5)
    assert run.timed_out and run.returncode == -signal.SIGKILL
    run = loopback.run_bounded([sys.executable, "-c", "raise SystemExit(3)"], env=None, timeout_s=20.0)
    assert not run.timed_out and run.returncode == 3


def test_run_bounded_writes_both_streams_to_its_log(tmp_path: Path) -> None:
    code = "import sys; print('out line', flush=True); print('err line', file=sys.stderr, flush=True)"
    run = loopback.run_bounded([sys.executable, "-c", code], env=None, timeout_s=20.0, log=tmp_path / "x.log")
    assert not run.timed_out and run.returncode == 0
    assert (tmp_path / "x.log").read_text().splitlines() == ["out line", "err line"]


DEFAULT_SIGINT = ("import signal, sys; "
                  "sys.exit(0 if signal.getsignal(signal.SIGINT) is signal.default_int_handler else 3)")
"""Exits 0 iff this Python started with SIGINT at its default action (it then installs KeyboardInterrupt)."""


def test_children_start_with_the_default_sigint_even_where_the_caller_ignores_it(tmp_path: Path) -> None:
    """A harness started from a background job inherits SIGINT ignored; its children must not, or the
    SIGINT that begins every stop would not reach them."""
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ignored = subprocess.run([sys.executable, "-c", DEFAULT_SIGINT], check=False)
        assert ignored.returncode == 3  # the premise: a plain child inherits the ignored SIGINT
        for guard in (False, True):
            run = loopback.run_bounded([sys.executable, "-c", DEFAULT_SIGINT], env=None, timeout_s=20.0,
                                       guard=guard)
            assert not run.timed_out and run.returncode == 0, guard
        group = loopback.run_group([loopback.ProcessSpec("p", [sys.executable, "-c", DEFAULT_SIGINT],
                                                         wait=True)], timeout_s=20.0)
        assert group.returncodes == {"p": 0} and not group.timed_out
    finally:
        signal.signal(signal.SIGINT, before)


def test_run_bounded_forwards_a_stop_request_once_as_sigint() -> None:
    flag = StopFlag()
    flag.stop = True  # as if SIGINT had reached the caller
    run = loopback.run_bounded(["sleep", "30"], env=None, timeout_s=20.0, stop=flag)
    assert not run.timed_out and run.returncode == -signal.SIGINT


def test_caught_stop_signals_sets_a_flag_and_restores_the_handler() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with loopback.caught_stop_signals() as flag:
        assert not flag.stop
        os.kill(os.getpid(), signal.SIGTERM)
        # the handler runs between bytecodes
        wait_until(lambda: flag.stop, timeout_s=5.0, what="the flag set")
        assert flag.signal_name == "SIGTERM"
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_sigkilled_group_runner_leaves_no_child(tmp_path: Path) -> None:
    """The runner's children carry its parent-death signal: SIGKILL of the runner, which has no chance to
    stop them, still ends them (a test killed mid-run leaves no launcher driving on)."""
    spec, summary, started = tmp_path / "spec.json", tmp_path / "summary.json", tmp_path / "started"
    spec.write_text(json.dumps({"timeout_s": 60.0, "grace_s": 2.0, "processes": [
        {"name": "child", "argv": ["sh", "-c", 'echo $$ > "$0.part" && mv "$0.part" "$0" && exec sleep 60',
                                   str(started)], "wait": True}]}))
    runner = subprocess.Popen([sys.executable, "-m", "formpursuit_nodes.launch.processes", "group", str(spec),
                               str(summary)])
    try:
        child = int(_wait_for_file(started))
        assert not _gone(child)
        runner.kill()
        runner.wait(timeout=20)
        wait_until(lambda: _gone(child), timeout_s=10.0, what=f"the runner's child {child} gone with it")
    finally:
        if runner.poll() is None:
            runner.kill()


def test_group_stopped_by_a_signal_counts_as_timed_out(tmp_path: Path) -> None:
    """SIGTERM to the group runner stops every process it started (last first) and reports a timeout."""
    spec = tmp_path / "spec.json"
    summary = tmp_path / "summary.json"
    started = tmp_path / "started"

    def sleeper(name: str) -> list[str]:  # marks that it runs, then becomes `sleep` (same PID)
        return ["sh", "-c", f'echo {name} >> "$0" && exec sleep 30', str(started)]

    spec.write_text(json.dumps({"timeout_s": 30.0, "grace_s": 2.0, "processes": [
        {"name": "waited", "argv": sleeper("waited"), "wait": True},
        {"name": "other", "argv": sleeper("other")}]}))
    runner = subprocess.Popen([sys.executable, "-m", "formpursuit_nodes.launch.processes", "group", str(spec),
                               str(summary)])
    wait_until(lambda: started.is_file() and len(started.read_text().split()) >= 2, timeout_s=10.0,
               what="both processes started")
    runner.send_signal(signal.SIGTERM)
    assert runner.wait(timeout=20) == 124
    result = json.loads(summary.read_text())
    assert result["timed_out"] is True
    assert result["returncodes"] == {"waited": -signal.SIGINT, "other": -signal.SIGINT}


def test_the_wire_contract_holds_no_process_harness() -> None:
    """Topics, QoS and codecs only: running and isolating processes is the nodes' package's business."""
    assert importlib.util.find_spec("formpursuit_msgs_py.loopback") is None
    assert loopback.find_loopback_profile() == REPO / "ros" / "fastdds_loopback.xml"
