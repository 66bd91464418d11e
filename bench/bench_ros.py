"""Benchmark of a ROS run (prints figures; not a test): CPU, memory, command rate, tick jitter, latency.

    .venv/bin/python bench/bench_ros.py                 # 6 and 8 defenders, both modes, events executor
    .venv/bin/python bench/bench_ros.py --defenders 8 --modes single-process --executors events single

For each team size the launcher runs the simulator, the attacker (kept still by
``config/ros_static_attacker.yaml``, so the episode lasts until its timeout and the window sees steady
state; a capture radius of 1 mm keeps the defenders from ending it early) and the defenders, one process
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

REPO = Path(__file__).resolve().parents[1]
CLK_TCK = os.sysconf("SC_CLK_TCK")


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
    short = {"sim_bridge.sim_node": "sim", "formpursuit_nodes.attacker_node": "attacker",
             "formpursuit_nodes.defender_node": ns, "formpursuit_nodes.recorder_node": "recorder",
             "formpursuit_nodes.team_node": "team",
             "formpursuit_nodes.launch": "launcher"}.get(module)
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
        no_capture = Path(tmp) / "no_capture.yaml"  # the still attacker must not be captured in the window
        no_capture.write_text("world:\n  r_cap: 0.001\n")
        argv = [sys.executable, "-m", "formpursuit_nodes.launch", "--defenders", str(n), "--seed", "0",
                "--timeout", str(timeout), "--grace", "2", "--config", str(no_capture),
                "--params-file", str(REPO / "config" / "ros_static_attacker.yaml"),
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--defenders", type=int, nargs="+", default=[6, 8])
    ap.add_argument("--modes", nargs="+", default=["per-process", "single-process"],
                    choices=["per-process", "single-process"])
    ap.add_argument("--executors", nargs="+", default=["events"], choices=["events", "single"])
    ap.add_argument("--window", type=float, default=6.0, help="CPU sampling window [s]")
    ap.add_argument("--timeout", type=float, default=11.0, help="episode length [s] (attacker kept still)")
    args = ap.parse_args()
    for n in args.defenders:
        for mode in args.modes:
            for executor in args.executors:
                run_one(n, args.window, args.timeout, mode, executor)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
