"""Benchmark of ROS runs (prints figures; not a test): CPU, memory, command rate, tick jitter, latency, and
the wall-clock timings the pass/fail tests in ``tests/ros`` deliberately do not assert.

    .venv/bin/python bench/bench_ros.py                 # 6 and 8 defenders, both modes, events executor
    .venv/bin/python bench/bench_ros.py --defenders 8 --modes single-process --executors events single
    .venv/bin/python bench/bench_ros.py --suites referee replay commander lab-base stale safety

Suites (``--suites``, default ``nodes``):

- ``nodes``: the load of a team, below.
- ``referee``: ``formpursuit-launch --real`` against a fake motion capture (as
  ``tests/ros/test_real_mode.py``): how late after the episode's length the 30 Hz referee calls the timeout,
  and each robot's command rate.
- ``replay``: a recorded run replayed to a listener (as ``tests/ros/test_record_replay.py``): how closely the
  arrivals follow the recorded timing (median gap, largest lag, drift at the end).
- ``commander``: the shape commander's segments (as ``tests/ros/test_commander.py``): their wall-clock
  lengths as recorded against the script's, and the defenders' tick rate during them.
- ``lab-base``: the simulated TurtleBot3 Burger (as ``tests/ros/test_sim_lab_base.py``) in wall-clock mode
  and with ``/clock``: the speed and turn rate fitted from pose stamps (a loaded machine loses simulated
  time in wall-clock mode only).
- ``stale``: a defender whose poses stop (as ``tests/ros/test_nodes_stale.py``): how long after a pose went
  stale its first zero command was stamped.
- ``safety``: the per-robot safety layer (as ``tests/ros/test_safety_layer.py``): after a SIGKILL of the
  commander, how long after its last command the base got zero (command timeout 0.5 s, 20 Hz); after
  ``formpursuit-estop stop``, how long after the stop's stamp each base got zero.

The ``nodes`` suite:

For each team size the launcher runs the simulator, the attacker (kept still by
``--attacker parked``, so the episode lasts until its timeout and the window sees steady
state) and the defenders, with policy ``commander`` and no commander (zero shape rates: they hold the
formation they start in, far from the attacker, and never end the episode early; a tick costs the same
negotiation, tracking and heading control as with any cheap policy.  A capture radius of 1 mm, which did
this before, is no longer a world the hand-designed policies can be served in: the radius is the unit of
length), one process
per robot (``per-process``) or all in one (``single-process``, ``formpursuit-launch --single-process``),
with ``debug_timing: true`` on every defender, for each rclpy executor asked for (``--executors``).
Once the simulator reports the episode running, the benchmark samples, per node process (found under the
launcher's PID):

- CPU [% of one core] over ``--window`` s, from utime + stime in ``/proc/<pid>/stat``;
- resident memory (VmRSS and VmHWM) from ``/proc/<pid>/status``;
- whether any torch library is mapped (``/proc/<pid>/maps``);

and, from each defender's timing log line at exit, the achieved command rate, the tick period p50/p99, the
compute time per tick and the latency from the stamp of the pose a command used to the command's publication.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

REPO = Path(__file__).resolve().parents[1]
CLK_TCK = os.sysconf("SC_CLK_TCK")
PEERS = REPO / "tests" / "ros" / "ros_peers.py"
PY = sys.executable
SUITES = ("nodes", "referee", "replay", "commander", "lab-base", "stale", "safety")


def _children() -> dict[int, list[int]]:
    out: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        ppid = int(stat[stat.rindex(")") + 2 :].split()[1])
        out.setdefault(ppid, []).append(int(entry))
    return out


def descendants(pid: int) -> list[int]:
    tree, out, todo = _children(), [], [pid]
    while todo:
        p = todo.pop()
        for c in tree.get(p, []):
            out.append(c)
            todo.append(c)
    return out


def node_name(pid: int) -> str | None:
    """``sim``, ``attacker``, ``d3``, ... for a node process, None for anything else."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    args = [a.decode(errors="replace") for a in argv if a]
    if "-m" not in args:
        return None
    module = args[args.index("-m") + 1]
    ns = next((a.split(":=/")[1] for a in args if a.startswith("__ns:=/")), "")
    short = {"sim_bridge.sim_node": "sim", "formpursuit_nodes.robot.attacker_node": "attacker",
             "formpursuit_nodes.robot.defender_node": ns, "formpursuit_nodes.robot.team_node": "team",
             "formpursuit_nodes.station.recorder_node": "recorder",
             "formpursuit_nodes.robot.safety_node": f"{ns}_safety",
             "formpursuit_nodes.station.view_node": "view",
             "formpursuit_nodes.launch.launcher": "launcher"}.get(module)
    if short == "launcher" and "--inside-namespace" not in args:
        return "launcher(outer)"
    return short


