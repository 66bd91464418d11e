"""A team of separate computers on one machine: one network namespace per host on a private virtual LAN.

Each host (a robot's computer, the station that runs the simulator) gets a network namespace of its own
with one interface ``eth0`` at ``10.213.0.<k+1>/24``; the other ends of the veth pairs join a bridge
``br0`` inside a further namespace (the "switch"), so hosts reach each other only over UDP through that
bridge, never over loopback or shared memory.  Nothing here touches the machine's own namespace: the switch
namespace is made with ``unshare -n`` (``netns_argv``), every host namespace with ``unshare -n`` from inside
it, and each veth pair is created in the switch namespace and one end moved into its host's namespace by
PID.

DDS: each host's processes use a Fast DDS profile made for it (:func:`udp_peers_profile`): UDPv4 only on
the host's own address (``useBuiltinTransports`` false, so no shared-memory transport), and the addresses of
every host as initial peers (static unicast discovery, as over a lab's Wi-Fi where multicast is unreliable).
``docs/architecture.md`` ("One computer per robot") says how a real lab sets up discovery.

    python -m formpursuit_nodes.launch.lan run SPEC.json SUMMARY.json   # inside the switch namespace

:func:`run_lan` writes the spec, runs that inside a new switch namespace (bounded) and returns the summary.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any, Final
from xml.sax.saxutils import escape

from formpursuit_nodes.launch.processes import child_guard, netns_argv, run_bounded, stop_processes

__all__ = ["SUBNET", "LanHost", "LanResult", "host_address", "run_lan", "udp_peers_profile"]

SUBNET: Final = "10.213.0"
"""The private /24 of the test LAN (inside namespaces made for it, never on the machine's interfaces)."""

MAX_PARTICIPANTS_PER_HOST: Final = 10
"""Fast DDS sends its discovery to this many participant ports of each peer address (``maxInitialPeersRange``;
Fast DDS's own default, 4, is fewer than a station's nodes)."""

HOST_SCRIPT: Final = (
    'addr="$1"; shift; ip link set lo up; n=0; '
    "until ip link show eth0 >/dev/null 2>&1; do n=$((n+1)); [ $n -gt 600 ] && exit 97; sleep 0.05; done; "
    'ip addr add "$addr"/24 dev eth0 && ip link set eth0 up && exec "$@"'
)
"""Run by ``sh -c`` in a new host namespace: wait for ``eth0`` (moved in by the switch), give it the host's
address, then become the host's command."""


def host_address(index: int) -> str:
    """The address of host ``index`` (0-based) on the LAN."""
    if not 0 <= index < 250:
        raise ValueError(f"host index {index} outside 0..249")
    return f"{SUBNET}.{index + 1}"


def udp_peers_profile(own: str, peers: Sequence[str]) -> str:
    """Fast DDS profile (XML) of a host at ``own``: UDPv4 on that address only, no built-in transports (no
    shared memory), ``peers`` (the team's addresses, this host's own included) as initial peers."""
    locators = "\n".join(f"            <locator><udpv4><address>{escape(p)}</address></udpv4></locator>"
                         for p in peers)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- formpursuit: one host of a team of computers. UDPv4 on {escape(own)} only, static peers. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>lan_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>{MAX_PARTICIPANTS_PER_HOST}</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>{escape(own)}</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="formpursuit_lan_host" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>lan_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <initialPeersList>
{locators}
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


@dataclass(frozen=True)
class LanHost:
    """One computer of the LAN: its name, its command (usually ``formpursuit-launch --only ...``), whether
    the run ends when it exits (``wait``), and where its output goes."""

    name: str
    argv: list[str]
    wait: bool = False
    stdout: str | None = None


@dataclass
class LanResult:
    """Exit status per host (None: never started or killed by the bound), addresses, whether the bound struck,
    and the switch's own exit status."""

    returncodes: dict[str, int | None] = field(default_factory=dict)
    addresses: dict[str, str] = field(default_factory=dict)
    timed_out: bool = False
    returncode: int | None = None


def _ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")


def _netns_inode(pid: int | str) -> int:
    return os.stat(f"/proc/{pid}/ns/net").st_ino


def _switch(spec: dict[str, Any], summary: Path) -> int:
    """Inside the switch namespace: the bridge, one host namespace per host, their run, their stop."""
    hosts = [LanHost(**h) for h in spec["hosts"]]
    timeout_s, grace_s = float(spec["timeout_s"]), float(spec["grace_s"])
    work = Path(str(spec["work_dir"]))
    if _netns_inode("self") == int(spec["caller_netns"]):
        raise RuntimeError("the switch must run in a network namespace of its own (netns_argv), not its "
                           "caller's")
    _ip("link", "set", "lo", "up")
    _ip("link", "add", "br0", "type", "bridge")
    _ip("link", "set", "br0", "up")
    addresses = {h.name: host_address(k) for k, h in enumerate(hosts)}
    result = LanResult(returncodes=dict.fromkeys(addresses), addresses=addresses)
    procs: dict[str, subprocess.Popen[bytes]] = {}
    files: list[IO[bytes]] = []
    mine = _netns_inode("self")
    deadline = time.monotonic() + timeout_s
    try:
        for k, host in enumerate(hosts):
            addr = addresses[host.name]
            profile = work / f"fastdds_{host.name}.xml"
            profile.write_text(udp_peers_profile(addr, list(addresses.values())))
            env = dict(os.environ)
            env["FASTRTPS_DEFAULT_PROFILES_FILE"] = env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(profile)
            out = open(host.stdout, "wb") if host.stdout else None  # closed in finally
            if out is not None:
                files.append(out)
            proc = subprocess.Popen(["unshare", "-n", "sh", "-c", HOST_SCRIPT, "sh", addr, *host.argv],
                                    env=env, stdout=out, stderr=subprocess.STDOUT if out else None,
                                    start_new_session=True, preexec_fn=child_guard)
            procs[host.name] = proc
            end = time.monotonic() + 10.0  # until unshare has made the namespace
            while _netns_inode(proc.pid) == mine:
                if time.monotonic() > end or proc.poll() is not None:
                    raise RuntimeError(f"host {host.name}: no namespace of its own")
                time.sleep(0.01)
            _ip("link", "add", f"v{k}", "type", "veth", "peer", "name", "eth0", "netns", str(proc.pid))
            _ip("link", "set", f"v{k}", "master", "br0")
            _ip("link", "set", f"v{k}", "up")
        waited = [procs[h.name] for h in hosts if h.wait]
        while time.monotonic() < deadline and not (waited and all(p.poll() is not None for p in waited)):
            time.sleep(0.1)
        result.timed_out = bool(waited) and any(p.poll() is None for p in waited)
    finally:
        rest = [p for p in procs.values() if p.poll() is None]
        stop_processes(rest, grace_s, whole_group=True)
        for name, proc in procs.items():
            result.returncodes[name] = proc.returncode
        for f in files:
            f.close()
        summary.write_text(json.dumps(asdict(result)))
    return 124 if result.timed_out else 0


def run_lan(hosts: Sequence[LanHost], *, timeout_s: float, env: Mapping[str, str], grace_s: float = 4.0,
            work_dir: Path | None = None) -> LanResult:
    """Run ``hosts`` as separate computers on a private LAN (see the module's docstring), at most
    ``timeout_s`` [s] until every ``wait`` host has exited, then stop the others (SIGINT, SIGTERM, SIGKILL,
    ``grace_s`` apart).  ``env`` is every host's environment (a ``loopback_env``: its ``ROS_DOMAIN_ID``; the
    Fast DDS profile is replaced by each host's own)."""
    with contextlib.ExitStack() as stack:
        if work_dir is None:
            work_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="formpursuit_lan_")))
        spec_path, summary = work_dir / "lan_spec.json", work_dir / "lan_summary.json"
        spec_path.write_text(json.dumps({"hosts": [asdict(h) for h in hosts], "timeout_s": timeout_s,
                                         "grace_s": grace_s, "work_dir": str(work_dir),
                                         "caller_netns": _netns_inode("self")}))
        cmd = [sys.executable, "-m", "formpursuit_nodes.launch.lan", "run", str(spec_path), str(summary)]
        run = run_bounded(netns_argv(cmd), env=env, timeout_s=timeout_s + 4 * grace_s + 10.0, guard=True)
        result = LanResult(**json.loads(summary.read_text())) if summary.is_file() else LanResult()
        result.returncode = None if run.timed_out else run.returncode
        return result


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m formpursuit_nodes.launch.lan")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="inside a new network namespace: run the hosts of SPEC on a bridge")
    run.add_argument("spec", type=Path)
    run.add_argument("summary", type=Path)
    args = ap.parse_args(argv)
    return _switch(json.loads(args.spec.read_text()), args.summary)


if __name__ == "__main__":
    raise SystemExit(main())
