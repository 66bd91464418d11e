"""Start, isolate and stop the processes of a ROS 2 run: loopback environment, network namespace, groups.

Why here: this is how the project *runs* nodes, not what they say to each other, so it does not belong to
the wire contract (``formpursuit_msgs_py``: topics, QoS and codecs, which a node on a robot needs and
nothing more).  Its users are the launcher (``formpursuit_nodes.launch.launcher``) and the multi-process tests
and benchmarks, which all depend on this package anyway; a package of its own would add a fourth ament package
for one module.  It imports no rclpy, so the group runner starts fast and works without a ROS installation.

The pieces, each usable alone:

1. ``loopback_env()``: an environment for child processes with a unique ``ROS_DOMAIN_ID`` (1..101), Fast DDS
   restricted to 127.0.0.1 by the project's profile ``ros/fastdds_loopback.xml``,
   ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``, and every variable that could widen discovery removed.
   ``ROS_AUTOMATIC_DISCOVERY_RANGE`` in particular must stay unset: with the Jazzy wheels, ``LOCALHOST``
   makes Fast DDS open sockets on 0.0.0.0 and on the machine's own address as well.
2. ``netns_argv()``: prefix a command with ``unshare -n`` so that it runs in a network namespace of its own
   (only ``lo``, brought up before the command starts).  Processes that talk to each other must share one
   namespace, so the command is usually a group runner (4) or the launcher, which start all of them.
3. ``stop_processes()`` (SIGINT, SIGTERM, SIGKILL by PID, or to each child's own process group),
   ``caught_stop_signals()`` (SIGINT/SIGTERM set a flag instead of interrupting) and ``run_bounded()`` (one
   command, its process group killed if it overruns its bound): the stopping rules the launcher and the group
   runner share.
4. ``run_group()`` / ``python -m formpursuit_nodes.launch.processes group SPEC.json SUMMARY.json``: start
several
   processes, wait (bounded) for the ones marked ``wait``, then stop the rest.

5. No orphans: ``child_guard()`` (the ``preexec_fn`` of a child: ``PR_SET_PDEATHSIG``, the kernel sends the
   child SIGTERM when the thread that started it ends) and the watchdog pipe (``watchdog_pipe()`` in the
   parent, ``formpursuit_nodes.kit.shutdown.watch_parent()`` in the child: the child holds the read end of a
   pipe whose write end only the parent has; EOF means the parent is gone, whatever killed it).  Both, because
   the parent-death signal fires on the *thread's* exit and is cleared by an exec of a privileged binary,
   while a pipe's EOF only comes when every holder of the write end is gone.

6. ``wait_until()``: wait for a condition with a deadline (the tests wait this way, never by sleeping).

``run_isolated_group()`` combines 1-5.  Nothing here sends traffic anywhere; it only shapes the environment
of the processes it starts.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Final, TextIO, TypeVar

from formpursuit_nodes.kit.shutdown import WATCHDOG_FD_VARIABLE, StopFlag

__all__ = [
    "NETNS_SHELL_SCRIPT",
    "PROFILE_RELATIVE_PATH",
    "REMOVED_VARIABLES",
    "RMW_IMPLEMENTATION",
    "BoundedRun",
    "GroupResult",
    "IsolatedResult",
    "NetnsProbe",
    "ProcessSpec",
    "allocate_domain_id",
    "caught_stop_signals",
    "check_loopback_profile",
    "child_guard",
    "find_loopback_profile",
    "loopback_env",
    "netns_argv",
    "probe_netns",
    "restore_stop_signals",
    "run_bounded",
    "run_group",
    "run_isolated_group",
    "stop_processes",
    "wait_until",
    "watchdog_pipe",
]

PROFILE_RELATIVE_PATH: Final = Path("ros") / "fastdds_loopback.xml"
"""The Fast DDS loopback profile, relative to the repository root."""

INSTALLED_PACKAGE: Final = "formpursuit_nodes"
"""The ament package whose ``share/`` holds the profile in an installed copy (``ros2_ws``)."""

RMW_IMPLEMENTATION: Final = "rmw_fastrtps_cpp"

REMOVED_VARIABLES: Final = (
    "ROS_AUTOMATIC_DISCOVERY_RANGE",  # LOCALHOST opens sockets beyond 127.0.0.1 with these wheels
    "ROS_STATIC_PEERS",  # would send discovery traffic to the listed addresses
    "ROS_LOCALHOST_ONLY",  # deprecated alias of ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    "ROS_DISCOVERY_SERVER",  # Fast DDS discovery-server addresses
    "ROS_SUPER_CLIENT",
    "FASTDDS_ENVIRONMENT_FILE",  # a file that could set any of the above
    "FASTDDS_BUILTIN_TRANSPORTS",  # would override the profile's transport choice
)
"""Variables removed from a loopback environment, so nothing widens discovery beyond the profile."""

NETNS_SHELL_SCRIPT: Final = 'ip link set lo up && exec "$@"'
"""Run by ``sh -c`` inside the new namespace: bring ``lo`` up, then replace the shell by the command."""

DOMAIN_ID_MIN: Final = 1
DOMAIN_ID_MAX: Final = 101  # the largest domain id whose ports fit below Linux's ephemeral range

STOP_SIGNALS: Final = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
"""The escalation used to stop a process: each signal gets the grace time before the next is sent."""

_domain_counter = itertools.count()


# ----------------------------------------------------------------------------------------------------
# Environment
# ----------------------------------------------------------------------------------------------------
def find_loopback_profile() -> Path:
    """The project's Fast DDS loopback profile: ``<repo>/ros/fastdds_loopback.xml``, where ``<repo>`` is the
    directory that holds ``src/formpursuit_nodes``; in an installed copy of the package (the colcon
    workspace ``ros2_ws``) ``<prefix>/share/formpursuit_nodes/ros/fastdds_loopback.xml`` under its install
    prefix or any ``AMENT_PREFIX_PATH`` entry.  Raises ``FileNotFoundError`` if none exists (pass
    ``profile=`` explicitly then)."""
    here = Path(__file__).resolve()
    # this file: <repo>/src/<pkg>/launch/processes.py or <prefix>/lib/pythonX.Y/site-packages/<pkg>/launch/
    candidates = [here.parents[3] / PROFILE_RELATIVE_PATH]
    prefixes = [here.parents[5]] if len(here.parents) > 5 else []
    prefixes += [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    candidates += [prefix / "share" / INSTALLED_PACKAGE / PROFILE_RELATIVE_PATH for prefix in prefixes]
    for path in candidates:
        if path.is_file():
            return path
    raise FileNotFoundError(f"Fast DDS loopback profile not found at {candidates[0]} nor under an install "
                            "prefix; pass profile= explicitly")


def check_loopback_profile(path: Path) -> None:
    """Refuse a profile that could use any address but 127.0.0.1.

    Requires: at least one transport whitelist, every whitelisted address ``127.0.0.1``, and
    ``useBuiltinTransports`` false (so shared memory and the default UDP transport on all interfaces are off).
    Raises ``ValueError`` otherwise.
    """
    root = ET.parse(path).getroot()

    def local(tag: str) -> str:
        return tag.rsplit("}", 1)[-1]

    addresses = [
        (el.text or "").strip()
        for wl in root.iter()
        if local(wl.tag) == "interfaceWhiteList"
        for el in wl
        if local(el.tag) == "address"
    ]
    builtin = [
        (el.text or "").strip().lower() for el in root.iter() if local(el.tag) == "useBuiltinTransports"
    ]
    if not addresses or any(a != "127.0.0.1" for a in addresses):
        raise ValueError(f"{path}: interface whitelist must be exactly 127.0.0.1, got {addresses}")
    if not builtin or any(b != "false" for b in builtin):
        raise ValueError(f"{path}: useBuiltinTransports must be false")


def allocate_domain_id(pid: int | None = None) -> int:
    """A ``ROS_DOMAIN_ID`` in ``1..101`` (never 0, the default every other ROS 2 user shares), derived from
    ``pid`` (this process by default) and a per-process counter, so successive calls differ."""
    base = os.getpid() if pid is None else pid
    span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
    return DOMAIN_ID_MIN + (base + next(_domain_counter)) % span


def loopback_env(
    base: Mapping[str, str] | None = None,
    *,
    domain_id: int | None = None,
    profile: Path | None = None,
    log_dir: Path | None = None,
) -> dict[str, str]:
    """Environment for a child ROS 2 process that only talks over 127.0.0.1.

    Args:
        base: environment to start from (``os.environ`` by default); it is not modified.
        domain_id: ``ROS_DOMAIN_ID`` (``allocate_domain_id()`` by default); must lie in ``1..101``.
        profile: Fast DDS profile (``find_loopback_profile()`` by default); checked by
            ``check_loopback_profile``.
        log_dir: if given, ``ROS_LOG_DIR`` (keeps ROS log files out of the home directory).

    Sets ``ROS_DOMAIN_ID``, ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``, ``FASTRTPS_DEFAULT_PROFILES_FILE`` and
    ``FASTDDS_DEFAULT_PROFILES_FILE`` (the name newer Fast DDS reads) to the profile, ``PYTHONUNBUFFERED=1``;
    removes every name in ``REMOVED_VARIABLES``.
    """
    env = dict(os.environ if base is None else base)
    for name in REMOVED_VARIABLES:
        env.pop(name, None)
    domain = allocate_domain_id() if domain_id is None else int(domain_id)
    if not DOMAIN_ID_MIN <= domain <= DOMAIN_ID_MAX:
        raise ValueError(f"domain_id must lie in {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX}, got {domain}")
    profile_path = (find_loopback_profile() if profile is None else Path(profile)).resolve()
    check_loopback_profile(profile_path)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["RMW_IMPLEMENTATION"] = RMW_IMPLEMENTATION
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile_path)
    env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(profile_path)
    env["PYTHONUNBUFFERED"] = "1"
    if log_dir is not None:
        env["ROS_LOG_DIR"] = str(log_dir)
    return env


# ----------------------------------------------------------------------------------------------------
# Network namespace
# ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class NetnsProbe:
    """Whether ``unshare -n`` works here, and why not if it does not."""

    available: bool
    note: str


def netns_argv(cmd: Sequence[str]) -> list[str]:
    """``cmd`` run in a new network namespace with only ``lo`` (up):
    ``unshare -n sh -c 'ip link set lo up && exec "$@"' sh <cmd...>``. ``unshare`` without ``--fork``
    execs, so the process started from this argv keeps its PID all the way to ``cmd``."""
    if not cmd:
        raise ValueError("empty command")
    return ["unshare", "-n", "sh", "-c", NETNS_SHELL_SCRIPT, "sh", *cmd]


@functools.cache
def probe_netns(timeout_s: float = 10.0) -> NetnsProbe:
    """Try ``unshare -n`` once per process: it needs ``unshare`` and ``ip`` on PATH and the right to create
    a network namespace (root, or user namespaces). Available only if ``ip -o link`` inside lists ``lo`` and
    nothing else."""
    missing = [tool for tool in ("unshare", "ip", "sh") if shutil.which(tool) is None]
    if missing:
        return NetnsProbe(False, f"not on PATH: {', '.join(missing)}")
    try:
        done = subprocess.run(
            netns_argv(["ip", "-o", "link"]), capture_output=True, text=True, timeout=timeout_s, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return NetnsProbe(False, f"unshare -n failed: {exc}")
    if done.returncode != 0:
        return NetnsProbe(False, f"unshare -n exited {done.returncode}: {done.stderr.strip()[:200]}")
    names = [line.split(":")[1].strip() for line in done.stdout.splitlines() if line.count(":") >= 2]
    if names != ["lo"]:
        return NetnsProbe(False, f"unexpected interfaces in a new namespace: {names}")
    return NetnsProbe(True, "unshare -n works: the namespace has only lo")


# ----------------------------------------------------------------------------------------------------
# Waiting
# ----------------------------------------------------------------------------------------------------
_T = TypeVar("_T")


def wait_until(predicate: Callable[[], _T], *, timeout_s: float, what: str,
               seen: Callable[[], object] | None = None, poll_s: float = 0.02) -> _T:
    """Poll ``predicate`` until it returns a truthy value, and return that value.

    The bound ``timeout_s`` [s] is a deadline on a condition, never a sleep that hopes the condition holds by
    then: on a fast machine this returns as soon as it holds, on a loaded one it waits up to the bound.
    Past the bound it raises ``TimeoutError`` naming ``what`` was awaited and, if ``seen`` is given, what
    it returned at the end (the state that was observed instead).
    """
    if not timeout_s > 0 or not poll_s > 0:
        raise ValueError(f"timeout_s and poll_s must be > 0, got {timeout_s}, {poll_s}")
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            detail = f"; saw: {seen()!r}" if seen is not None else ""
            raise TimeoutError(f"{what}: not within {timeout_s:g} s{detail}")
        time.sleep(min(poll_s, max(0.0, deadline - time.monotonic())))


# ----------------------------------------------------------------------------------------------------
# Stopping
# ----------------------------------------------------------------------------------------------------
@contextlib.contextmanager
def caught_stop_signals(*, hangup: bool = False) -> Iterator[StopFlag]:
    """SIGINT and SIGTERM (and SIGHUP with ``hangup``: an SSH session that drops) set the yielded flag
    (instead of raising or ending the process) until the block ends; the previous handlers are restored then.
    Outside the main thread Python cannot install handlers: the flag then never sets."""
    flag = StopFlag()
    wanted = (signal.SIGINT, signal.SIGTERM, *((signal.SIGHUP,) if hangup else ()))
    sigs = wanted if threading.current_thread() is threading.main_thread() else ()
    old = {sig: signal.signal(sig, flag) for sig in sigs}
    try:
        yield flag
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


_PR_SET_PDEATHSIG: Final = 1


def restore_stop_signals() -> None:
    """``preexec_fn`` of a child process: SIGINT and SIGTERM back to their default action.

    A process started from a background job (``cmd &`` in a script, ``nohup``, some CI runners) inherits
    SIGINT *ignored*, and so would every child it starts: Python then installs no ``KeyboardInterrupt``
    handler and ``sleep`` does not stop. The stopping rules here begin with SIGINT (``stop_processes``,
    ``run_bounded``'s forwarded stop), so each child starts with the default action whatever its parent
    inherited; a node that handles the signals itself installs its own handlers as before."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def child_guard(sig: int = signal.SIGTERM) -> None:
    """``preexec_fn`` of a child process: the default action for the stop signals
    (``restore_stop_signals``), then ask the kernel for ``sig`` when the parent's starting thread ends
    (``prctl(PR_SET_PDEATHSIG)``), and send it at once if the parent is already gone (the race between
    ``fork`` and ``prctl``).  Silently no parent-death signal where ``prctl`` is missing (not Linux): the
    watchdog pipe still works there."""
    import ctypes

    restore_stop_signals()

    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:
        os.kill(os.getpid(), sig)


def watchdog_pipe() -> tuple[int, int]:
    """A pipe for children to watch: ``(read_fd, write_fd)``.  Pass ``read_fd`` to each child (``pass_fds``
    and ``WATCHDOG_FD_VARIABLE`` in its environment) and keep ``write_fd`` open, never writing, for the
    whole run; neither end is inherited by anything else (``os.pipe`` makes them non-inheritable)."""
    return os.pipe()


def stop_processes(procs: Sequence[subprocess.Popen[bytes]], grace_s: float, *, whole_group: bool) -> None:
    """Stop every process of ``procs`` still running: SIGINT, then SIGTERM, then SIGKILL to all of them at
    once, each signal given ``grace_s`` [s] before the next.  ``whole_group``: send each signal to the
    process group the process leads (its PID; started with ``start_new_session=True``), so that its own
    children stop with it; else to the PID alone.  Never by name."""
    for sig in STOP_SIGNALS:
        alive = [p for p in procs if p.poll() is None]
        if not alive:
            return
        for p in alive:
            with contextlib.suppress(ProcessLookupError):
                if whole_group:
                    os.killpg(p.pid, sig)
                else:
                    p.send_signal(sig)
        deadline = time.monotonic() + grace_s
        for p in alive:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=max(0.0, deadline - time.monotonic()))