def cpu_ticks(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()
    return int(fields[11]) + int(fields[12])  # utime, stime (fields 14 and 15 of the full line)


def memory_kib(pid: int) -> tuple[int, int]:
    rss = hwm = 0
    with contextlib.suppress(OSError):
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])
            elif line.startswith("VmHWM:"):
                hwm = int(line.split()[1])
    return rss, hwm


def has_torch(pid: int) -> bool:
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False
    return bool(re.search(r"libtorch|/torch/_C|libc10", maps))


def run_one(n: int, window: float, timeout: float, mode: str, executor: str) -> None:
    with tempfile.TemporaryDirectory(prefix="bench_ros_") as tmp:
        debug = Path(tmp) / "debug.yaml"
        debug.write_text("/**/defender:\n  ros__parameters:\n    debug_timing: true\n")
        argv = [sys.executable, "-m", "formpursuit_nodes.launch.launcher",
                "--defenders", str(n), "--seed", "0",
                "--timeout", str(timeout), "--grace", "2", "--policy", "commander",
                "--attacker", "parked",
                "--params-file", str(debug), "--executor", executor]
        if mode == "single-process":
            argv.append("--single-process")
        env = dict(os.environ)
        env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True, text=True)
        lines: list[str] = []
        running = threading.Event()

        def pump() -> None:
            assert proc.stdout is not None
            for line in proc.stdout:
                lines.append(line.rstrip("\n"))
                if line.startswith("[sim]") and "episode running" in line:
                    running.set()

        th = threading.Thread(target=pump, daemon=True)
        th.start()
        try:
            if not running.wait(timeout=90):
                print(f"{n} defenders: the episode never started\n" + "\n".join(lines[-20:]))
                return
            time.sleep(1.0)
            pids = {p: node_name(p) for p in descendants(proc.pid)}
            pids[proc.pid] = node_name(proc.pid)
            nodes = {p: name for p, name in pids.items() if name}
            t1, c1 = time.monotonic(), {p: cpu_ticks(p) for p in nodes}
            time.sleep(window)
            t2, c2 = time.monotonic(), {p: cpu_ticks(p) for p in nodes}
            mem = {p: memory_kib(p) for p in nodes}
            torch = {p: has_torch(p) for p in nodes}
            proc.wait(timeout=timeout + 60)
        finally:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
            th.join(timeout=5)
    timing = {}
    for line in lines:
        if "timing {" in line:
            data = json.loads(line[line.index("timing {") + 7 :])
            timing[data["robot"]] = data
    print(f"\n=== {n} defenders + attacker + simulator, {mode}, {executor} executor (CPU over {window:g} s "
          f"of the running episode; {os.cpu_count()} CPUs) ===")
    print(f"{'process':<18}{'pid':>8}{'CPU %':>8}{'RSS MiB':>9}{'peak MiB':>9}{'torch':>7}")
    total_cpu = total_rss = 0.0
    order = sorted(nodes, key=lambda p: (not nodes[p].startswith("launcher"), nodes[p]))
    for p in order:
        a, b = c1.get(p), c2.get(p)
        cpu = 100.0 * (b - a) / CLK_TCK / (t2 - t1) if a is not None and b is not None else float("nan")
        rss, hwm = mem[p]
        if not nodes[p].startswith("launcher"):
            total_cpu += cpu
            total_rss += rss / 1024
        flag = "yes" if torch[p] else "no"
        print(f"{nodes[p]:<18}{p:>8}{cpu:>8.1f}{rss / 1024:>9.1f}{hwm / 1024:>9.1f}{flag:>7}")
    print(f"{'nodes total':<26}{total_cpu:>8.1f}{total_rss:>9.1f}")
    if timing:
        print(f"{'defender':<10}{'cmd Hz':>8}{'period p50':>12}{'p99 [ms]':>10}{'compute p50':>13}"
              f"{'p99 [ms]':>10}{'latency p50':>13}{'p99 [ms]':>10}")
        for robot in sorted(timing, key=lambda r: int(r[1:])):
            t = timing[robot]
            per, comp, lat = t["period"], t["compute"], t["latency"]
            print(f"{robot:<10}{t['rate_hz']:>8.2f}"
                  f"{per.get('p50', 0) * 1e3:>12.1f}{per.get('p99', 0) * 1e3:>10.1f}"
                  f"{comp.get('p50', 0) * 1e3:>13.2f}{comp.get('p99', 0) * 1e3:>10.2f}"
                  f"{lat.get('p50', 0) * 1e3:>13.1f}{lat.get('p99', 0) * 1e3:>10.1f}")
    else:
        print("no timing lines from the defenders")
    print(f"torch mapped in any node: {'YES' if any(torch.values()) else 'no'}")


