"""The team as separate computers against the one-machine run, on the same seeds (figures only).

    .venv/bin/python bench/separate_computers.py --episodes 10 --policy actor

For each seed S = 0..E-1, alternately (the order flips every seed, so machine load falls on both alike):

- one machine: ``formpursuit-launch --defenders 6 --policy P --seed S`` (every node in one network namespace
  on loopback, each robot's safety layer included);
- separate computers: the same command with ``--only station,a`` on a station host and ``--only d<i>`` on one
  host per defender, each host in its own network namespace on a private bridge, DDS over UDP with static
  peers (``formpursuit_nodes.launch.lan``, as ``tests/ros/test_separate_computers.py``).

Prints each seed's outcome and capture time in both set-ups, the capture counts and the mean capture time
over the seeds both captured.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from formpursuit_nodes.launch.lan import LanHost, run_lan
from formpursuit_nodes.launch.processes import loopback_env


def one_machine(base: list[str], result: Path, bound_s: float) -> dict[str, object]:
    subprocess.run([*base, "--result-file", str(result)], capture_output=True, timeout=bound_s, check=False)
    return json.loads(result.read_text()) if result.is_file() else {"state": "missing"}


def separate(base: list[str], n: int, work: Path, bound_s: float) -> dict[str, object]:
    work.mkdir(parents=True, exist_ok=True)
    result = work / "result.json"
    hosts = [LanHost("station", [*base, "--only", "station,a", "--result-file", str(result)], wait=True,
                     stdout=str(work / "station.log"))]
    hosts += [LanHost(f"d{i}", [*base, "--only", f"d{i}"], stdout=str(work / f"d{i}.log")) for i in range(n)]
    run_lan(hosts, timeout_s=bound_s, env=loopback_env(log_dir=work / "ros_log"), work_dir=work)
    return json.loads(result.read_text()) if result.is_file() else {"state": "missing"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--policy", default="actor")
    ap.add_argument("--defenders", type=int, default=6)
    ap.add_argument("--timeout", type=float, default=40.0, help="episode timeout [s]")
    ap.add_argument("--launch-arg", action="append", default=[], help="extra formpursuit-launch argument")
    args = ap.parse_args()
    rows: list[tuple[int, dict[str, object], dict[str, object], float, float]] = []
    with tempfile.TemporaryDirectory(prefix="formpursuit_bench_lan_") as tmp:
        for s in range(args.episodes):
            base = [sys.executable, "-m", "formpursuit_nodes.launch.launcher",
                    "--defenders", str(args.defenders),
                    "--policy", args.policy, "--seed", str(s), "--timeout", str(args.timeout),
                    *args.launch_arg]
            bound = args.timeout + 120.0
            out: dict[str, tuple[dict[str, object], float]] = {}
            for kind in (("one", "lan") if s % 2 == 0 else ("lan", "one")):
                t0 = time.monotonic()
                if kind == "one":
                    res = one_machine(base, Path(tmp) / f"one{s}.json", bound)
                else:
                    res = separate(base, args.defenders, Path(tmp) / f"lan{s}", bound)
                out[kind] = (res, time.monotonic() - t0)
            rows.append((s, out["one"][0], out["lan"][0], out["one"][1], out["lan"][1]))
            one, lan = out["one"][0], out["lan"][0]
            print(f"seed {s}: one machine {one['state']} {one.get('time_s')} s; separate computers "
                  f"{lan['state']} {lan.get('time_s')} s (wall {out['one'][1]:.0f} s / "
                  f"{out['lan'][1]:.0f} s)",
                  flush=True)

    def captured(d: dict[str, object]) -> bool:
        return d.get("state") == "captured"

    both = [(float(o["time_s"]), float(lan["time_s"])) for _, o, lan, _, _ in rows  # type: ignore[arg-type]
            if captured(o) and captured(lan)]
    n_one = sum(captured(o) for _, o, _, _, _ in rows)
    n_lan = sum(captured(lan) for _, _, lan, _, _ in rows)
    print(f"\n{args.episodes} seeds, {args.defenders} defenders, policy {args.policy}")
    print("| set-up | captured | mean capture time [s] (seeds both captured) |")
    print("| --- | ---: | ---: |")
    mean_one = float(np.mean([b[0] for b in both])) if both else float("nan")
    mean_lan = float(np.mean([b[1] for b in both])) if both else float("nan")
    print(f"| one machine (loopback) | {n_one}/{args.episodes} | {mean_one:.2f} |")
    print(f"| separate computers (UDP, one namespace per host) | {n_lan}/{args.episodes} | {mean_lan:.2f} |")
    if both:
        diff = [lan - one for one, lan in both]
        print(f"per seed, separate - one machine: mean {np.mean(diff):+.2f} s, min {min(diff):+.2f}, "
              f"max {max(diff):+.2f} ({len(both)} seeds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
