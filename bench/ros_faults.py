"""Seeded ROS 2 episodes under one fault (docs/security.md): figures, not timings.

    .venv/bin/python bench/ros_faults.py --episodes 20 --name spoof -- --auth --rogue spoof,replay:2

Runs ``formpursuit-launch --seed S`` (S = 0..episodes-1, each in its own loopback network namespace) with
the arguments after ``--``, and prints one line per episode and a summary row: captured / episodes, mean
capture time, how many node processes ended without their exit report (a crash), the largest command of
any robot against its limits, the drops by reason summed over the defenders, and how many defenders
logged a re-formed team.  ``--kill-random NAME`` adds ``--kill NAME@T`` with ``T`` uniform in [0, 3] s
drawn from the episode's seed.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

TRUST = re.compile(r"\[(d\d+)\] .*: trust (\{.*\}) tick_errors (\d+) ticks (\d+)")


def run_episode(seed: int, extra: list[str], defenders: int, kill: str, timeout: float) -> dict:
    args = list(extra)
    if kill:
        t = float(np.random.default_rng([seed, 7]).uniform(0.0, 3.0))
        args += ["--kill", f"{kill}@{t:.3f}"]
    with tempfile.TemporaryDirectory(prefix="fp_faults_") as tmp:
        result = Path(tmp) / "result.json"
        cmd = [sys.executable, "-m", "formpursuit_nodes.launch.launcher",
               "--defenders", str(defenders), "--seed",
               str(seed), "--timeout", str(timeout), "--result-file", str(result), *args]
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout + 200)
        log = run.stdout + run.stderr
        res = json.loads(result.read_text()) if result.is_file() else None
    reports = {m.group(1): (json.loads(m.group(2)), int(m.group(3)), int(m.group(4)))
               for m in TRUST.finditer(log)}
    drops: Counter[str] = Counter()
    for trust, _, _ in reports.values():
        drops.update(trust["dropped"])
    expected = {f"d{i}" for i in range(defenders)} - ({kill} if kill else set())
    return {"seed": seed, "state": res["state"] if res else "no outcome",
            "time": res["time_s"] if res else None, "capturer": res.get("capturer_id") if res else None,
            "peaks": res.get("command_peaks") if res else None, "missing": sorted(expected - set(reports)),
            "tick_errors": sum(r[1] for r in reports.values()), "drops": dict(drops),
            "reformed": len(set(re.findall(r"\[(d\d+)\] .*team re-formed: members \[[\d, ]*\], n = "
                                           rf"{defenders - 1}", log))),
            "killed": "killed" in log}


def main() -> int:
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    own = argv[: argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--defenders", type=int, default=6)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--kill-random", default="", metavar="NAME")
    ap.add_argument("--name", default="row")
    ns = ap.parse_args(own)
    rows = []
    for seed in range(ns.first_seed, ns.first_seed + ns.episodes):
        r = run_episode(seed, extra, ns.defenders, ns.kill_random, ns.timeout)
        rows.append(r)
        print(json.dumps(r), flush=True)
    cap = [r for r in rows if r["state"] == "captured"]
    times = [r["time"] for r in cap]
    over = sum(1 for r in rows if r["peaks"] for v, w, v_max, w_max in r["peaks"].values()
               if v > v_max + 1e-9 or w > w_max + 1e-9)
    drops: Counter[str] = Counter()
    for r in rows:
        drops.update(r["drops"])
    mean = np.mean(times) if times else float("nan")
    print(f"ROW {ns.name}: captured {len(cap)}/{len(rows)}, mean capture {mean:.2f} s; "
          f"outcomes {dict(Counter(r['state'] for r in rows))}; "
          f"episodes with a defender missing its exit report {sum(bool(r['missing']) for r in rows)}; "
          f"tick errors {sum(r['tick_errors'] for r in rows)}; re-formed to n-1 in "
          f"{sum(r['reformed'] >= ns.defenders - 1 for r in rows)} episodes (all survivors); "
          f"robots commanded beyond their limits {over}; drops {dict(drops)}; args {' '.join(extra)}",
          flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