@dataclass(frozen=True)
class BoundedRun:
    """Outcome of :func:`run_bounded`: the exit status (negative: ended by that signal) and whether the
    bound struck (the process group was then killed)."""

    returncode: int | None
    timed_out: bool


def run_bounded(argv: Sequence[str], *, env: Mapping[str, str] | None, timeout_s: float,
                stop: StopFlag | None = None, poll_s: float = 0.1, guard: bool = False,
                log: Path | None = None) -> BoundedRun:
    """Run ``argv`` as the leader of a new session and wait for it at most ``timeout_s`` [s]; if it is still
    running then, SIGKILL its whole process group (its children share it).  With ``stop``, the first time
    the flag is seen set the process gets one SIGINT (it stops its own children) and is waited for as
    before.  ``guard``: the process also dies with this one (``child_guard`` and a watchdog pipe).
    ``log``: its standard output and error go to this file (else they are this process's)."""
    fds: tuple[int, int] | None = watchdog_pipe() if guard else None
    child_env = dict(os.environ if env is None else env)
    if fds is not None:
        child_env[WATCHDOG_FD_VARIABLE] = str(fds[0])
    out = open(log, "w") if log is not None else None  # closed below, once the child has ended
    try:
        proc = subprocess.Popen(list(argv), env=child_env, start_new_session=True, stdout=out,
                                stderr=subprocess.STDOUT if out is not None else None,
                                pass_fds=(fds[0],) if fds else (),
                                preexec_fn=child_guard if guard else restore_stop_signals)
    except BaseException:
        for fd in fds or ():
            os.close(fd)
        if out is not None:
            out.close()
        raise
    deadline = time.monotonic() + timeout_s
    forwarded = False
    timed_out = False
    try:
        while proc.poll() is None:
            if time.monotonic() >= deadline:
                timed_out = True
                break
            if stop is not None and stop.stop and not forwarded:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGINT)
                forwarded = True
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=max(0.0, min(poll_s, deadline - time.monotonic())))
    finally:
        if proc.poll() is None:
            # The process leads its own session: its group id is its PID, and its children share it.
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        for fd in fds or ():
            os.close(fd)
        if out is not None:
            out.close()
    return BoundedRun(proc.returncode, timed_out)


