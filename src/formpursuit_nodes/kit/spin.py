"""The life of a node process: rclpy without its signal handlers, one executor, the spin loop, the end.

Every process runs its node(s) with :func:`run_nodes`: one executor (``--executor events``, the default, is
rclpy's C++ events executor; ``--executor single`` the pure-Python ``SingleThreadedExecutor``), spun under
the process's own SIGINT/SIGTERM/SIGHUP handlers (rclpy is initialised with ``SignalHandlerOptions.NO``;
``kit.shutdown``), so that each node can publish its final message (a zero command, an aborted status)
before the process exits.

A node class takes part in that life cycle through three optional methods:

- ``done() -> bool``: the process ends once any of its nodes is done (the simulator after the episode);
- ``on_stop(reason: str)``: called after spinning ends and every timer is cancelled (final zero command);
- ``on_exit()``: called after the last messages were flushed, before the node is destroyed (close a file,
  log a summary).

The robot nodes inherit their ``on_stop`` (the final zero command) from
``formpursuit_nodes.robot.robot_node.RobotNode``.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Sequence

from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node

from formpursuit_nodes.kit.shutdown import LAUNCHER_GONE, STOP_SIGNALS, StopFlag, watch_parent

__all__ = [
    "EXECUTORS",
    "init_ros",
    "make_executor",
    "run_nodes",
    "split_executor_arg",
]


def init_ros(args: Sequence[str] | None) -> StopFlag:
    """``rclpy.init`` without rclpy's signal handlers; our own handlers set the returned flag, and so does
    the end of the launcher that started this process (its watchdog pipe, if it gave one)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    flag = StopFlag()
    for sig in STOP_SIGNALS:
        signal.signal(sig, flag)

    def gone() -> None:
        flag.signal_name = flag.signal_name or LAUNCHER_GONE
        flag.stop = True

    watch_parent(gone)
    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    return flag


EXECUTORS = ("events", "single")
"""``events``: rclpy's C++ events executor (``rclpy.experimental``; far less CPU per message);
``single``: the pure-Python ``SingleThreadedExecutor``."""


def split_executor_arg(args: Sequence[str]) -> tuple[str, list[str]]:
    """Take ``--executor NAME`` (before ``--ros-args``) out of ``args``: ``(name, remaining args)``."""
    out = list(args)
    end = out.index("--ros-args") if "--ros-args" in out else len(out)
    for k in range(end):
        if out[k] == "--executor" or out[k].startswith("--executor="):
            if "=" in out[k]:
                name, width = out[k].split("=", 1)[1], 1
            else:
                name, width = (out[k + 1] if k + 1 < end else ""), 2
            if name not in EXECUTORS:
                raise SystemExit(f"--executor takes one of {', '.join(EXECUTORS)}, got {name!r}")
            del out[k : k + width]
            return name, out
    return "events", out


def make_executor(name: str) -> Executor:
    """The executor named ``name`` (see :data:`EXECUTORS`) on the default context."""
    if name == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an older rclpy (an early Jazzy sync on a robot): the Python one still works
            print("formpursuit: this rclpy has no rclpy.experimental.EventsExecutor; using the "
                  "SingleThreadedExecutor", file=sys.stderr)
            return SingleThreadedExecutor()
        return EventsExecutor()
    if name == "single":
        return SingleThreadedExecutor()
    raise ValueError(f"unknown executor {name!r}; choose from {', '.join(EXECUTORS)}")


def run_nodes(make: Callable[[], Sequence[Node]], args: Sequence[str] | None, *, flush_s: float = 0.3,
              period_s: float = 0.02) -> int:
    """The whole life of a node process: init, build the nodes, spin until a signal or ``done()``, then
    ``on_stop``, flush the last messages for ``flush_s``, ``on_exit``, destroy, shut down.

    ``args`` is the process's argv (``--executor NAME`` before ``--ros-args`` picks the executor).  An
    exception while building the nodes (a bad parameter) propagates after rclpy is shut down.
    """
    import rclpy

    kind, ros_argv = split_executor_arg(sys.argv if args is None else args)
    flag: StopFlag = init_ros(ros_argv)
    nodes: list[Node] = []
    executor: Executor | None = None
    reason = "done"
    try:
        executor = make_executor(kind)
        # an executor may install signal handlers of its own (early EventsExecutor releases did): ours rule
        for sig in STOP_SIGNALS:
            signal.signal(sig, flag)
        nodes = list(make())
        for node in nodes:
            executor.add_node(node)
        dones = [done for node in nodes if callable(done := getattr(node, "done", None))]
        while not flag.stop and rclpy.ok() and not any(done() for done in dones):
            executor.spin_once(timeout_sec=period_s)
        reason = flag.signal_name or ("done" if rclpy.ok() else "ROS shutdown")
        return 0
    except BaseException as exc:
        reason = f"error ({type(exc).__name__})"
        raise
    finally:
        for node in nodes:
            for timer in list(node.timers):  # no callback of ours may follow the final messages
                timer.cancel()
        for node in nodes:  # every node gets its final message, whatever another one's hook raised
            on_stop = getattr(node, "on_stop", None)
            if callable(on_stop):
                try:
                    on_stop(reason)
                except Exception as exc:
                    print(f"formpursuit: {node.get_name()}.on_stop failed: {exc!r}", file=sys.stderr)
        if executor is not None and nodes:
            end = time.monotonic() + flush_s
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=period_s)
        for node in nodes:
            on_exit = getattr(node, "on_exit", None)
            if callable(on_exit):
                on_exit()
        for node in nodes:
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
