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
import resource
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
        "--kernel", args.kernel,
    ]  # fmt: skip
    for item in args.overrides:
        cmd += ["--set", item]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the evaluation and its workers
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        return {"policy": policy, "wall": wall, "error": proc.stderr.strip().splitlines()[-1:]}
    data = json.loads(out.read_text())
    return {"policy": policy, "wall": wall, "cpu": cpu, **data}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("policies", nargs="*", help="default: every available policy")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--defenders", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--kernel", choices=("auto", "numpy", "compiled"), default="auto")
    ap.add_argument("--results", metavar="FILE.json",
                    help="write the rows into this results file (key evaluate_wall), keeping the others")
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
    rows: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for policy in policies:
            row = run_one(policy, args, Path(tmp))
            wall = float(row["wall"])  # type: ignore[arg-type]
            if "error" in row:
                print(f"| {policy:<13} | {wall:>8.1f} | failed: {row['error']}", flush=True)
                continue
            rows.append(row)
            mean = row["mean_capture_time_s"]
            mean_s = "n/a" if mean is None else f"{mean:.2f}"
            print(
                f"| {policy:<13} | {wall:>8.1f} | {wall / args.episodes * 1e3:>10.2f} | "
                f"{row['success_rate']:>7.3f} | {mean_s:>16} | {row['timeout_s']:>11g} |",
                flush=True,
            )
    if args.results and rows:
        write_results(args, rows, sys.argv[1:] if argv is None else argv)
    return 0


def write_results(args: argparse.Namespace, rows: list[dict[str, object]], argv: list[str]) -> None:
    """The ``evaluate_wall`` entry of the results file (docs/results.json), in its stored columns."""
    from formpursuit.evaluation.results_file import command_line, measured_here, table_entry, write_entry

    def fmt(row: dict[str, object]) -> list[str]:
        mean = row["mean_capture_time_s"]
        return [str(row["policy"]), str(row["kernel"]), str(row["episodes"]), str(row["workers"]),
                f"{float(row['wall']):.1f}", f"{float(row['cpu']):.0f}",  # type: ignore[arg-type]
                f"{float(row['success_rate']):.3f}",  # type: ignore[arg-type]
                "n/a" if mean is None else f"{float(mean):.2f}"]  # type: ignore[arg-type]

    entry = table_entry(
        f"Wall time of a {args.episodes}-episode evaluation",
        command_line("python bench/bench_evaluate.py", argv),
        ["policy", "kernel", "episodes", "workers", "wall [s]", "CPU [s]", "success", "mean capture [s]"],
        [fmt(r) for r in rows], ["l", "l", "r", "r", "r", "r", "r", "r"], measured=measured_here(),
        setup=f"Scenario `{args.scenario}`, {args.defenders} defenders, seed {args.seed}; each policy its "
              "own `formpursuit evaluate` process (wall time with start-up; CPU of it and its workers).")
    write_entry(args.results, "evaluate_wall", entry)
    print(f"wrote 'evaluate_wall' into {args.results}")


if __name__ == "__main__":
    sys.exit(main())
