"""No orphans: whatever signal ends ``formpursuit-launch`` (SIGHUP, SIGKILL included), nothing it started
keeps running, the robots' last command is the safety layer's zero, and a recording stays readable.

Every process of a run carries a marker in its environment (inherited from the launcher), so the check
finds each one by PID in ``/proc`` however deep it was started; anything left is killed by PID at the end
(and the test fails).  ``--real`` runs inside a network namespace of the test's own (``netns_argv``) with a
loopback environment, so they reach nothing beyond this machine.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.launch.processes import loopback_env, netns_argv, probe_netns, wait_until

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
MARK = "FORMPURSUIT_TEST_RUN_MARK"
LAB = ["--roster", str(REPO / "config" / "rosters" / "lab.yaml")]


def marked(mark: str) -> list[int]:
    """PIDs of the live (non-zombie) processes whose environment holds ``MARK=mark``."""
    needle = f"{MARK}={mark}".encode()
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if needle in (entry / "environ").read_bytes().split(b"\0"):
                state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
                if state != "Z":
                    out.append(int(entry.name))
        except OSError:
            continue
    return out


def _launch(tmp_path: Path, argv: list[str], *, real: bool) -> tuple[subprocess.Popen[bytes], str, Path]:
    mark = uuid.uuid4().hex
    env = loopback_env(log_dir=tmp_path / "ros_log")
    env[MARK] = mark
    cmd = [sys.executable, "-m", "formpursuit_nodes.launch.launcher", *argv]
    if real:  # --real uses the caller's environment: give it a namespace of its own, with only lo
        cmd = netns_argv(cmd)
    log = tmp_path / "launch.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    return proc, mark, log


def _wait_for(log: Path, text: str, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    """Until ``text`` is in the launcher's log; fails at once if the launcher exits without it."""
    def ready() -> bool:
        exited = proc.poll() is not None  # before the read: a line written just before the exit counts
        seen = text in (now := log.read_text(errors="replace"))
        if exited and not seen:
            raise AssertionError(f"the launcher exited ({proc.returncode}) with no {text!r} in its log: "
                                 f"{now[-3000:]}")
        return seen

    wait_until(ready, timeout_s=timeout_s, what=f"{text!r} in the launcher's log",
               seen=lambda: log.read_text(errors="replace")[-3000:])


def _gone_within(mark: str, timeout_s: float) -> list[int]:
    """The processes of this run still alive once all are gone or ``timeout_s`` has passed."""
    with contextlib.suppress(TimeoutError):
        wait_until(lambda: not marked(mark), timeout_s=timeout_s, what="every process of the run gone")
    return marked(mark)


def _cleanup(proc: subprocess.Popen[bytes], mark: str) -> None:
    for pid in marked(mark):  # only processes of this run (they carry its mark)
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)


def _check(tmp_path: Path, argv: list[str], sig: signal.Signals, *, real: bool, ready: str) -> str:
    if not probe_netns().available:
        pytest.skip("no network namespace here")
    proc, mark, log = _launch(tmp_path, argv, real=real)
    try:
        _wait_for(log, ready, proc, timeout_s=90)
        before = marked(mark)
        assert len(before) >= 4, before  # the launcher(s) and its children
        proc.send_signal(sig)
        left = _gone_within(mark, timeout_s=30)
        text = log.read_text(errors="replace")
        assert left == [], (sig.name, left, text[-3000:])
        return text
    finally:
        _cleanup(proc, mark)


@pytest.mark.slow
def test_sigkill_of_the_simulated_launcher_leaves_nothing_and_the_bases_at_zero(tmp_path: Path) -> None:
    rec = tmp_path / "run.mcap"
    text = _check(tmp_path, ["--defenders", "2", "--policy", "schedule", "--seed", "0", "--timeout", "60",
                             "--grace", "2", "--record", str(rec), *LAB], signal.SIGKILL, real=False,
                  ready="episode running")
    # the inner launcher was told by its parent-death signal and its watchdog pipe: it stopped everyone
    assert "d0_safety" in text and "stopping (SIG" in text, text[-3000:]
    _check_recording(rec)


def _check_recording(rec: Path) -> None:
    from mcap.reader import make_reader

    from formpursuit_nodes.station.recording import iter_recording

    with open(rec, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None, "the MCAP file was not finished"
    cmds = [m for m in iter_recording(rec) if m.topic == "/d0/cmd_vel"]
    assert len(cmds) > 10
    last = cmds[-1].decode()
    assert last.twist.linear.x == 0.0 and last.twist.angular.z == 0.0  # the safety layer's final zero


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGKILL])
def test_a_real_run_ends_with_its_launcher_whatever_the_signal(tmp_path: Path, sig: signal.Signals) -> None:
    rec = tmp_path / "real.mcap"
    from formpursuit.security.keys import init_keys

    keys = tmp_path / "keys"
    init_keys(keys, ["d0", "d1", "a", "ref"])  # --real authenticates the team's messages
    argv = ["--real", "--no-referee", "--keys", str(keys), "--defenders", "2", "--timeout", "120", "--grace",
            "2", *LAB]
    if sig is signal.SIGKILL:
        argv += ["--record", str(rec)]
    text = _check(tmp_path, argv, sig, real=True, ready="safety layer of d1")
    if sig is signal.SIGHUP:  # an orderly stop: the launcher reports it
        assert "real run of 2 defenders stopped (interrupted" in text, text[-2000:]
    else:
        from mcap.reader import make_reader

        with open(rec, "rb") as stream:
            assert make_reader(stream).get_summary() is not None, "the MCAP file was not finished"
