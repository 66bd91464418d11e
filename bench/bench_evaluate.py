"""Wall time of ``formpursuit evaluate`` for 1000 episodes, per policy, as a table.

    .venv/bin/python bench/bench_evaluate.py                          # every available policy
    .venv/bin/python bench/bench_evaluate.py direct schedule --workers 2
    .venv/bin/python bench/bench_evaluate.py expert --episodes 100 --set world.timeout_s=60

Each policy runs as its own ``python -m formpursuit evaluate`` process (the wall time includes start-up
and imports, as a user sees it); the metrics come from its ``--json`` file.  Figures only, never pass/fail.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from formpursuit.policies.registry import available_policies


def run_one(policy: str, args: argparse.Namespace, folder: Path) -> dict[str, object]:
    out = folder / f"{policy.replace('+', '_')}.json"
    cmd = [
        sys.executable, "-m", "formpursuit", "evaluate", "--policy", policy,
        "--episodes", str(args.episodes), "--defenders", str(args.defenders), "--seed", str(args.seed),
        "--workers", str(args.workers), "--scenario", args.scenario, "--json", str(out), "--no-progress",
    ]  # fmt: skip
    for item in args.overrides:
        cmd += ["--set", item]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"policy": policy, "wall": wall, "error": proc.stderr.strip().splitlines()[-1:]}
    data = json.loads(out.read_text())
    return {"policy": policy, "wall": wall, **data}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("policies", nargs="*", help="default: every available policy")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--defenders", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    args = ap.parse_args(argv)
    policies = args.policies or available_policies()
    print(
        f"formpursuit evaluate, {args.episodes} episodes, {args.defenders} defenders, "
        f"scenario {args.scenario}, "
        f"workers {args.workers}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}"
        + (f", --set {' '.join(args.overrides)}" if args.overrides else "")
    )
    header = (
        f"| {'policy':<13} | {'wall [s]':>8} | {'ms/episode':>10} | {'success':>7} "
        f"| {'mean capture [s]':>16} | {'timeout [s]':>11} |"
    )
    print(header)
    print("|" + "|".join("-" * (len(c)) for c in header.split("|")[1:-1]) + "|")
    with tempfile.TemporaryDirectory() as tmp:
        for policy in policies:
            row = run_one(policy, args, Path(tmp))
            wall = float(row["wall"])  # type: ignore[arg-type]
            if "error" in row:
                print(f"| {policy:<13} | {wall:>8.1f} | failed: {row['error']}", flush=True)
                continue
            mean = row["mean_capture_time_s"]
            mean_s = "n/a" if mean is None else f"{mean:.2f}"
            print(
                f"| {policy:<13} | {wall:>8.1f} | {wall / args.episodes * 1e3:>10.2f} | "
                f"{row['success_rate']:>7.3f} | {mean_s:>16} | {row['timeout_s']:>11g} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