# ----------------------------------------------------------------------------------------------------
# Wall-clock timings that the pass/fail tests leave out
# ----------------------------------------------------------------------------------------------------
def _stats(values: Any) -> str:
    arr = np.asarray(values, dtype=np.float64)
    if arr.size == 0:
        return "n 0"
    p50, p99 = np.percentile(arr, 50) * 1e3, np.percentile(arr, 99) * 1e3
    return f"n {arr.size}, p50 {p50:.1f} ms, p99 {p99:.1f} ms, max {arr.max() * 1e3:.1f} ms"


def _launch(argv: list[str], log: Path, bound_s: float) -> int | None:
    """Run the launcher (it isolates itself) with its output in ``log``; its exit status."""
    env = dict(os.environ)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    with open(log, "w") as out:
        proc = subprocess.Popen([PY, "-m", "formpursuit_nodes.launch.launcher", *argv], stdout=out,
                                stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        return proc.wait(timeout=bound_s)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        return None


def bench_referee(timeout_s: float = 9.0) -> None:
    robots = "d0=-0.6,-1.2,0.0;d1=0.6,-1.2,3.0;a=0.0,2.0,-1.57"
    with tempfile.TemporaryDirectory(prefix="bench_ref_") as folder:
        tmp = Path(folder)
        out = tmp / "mocap.json"
        mocap = ProcessSpec("mocap", [PY, str(PEERS), "mocap", "--robots", robots, "--listen", "d0,d1,a",
                                      "--out", str(out), "--seconds", str(timeout_s + 12)], wait=True,
                            stderr=str(tmp / "mocap.err"))
        launch = ProcessSpec("launch", [PY, "-m", "formpursuit_nodes.launch.launcher",
                                        "--roster", str(REPO / "config" / "rosters" / "lab_real.yaml"),
                                        "--no-auth", "--defenders", "2",
                                        "--timeout", str(timeout_s), "--grace", "2"],
                             wait=True, stdout=str(tmp / "launch.log"), stderr=str(tmp / "launch.err"))
        run_isolated_group([mocap, launch], timeout_s=timeout_s + 35, grace_s=2.0,
                           env=loopback_env(log_dir=tmp / "ros_log"), work_dir=tmp)
        log = (tmp / "launch.log").read_text()
        ends = re.findall(r"episode timeout at t = ([0-9.]+) s", log)
        cmds = json.loads(out.read_text())["cmds"] if out.is_file() else []
    print(f"\n=== referee (--real, 2 defenders, {timeout_s:g} s episode; {os.cpu_count()} CPUs) ===")
    if not ends:
        print("no timeout was called\n" + log[-2000:])
        return
    print(f"timeout called at t = {float(ends[0]):.3f} s: {float(ends[0]) - timeout_s:+.3f} s after the "
          "episode's length")
    for robot in ("d0", "d1", "a"):
        t = np.array([c[0] for c in cmds if c[1] == robot])
        if t.size > 1:
            print(f"{robot}: {t.size} commands, {(t.size - 1) / (t[-1] - t[0]):.2f} per wall second; "
                  f"gaps {_stats(np.diff(t))}")


def bench_replay() -> None:
    topic = "/vrpn_mocap/d0/pose"
    with tempfile.TemporaryDirectory(prefix="bench_replay_") as folder:
        tmp = Path(folder)
        rec = tmp / "run.mcap"
        _launch(["--defenders", "3", "--policy", "schedule", "--seed", "0", "--timeout", "4", "--record",
                 str(rec), "--grace", "2"], tmp / "launch.log", 60.0)
        if not rec.is_file():
            print("no recording\n" + (tmp / "launch.log").read_text()[-2000:])
            return
        from formpursuit_nodes.station.recording import iter_recording

        recorded = [(m.log_time_ns * 1e-9, m.decode()) for m in iter_recording(rec, [topic])]
        out = tmp / "listen.json"
        listener = ProcessSpec("listen", [PY, str(PEERS), "listen", "--topics", topic, "--kind", "pose",
                                          "--out", str(out), "--count", str(len(recorded)),
                                          "--max-seconds", "28"], wait=True)
        replay = ProcessSpec("replay", [PY, "-m", "formpursuit_nodes.station.replay",
                                        str(rec), "--topics", "mocap",
                                        "--wait", "10"], wait=True, start_delay_s=0.5,
                             stdout=str(tmp / "replay.out"))
        run_isolated_group([listener, replay], timeout_s=35.0, grace_s=2.0,
                           env=loopback_env(log_dir=tmp / "ros_log"), work_dir=tmp)
        got = json.loads(out.read_text())["messages"] if out.is_file() else []
    print(f"\n=== replay of {topic} ({len(recorded)} recorded poses; {os.cpu_count()} CPUs) ===")
    if len(got) < 2:
        print(f"only {len(got)} poses arrived")
        return
    rec_s = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in recorded])
    got_s = np.array([g[2] for g in got])
    # replay shifts every stamp by one constant: find the recorded pose the first arrival was
    best = max(range(len(rec_s)), key=lambda j: int(np.isclose(got_s - got_s[0] + rec_s[j], rec_s[:, None],
                                                                   atol=1e-6, rtol=0).any(axis=0).sum()))
    idx = [int(np.argmin(np.abs(rec_s - (t - got_s[0] + rec_s[best])))) for t in got_s]
    t_recv = np.array([g[0] for g in got]) - got[0][0]
    t_rec = np.array([recorded[i][0] for i in idx]) - recorded[idx[0]][0]
    lag = t_recv - t_rec
    print(f"{len(got)} arrived; arrival gaps {_stats(np.diff(t_recv))} (recorded {_stats(np.diff(t_rec))})")
    print(f"arrival minus recorded time: largest |lag| {np.abs(lag).max() * 1e3:.1f} ms, at the end "
          f"{lag[-1] * 1e3:+.1f} ms over {t_rec[-1]:.2f} s")


