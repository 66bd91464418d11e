"""How a node process learns that it must end: the stop signals, and the launcher's end on its watchdog pipe.

This is the child's half of the no-orphans rule of ``formpursuit_nodes.launch.processes`` (which makes the
pipe and starts the children with it): it lives in the kit so that a node needs nothing of the launch
package.  It imports no rclpy, so the process harness (which must start fast and work without ROS) uses
:class:`StopFlag` from here as well.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Mapping
from types import FrameType
from typing import Final

__all__ = [
    "LAUNCHER_GONE",
    "STOP_SIGNALS",
    "WATCHDOG_FD_VARIABLE",
    "StopFlag",
    "watch_parent",
]


class StopFlag:
    """A signal handler that records the stop (``stop``, ``signal_name``) for a loop to check: a node's spin
    loop (``kit.spin.init_ros``), the launcher's waits (``launch.processes.caught_stop_signals``)."""

    def __init__(self) -> None:
        self.stop = False
        self.signal_name = ""

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.stop = True
        self.signal_name = signal.Signals(signum).name


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that end a node process in order (its final messages first); SIGHUP is an SSH session that
dropped."""


LAUNCHER_GONE = "launcher gone"
"""The stop reason when the watchdog pipe of the launcher reports EOF (:func:`watch_parent`)."""


WATCHDOG_FD_VARIABLE: Final = "FORMPURSUIT_WATCHDOG_FD"
"""Environment variable naming the file descriptor of the watchdog pipe's read end in a child."""


def watch_parent(on_gone: Callable[[], None],
                 env: Mapping[str, str] | None = None) -> threading.Thread | None:
    """If the environment names a watchdog pipe (``WATCHDOG_FD_VARIABLE``), call ``on_gone()`` from a daemon
    thread once that pipe reports EOF (the parent and every other holder of its write end are gone).  The
    variable is removed from ``os.environ`` so that this process's own children do not watch its parent's
    pipe.  Returns the thread, or ``None`` when there is nothing to watch (no variable, a closed fd)."""
    source = os.environ if env is None else env
    text = source.get(WATCHDOG_FD_VARIABLE, "")
    os.environ.pop(WATCHDOG_FD_VARIABLE, None)
    if not text.strip().isdigit():
        return None
    fd = int(text)
    try:
        os.fstat(fd)
    except OSError:
        return None

    def watch() -> None:
        while True:
            try:
                chunk = os.read(fd, 64)
            except InterruptedError:
                continue
            except OSError:
                break
            if not chunk:
                break
        on_gone()

    thread = threading.Thread(target=watch, name="formpursuit-watchdog", daemon=True)
    thread.start()
    return thread
