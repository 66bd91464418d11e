"""Run ROS 2 processes on loopback only: environment, network namespace and process groups.

Three layers of isolation, each usable alone:

1. ``loopback_env()``: an environment for child processes with a unique ``ROS_DOMAIN_ID`` (1..101), Fast DDS
   restricted to 127.0.0.1 by the project's profile ``ros/fastdds_loopback.xml`` (found relative to this
   package), ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``, and every variable that could widen discovery removed.
   ``ROS_AUTOMATIC_DISCOVERY_RANGE`` in particular must stay unset: with the Jazzy wheels, ``LOCALHOST`` makes
   Fast DDS open sockets on 0.0.0.0 and on the machine's own address as well.
2. ``netns_argv()``: prefix a command with ``unshare -n`` so that it runs in a network namespace of its own
   (only ``lo``, brought up before the command starts). Processes that talk to each other must share one
   namespace, so the command is usually a group runner (3) that starts all of them.
3. ``run_group()`` / ``python -m formpursuit_msgs_py.loopback group SPEC.json``: start several processes,
   wait (bounded) for the ones marked ``wait``, then stop the rest by PID (SIGINT, SIGTERM, SIGKILL).

``run_isolated_group()`` combines the three. Nothing here sends traffic anywhere; it only shapes the
environment of the processes it starts.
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
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import FrameType
from typing import Final, TextIO

__all__ = [
    "NETNS_SHELL_SCRIPT",
    "PROFILE_RELATIVE_PATH",
    "REMOVED_VARIABLES",
    "RMW_IMPLEMENTATION",
    "GroupResult",
    "IsolatedResult",
    "NetnsProbe",
    "ProcessSpec",
    "allocate_domain_id",
    "check_loopback_profile",
    "find_loopback_profile",
    "loopback_env",
    "netns_argv",
    "probe_netns",
    "run_group",
    "run_isolated_group",
]

PROFILE_RELATIVE_PATH: Final = Path("ros") / "fastdds_loopback.xml"
"""The Fast DDS loopback profile, relative to the repository root."""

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

_domain_counter = itertools.count()


# ----------------------------------------------------------------------------------------------------
# Environment
# ----------------------------------------------------------------------------------------------------
def find_loopback_profile() -> Path:
    """The project's Fast DDS loopback profile: ``<repo>/ros/fastdds_loopback.xml``, where ``<repo>`` is the
    directory that holds ``src/formpursuit_msgs_py``; in an installed copy of the package (the colcon
    workspace ``ros2_ws``) ``<prefix>/share/formpursuit_msgs_py/ros/fastdds_loopback.xml`` under its install
    prefix or any ``AMENT_PREFIX_PATH`` entry. Raises ``FileNotFoundError`` if none exists (pass
    ``profile=`` explicitly then)."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / PROFILE_RELATIVE_PATH]
    prefixes = [here.parents[4]] if len(here.parents) > 4 else []  # <prefix>/lib/pythonX.Y/site-packages/pkg
    prefixes += [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    candidates += [prefix / "share" / "formpursuit_msgs_py" / PROFILE_RELATIVE_PATH for prefix in prefixes]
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


class _Stop(Exception):
    pass


def _raise_stop(signum: int, frame: FrameType | None) -> None:
    raise _Stop(signal.Signals(signum).name)


def _stop_process(proc: subprocess.Popen[bytes], grace_s: float) -> None:
    """SIGINT, then SIGTERM, then SIGKILL, each after ``grace_s`` without exit; always by PID."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=grace_s)


def run_group(
    specs: Sequence[ProcessSpec],
    *,
    timeout_s: float,
    grace_s: float = 3.0,
    env: Mapping[str, str] | None = None,
) -> GroupResult:
    """Start ``specs`` in order, wait at most ``timeout_s`` [s] for all ``wait`` processes, then stop every
    process still running (SIGINT, SIGTERM, SIGKILL by PID, ``grace_s`` apart). SIGINT/SIGTERM to the
    caller also stop the group. If no spec has ``wait``, the group runs until the timeout (not an error)."""
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError(f"process names must be unique, got {names}")
    result = GroupResult(returncodes=dict.fromkeys(names))
    procs: dict[str, subprocess.Popen[bytes]] = {}
    files: list[TextIO] = []
    deadline = time.monotonic() + timeout_s
    in_main_thread = threading.current_thread() is threading.main_thread()
    stop_signals = (signal.SIGINT, signal.SIGTERM) if in_main_thread else ()
    old_handlers = {sig: signal.signal(sig, _raise_stop) for sig in stop_signals}
    try:
        for spec in specs:
            if spec.start_delay_s > 0:
                time.sleep(spec.start_delay_s)
            out = open(spec.stdout, "w") if spec.stdout else None  # closed in finally
            err = open(spec.stderr, "w") if spec.stderr else None
            files.extend(f for f in (out, err) if f is not None)
            child_env = None if env is None else dict(env)
            procs[spec.name] = subprocess.Popen(spec.argv, stdout=out, stderr=err, env=child_env)
            result.pids[spec.name] = procs[spec.name].pid
        waited = [procs[s.name] for s in specs if s.wait]
        while True:
            if waited and all(p.poll() is not None for p in waited):
                break
            if time.monotonic() >= deadline:
                result.timed_out = bool(waited)
                break
            time.sleep(0.05)
    except _Stop:
        result.timed_out = True
    finally:
        for sig in stop_signals:  # a second signal must not interrupt the clean-up
            signal.signal(sig, signal.SIG_IGN)
        for proc in reversed(list(procs.values())):
            _stop_process(proc, grace_s)
        for name, proc in procs.items():
            result.returncodes[name] = proc.returncode
        for f in files:
            f.close()
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)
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
        cmd = [sys.executable, "-m", "formpursuit_msgs_py.loopback", "group", str(spec_path)]
        cmd.append(str(summary_path))
        argv = netns_argv(cmd) if use_netns else cmd
        proc = subprocess.Popen(argv, env=child_env, start_new_session=True)
        returncode: int | None = None
        try:
            returncode = proc.wait(timeout=timeout_s + 2 * grace_s + 5.0)
        except subprocess.TimeoutExpired:
            pass
        finally:
            if proc.poll() is None:
                # The runner leads its own session: its group id is its PID, and its children share it.
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
        group = GroupResult()
        if summary_path.is_file():
            data = json.loads(summary_path.read_text())
            group = GroupResult(
                returncodes=data["returncodes"], pids=data["pids"], timed_out=bool(data["timed_out"])
            )
        return IsolatedResult(
            group=group, namespaced=use_netns, note=note, returncode=returncode, argv=argv, env=child_env
        )


def _main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m formpursuit_msgs_py.loopback")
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