COMMANDER_SCRIPT = """
segments:
  - {name: hold, duration: 2.0, rates: [0, 0, 0, 0, 0]}
  - {name: grow, duration: 3.0, rates: [0, 0, 0, 0.25, 0]}
  - {name: rotate, duration: 2.0, rates: [0, 0, 0.4, 0, 0]}
  - {name: hold, duration: 1.0, rates: [0, 0, 0, 0, 0]}
"""


def bench_commander() -> None:
    with tempfile.TemporaryDirectory(prefix="bench_cmdr_") as folder:
        tmp = Path(folder)
        script, rec = tmp / "script.yaml", tmp / "run.mcap"
        script.write_text(COMMANDER_SCRIPT)
        _launch(["--defenders", "3", "--seed", "0", "--commander", str(script),
                 "--attacker", "parked", "--timeout", "10",
                 "--record", str(rec), "--grace", "2"], tmp / "launch.log", 70.0)
        if not rec.is_file():
            print("no recording\n" + (tmp / "launch.log").read_text()[-2000:])
            return
        from formpursuit_msgs_py.shape_rates import decode_shape_rates
        from formpursuit_msgs_py.shapes import decode_shape_any
        from formpursuit_nodes.station.recording import iter_recording

        commands: list[tuple[float, tuple[float, ...]]] = []
        ticks: dict[int, list[float]] = {}
        for m in iter_recording(rec):
            if m.topic == "/formpursuit/shape_rate_cmd":
                commands.append((m.log_time_ns * 1e-9, tuple(decode_shape_rates(m.decode()))))
            elif m.kind == "shape":
                sender = decode_shape_any(m.decode()).estimate.sender_id
                ticks.setdefault(sender, []).append(m.log_time_ns * 1e-9)
    print(f"\n=== shape commander (3 defenders; {os.cpu_count()} CPUs) ===")
    changes = [(t, r) for k, (t, r) in enumerate(commands) if k == 0 or r != commands[k - 1][1]]
    for (t, r), nxt in zip(changes, [*changes[1:], (None, None)], strict=True):
        if nxt[0] is None:
            break
        length = nxt[0] - t
        per = [sum(t <= x < nxt[0] for x in series) / length for series in ticks.values()]
        print(f"rates {[float(x) for x in r]}: {length:.3f} s as recorded; defenders' ticks "
              f"{np.mean(per):.2f} per second")
    gaps = np.diff([t for t, _ in commands])
    print(f"commander: {len(commands)} commands, gaps {_stats(gaps)}")


