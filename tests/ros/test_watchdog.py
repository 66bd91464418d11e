"""Each of the two no-orphan mechanisms of ``formpursuit_nodes.launch.processes`` alone: a parent started with
``child_guard`` (parent-death signal) or with a watchdog pipe is SIGKILLed; its child must end."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from formpursuit_nodes.kit.shutdown import WATCHDOG_FD_VARIABLE, watch_parent
from formpursuit_nodes.launch.processes import wait_until, watchdog_pipe

pytestmark = pytest.mark.ros

PARENT = r"""
import os, subprocess, sys, time
from formpursuit_nodes.kit.shutdown import WATCHDOG_FD_VARIABLE
from formpursuit_nodes.launch.processes import child_guard, watchdog_pipe
mode = sys.argv[1]
if mode == "pdeathsig":  # the child only sleeps: nothing but the kernel's signal can end it
    child = subprocess.Popen([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"],
                             preexec_fn=child_guard)
else:  # the child watches the pipe and exits on EOF; no parent-death signal
    r, w = watchdog_pipe()
    code = ("import sys, time, threading; from formpursuit_nodes.kit.shutdown import watch_parent; "
            "done = threading.Event(); watch_parent(done.set); print('up', flush=True); done.wait(60); "
            "sys.exit(7)")
    child = subprocess.Popen([sys.executable, "-c", code], pass_fds=(r,),
                             env={**os.environ, WATCHDOG_FD_VARIABLE: str(r)})
print(child.pid, flush=True)
time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize("mode", ["pdeathsig", "pipe"])
def test_the_child_ends_with_its_sigkilled_parent(mode: str) -> None:
    parent = subprocess.Popen([sys.executable, "-c", PARENT, mode], stdout=subprocess.PIPE,
                              start_new_session=True)
    child = 0
    try:
        assert parent.stdout is not None
        # the parent prints its child's PID, the child (same stdout) prints "up" once it is guarded or
        # watching: in either order
        lines = {parent.stdout.readline().strip() for _ in range(2)}
        assert b"up" in lines, lines
        child = int(next(iter(lines - {b"up"})))
        assert _alive(child)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        wait_until(lambda: not _alive(child), timeout_s=10.0,
                   what=f"{mode}: child {child} gone with its parent")
    finally:
        if child and _alive(child):
            os.kill(child, signal.SIGKILL)
        if parent.poll() is None:
            parent.kill()


def test_watch_parent_fires_on_eof_only_and_hides_the_fd_from_grandchildren() -> None:
    r, w = watchdog_pipe()
    fired = threading.Event()
    try:
        assert watch_parent(fired.set, env={WATCHDOG_FD_VARIABLE: str(r)}) is not None
        assert not fired.wait(0.3)  # the write end is open: nothing yet
        assert WATCHDOG_FD_VARIABLE not in os.environ
        os.close(w)
        assert fired.wait(5.0)
    finally:
        os.close(r)
    assert watch_parent(fired.set, env={}) is None
    assert watch_parent(fired.set, env={WATCHDOG_FD_VARIABLE: "x"}) is None