# ----------------------------------------------------------------------------------------------------
# Process groups (run inside one namespace)
# ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ProcessSpec:
    """One process of a group.

    Attributes:
        name: unique name in the group (used in the result).
        argv: command line.
        wait: the group ends when every ``wait`` process has exited; the others are then stopped.
        start_delay_s: sleep before starting this process [s] (after the previous one started).
        stdout: file to write standard output to (inherited if None).
        stderr: file to write standard error to (inherited if None).
    """

    name: str
    argv: list[str]
    wait: bool = False
    start_delay_s: float = 0.0
    stdout: str | None = None
    stderr: str | None = None


@dataclass
class GroupResult:
    """Outcome of ``run_group``: exit status per process (negative: killed by that signal; None: never
    started), whether the timeout struck, and the PIDs used."""

    returncodes: dict[str, int | None] = field(default_factory=dict)
    pids: dict[str, int] = field(default_factory=dict)
    timed_out: bool = False

    @property
    def ok(self) -> bool:
        """True if no timeout struck (the waited-for processes' own exit codes are in ``returncodes``)."""
        return not self.timed_out


def run_group(
    specs: Sequence[ProcessSpec],
    *,
    timeout_s: float,
    grace_s: float = 3.0,
    env: Mapping[str, str] | None = None,
) -> GroupResult:
    """Start ``specs`` in order, wait at most ``timeout_s`` [s] for all ``wait`` processes, then stop every
    process still running, the last started first (SIGINT, SIGTERM, SIGKILL by PID, ``grace_s`` apart).
    SIGINT/SIGTERM to the caller also stop the group (and count as a timeout). If no spec has ``wait``, the
    group runs until the timeout (not an error)."""
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError(f"process names must be unique, got {names}")
    result = GroupResult(returncodes=dict.fromkeys(names))
    procs: dict[str, subprocess.Popen[bytes]] = {}
    files: list[TextIO] = []
    deadline = time.monotonic() + timeout_s
    with caught_stop_signals() as flag:
        try:
            for spec in specs:
                if spec.start_delay_s > 0:
                    time.sleep(spec.start_delay_s)
                if flag.stop:
                    break
                out = open(spec.stdout, "w") if spec.stdout else None  # closed in finally
                err = open(spec.stderr, "w") if spec.stderr else None
                files.extend(f for f in (out, err) if f is not None)
                child_env = None if env is None else dict(env)
                # child_guard: a runner that is SIGKILLed (its own parent gone) leaves no child behind
                procs[spec.name] = subprocess.Popen(spec.argv, stdout=out, stderr=err, env=child_env,
                                                    preexec_fn=child_guard)
                result.pids[spec.name] = procs[spec.name].pid
            waited = [procs[s.name] for s in specs if s.wait and s.name in procs]
            while True:
                if flag.stop:
                    result.timed_out = True
                    break
                if waited and all(p.poll() is not None for p in waited):
                    break
                if time.monotonic() >= deadline:
                    result.timed_out = bool(waited)
                    break
                time.sleep(0.05)
        finally:
            for proc in reversed(list(procs.values())):
                stop_processes([proc], grace_s, whole_group=False)
            for name, proc in procs.items():
                result.returncodes[name] = proc.returncode
            for f in files:
                f.close()
    return result