def bench_lab_base() -> None:
    print(f"\n=== TurtleBot3 Burger base, simulated (0.0894 m/s, 0.5836 rad/s expected; "
          f"{os.cpu_count()} CPUs) ===")
    peer_script = REPO / "tests" / "ros" / "test_sim_lab_base.py"
    for clock in (False, True):
        with tempfile.TemporaryDirectory(prefix="bench_lab_") as folder:
            tmp = Path(folder)
            out = tmp / "peer.json"
            sim = ProcessSpec("sim", [PY, "-m", "sim_bridge.sim_node", "--ros-args",
                                      "-r", "__node:=sim_bridge", "-r", "__ns:=/sim", "-p", "team_size:=1",
                                      "-p", f"config:={REPO / 'config' / 'lab.yaml'}",
                                      "-p", "base_model:=burger",
                                      "-p", "pose_rate:=100.0", "-p", "physics_rate:=200.0",
                                      "-p", f"publish_clock:={'true' if clock else 'false'}",
                                      "-p", "start_delay:=0.2", "-p", "episode_timeout:=5.5",
                                      "-p", "linger:=0.5", "-p", "ready_timeout:=20.0"],
                              wait=True, stdout=str(tmp / "sim.log"), stderr=str(tmp / "sim.err"))
            peer = ProcessSpec("peer", [PY, str(peer_script), "--out", str(out)], wait=True)
            run_isolated_group([sim, peer], timeout_s=40.0, grace_s=2.0,
                               env=loopback_env(log_dir=tmp / "ros_log"), work_dir=tmp)
            report = json.loads(out.read_text()) if out.is_file() else {}
        if not report.get("stamp_silent"):
            print(f"{'/clock' if clock else 'wall clock'}: no usable run")
            continue
        s_from = report["stamp_silent"] + 0.6
        d0 = np.array([q for q in report["poses"]["d0"] if q[1] >= s_from])
        att = np.array([q for q in report["poses"]["a"] if q[1] >= s_from])
        travelled = np.hypot(d0[:, 2] - d0[0, 2], d0[:, 3] - d0[0, 3])
        speed = float(np.polyfit(d0[:, 1] - d0[0, 1], travelled, 1)[0])
        turn = float(np.polyfit(att[:, 1] - att[0, 1], np.unwrap(att[:, 4]), 1)[0])
        wall = d0[-1, 0] - d0[0, 0]
        sim_s = d0[-1, 1] - d0[0, 1]
        print(f"{'/clock' if clock else 'wall clock'}: v {speed:.4f} m/s, omega {turn:.4f} rad/s, over "
              f"{sim_s:.2f} s of stamps in {wall:.2f} s wall ({len(d0)} poses)")


def bench_stale() -> None:
    script = REPO / "tests" / "ros" / "test_nodes_stale.py"
    with tempfile.TemporaryDirectory(prefix="bench_stale_") as folder:
        tmp = Path(folder)
        out = tmp / "peer.json"
        spec = ProcessSpec("peer", [PY, str(script), "--out", str(out), "--node-log", str(tmp / "node.log")],
                           wait=True)
        run_isolated_group([spec], timeout_s=60.0, grace_s=2.0, env=loopback_env(log_dir=tmp / "ros_log"),
                           work_dir=tmp)
        report = json.loads(out.read_text()) if out.is_file() else {}
    print(f"\n=== defender with stale poses (stale_timeout 0.5 s; {os.cpu_count()} CPUs) ===")
    if not report:
        print("no report")
        return
    cmds, ph = report["cmds"], report["phases"]
    for name, last, nxt in (("attacker stops", ph["both"]["att_last"], ph["again"]["att_first"]),
                            ("own pose stops", ph["again"]["own_last"], ph["future"]["own_first"])):
        first_zero = next((c[0] for c in cmds if last < c[0] < nxt and c[1] == 0.0 and c[2] == 0.0
                           and all(d[1] == 0.0 and d[2] == 0.0 for d in cmds if c[0] <= d[0] < nxt)), None)
        if first_zero is None:
            print(f"{name}: no zero command before the pose came back")
        else:
            print(f"{name}: zero from {first_zero - last:.3f} s after the last pose "
                  f"({first_zero - last - 0.5:+.3f} s after it went stale)")
    stamps = [c[0] for c in cmds]
    print(f"commands: {len(cmds)}, gaps between stamps {_stats(np.diff(stamps))}")


def _safety_scenario(robots: str, events: list[str], seconds: float, cmd_timeout: float,
                     rate_hz: float) -> dict[str, Any]:
    peers = REPO / "tests" / "ros" / "safety_peers.py"
    with tempfile.TemporaryDirectory(prefix="bench_safety_") as folder:
        tmp = Path(folder)
        out = tmp / "scenario.json"
        spec = ProcessSpec("scenario", [PY, str(peers), "scenario", "--robots", robots, "--cmd-timeout",
                                        str(cmd_timeout), "--rate", str(rate_hz), "--seconds", str(seconds),
                                        "--out", str(out), "--events", *events], wait=True)
        run_isolated_group([spec], timeout_s=seconds + 60 + 8 * len(events), grace_s=3.0,
                           env=loopback_env(log_dir=tmp / "ros_log"), work_dir=tmp)
        return json.loads(out.read_text()) if out.is_file() else {}


def bench_safety(runs: int = 3) -> None:
    cmd_timeout, rate_hz = 0.5, 20.0
    print(f"\n=== safety layer (cmd_timeout {cmd_timeout} s, {rate_hz:g} Hz; {os.cpu_count()} CPUs) ===")
    gaps, reactions = [], []
    for _ in range(runs):
        data = _safety_scenario("d0", ["2.0:kill"], 4.0, cmd_timeout, rate_hz)
        cmds = [(r[2], r[3]) for r in data.get("record", []) if r[1] == "d0"]
        moving = [t for t, v in cmds if v != 0.0]
        first_zero = next((t for t, v in cmds if moving and t > moving[-1] and v == 0.0), None)
        if first_zero is not None:
            gaps.append(first_zero - moving[-1])
        data = _safety_scenario("d0,d1", ["2.0:estop stop --expect 2", "3.0:estop release --expect 2"], 2.0,
                                cmd_timeout, rate_hz)
        stops = [float(line.rsplit("stamp ", 1)[1]) for tool in data.get("tools", [])
                 if tool["argv"] and tool["argv"][0] == "stop"
                 for line in tool.get("output", "").splitlines() if "stamp " in line]
        for robot in ("d0", "d1"):
            mine = [(r[2], r[3], r[4]) for r in data.get("record", []) if r[1] == robot]
            zero = next((t for t, v, w in mine if stops and t >= stops[0] and v == 0.0 and w == 0.0), None)
            if zero is not None:
                reactions.append(zero - stops[0])
    print(f"commander SIGKILLed, zero after its last command: {_stats(gaps)} "
          f"(timeout + one period = {(cmd_timeout + 1 / rate_hz) * 1e3:.0f} ms)")
    print(f"e-stop, each base's zero after the stop's stamp: {_stats(reactions)}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suites", nargs="+", default=["nodes"], choices=SUITES,
                    help="what to measure (default: nodes)")
    ap.add_argument("--defenders", type=int, nargs="+", default=[6, 8])
    ap.add_argument("--modes", nargs="+", default=["per-process", "single-process"],
                    choices=["per-process", "single-process"])
    ap.add_argument("--executors", nargs="+", default=["events"], choices=["events", "single"])
    ap.add_argument("--window", type=float, default=6.0, help="CPU sampling window [s]")
    ap.add_argument("--timeout", type=float, default=11.0, help="episode length [s] (attacker kept still)")
    args = ap.parse_args()
    if "nodes" in args.suites:
        for n in args.defenders:
            for mode in args.modes:
                for executor in args.executors:
                    run_one(n, args.window, args.timeout, mode, executor)
    runs = {"referee": bench_referee, "replay": bench_replay, "commander": bench_commander,
            "lab-base": bench_lab_base, "stale": bench_stale, "safety": bench_safety}
    for suite in args.suites:
        if suite in runs:
            runs[suite]()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