@dataclass(frozen=True)
class IsolatedResult:
    """Outcome of ``run_isolated_group``."""

    group: GroupResult
    """Per-process results reported by the group runner (empty if it was killed)."""
    namespaced: bool
    """True if the group ran in a network namespace of its own."""
    note: str
    """How the group was isolated (and why without a namespace, if so)."""
    returncode: int | None
    """Exit status of the group runner (0: no timeout; None: killed after ``timeout_s + margin``)."""
    argv: list[str]
    """The command that was run."""
    env: dict[str, str]
    """The environment it ran in."""


def run_isolated_group(
    specs: Sequence[ProcessSpec],
    *,
    timeout_s: float,
    grace_s: float = 3.0,
    netns: bool | None = None,
    env: Mapping[str, str] | None = None,
    work_dir: Path | None = None,
) -> IsolatedResult:
    """Run a group of processes in ONE network namespace with a loopback environment.

    Args:
        specs: the processes (all share the namespace, so they can talk to each other and to nothing else).
        timeout_s: bound on the group [s]; the runner itself is killed ``2 * grace_s + 5`` s later.
        grace_s: time each stop signal is given [s].
        netns: True requires a namespace (``RuntimeError`` if ``unshare -n`` does not work), False forbids it,
            None uses one if available and otherwise falls back to the loopback environment alone.
        env: environment for the group (``loopback_env()`` by default).
        work_dir: where the spec and summary files go (a temporary directory by default).
    """
    probe = probe_netns()
    use_netns = probe.available if netns is None else netns
    if use_netns and not probe.available:
        raise RuntimeError(f"a network namespace was required but is not available: {probe.note}")
    if use_netns:
        note = probe.note
    elif netns is False:
        note = "network namespace disabled by the caller: loopback environment only"
    else:
        note = f"NO network namespace ({probe.note}): loopback environment only"
    child_env = loopback_env() if env is None else dict(env)
    with contextlib.ExitStack() as stack:
        if work_dir is None:
            work_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="formpursuit_group_")))
        folder = work_dir
        spec_path = folder / "group_spec.json"
        summary_path = folder / "group_summary.json"
        spec_path.write_text(
            json.dumps({"timeout_s": timeout_s, "grace_s": grace_s, "processes": [asdict(s) for s in specs]})
        )
        cmd = [sys.executable, "-m", "formpursuit_nodes.launch.processes", "group", str(spec_path),
               str(summary_path)]
        argv = netns_argv(cmd) if use_netns else cmd
        run = run_bounded(argv, env=child_env, timeout_s=timeout_s + 2 * grace_s + 5.0)
        group = GroupResult()
        if summary_path.is_file():
            data = json.loads(summary_path.read_text())
            group = GroupResult(
                returncodes=data["returncodes"], pids=data["pids"], timed_out=bool(data["timed_out"])
            )
        returncode = None if run.timed_out else run.returncode
        return IsolatedResult(
            group=group, namespaced=use_netns, note=note, returncode=returncode, argv=argv, env=child_env
        )


def _main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m formpursuit_nodes.launch.processes")
    sub = parser.add_subparsers(dest="command", required=True)
    group = sub.add_parser("group", help="run a process group described by a JSON spec")
    group.add_argument("spec", type=Path)
    group.add_argument("summary", type=Path, help="where to write the JSON result")
    sub.add_parser("probe", help="report whether unshare -n works here")
    args = parser.parse_args(argv)
    if args.command == "probe":
        probe = probe_netns()
        print(json.dumps(asdict(probe)))
        return 0 if probe.available else 1
    spec = json.loads(args.spec.read_text())
    specs = [ProcessSpec(**p) for p in spec["processes"]]
    result = run_group(specs, timeout_s=float(spec["timeout_s"]), grace_s=float(spec.get("grace_s", 3.0)))
    args.summary.write_text(json.dumps(asdict(result)))
    return 124 if result.timed_out else 0


if __name__ == "__main__":
    raise SystemExit(_main())
