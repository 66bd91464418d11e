"""The batched simulator against VMAS ``simple_tag`` (6 chasers, 1 evader), side by side on one core.

    .venv/bin/pip install vmas==1.5.2          # optional benchmark dependency (needs torch==2.13.0)
    .venv/bin/python bench/bench_vs_vmas.py    # B = 1000, best of --repeat, runs interleaved

Both simulators step ``B`` parallel worlds of 7 agents; a figure is (worlds x steps) / wall time.  Both
run in this one process, pinned to one CPU, with numpy's and torch's thread pools at one thread, and the
two are timed in turn (A, B, A, B, ...) so that a busy machine slows both alike; the ratio of the medians
is the figure to read.  The simulator runs with both of its kernels (numpy, and compiled when numba
is installed), which give the same numbers.  VMAS gets fixed random actions in ``[-1, 1]``; formpursuit
runs the ``static_arc``
baseline, whose episodes all last to the step limit, so no world finishes early.  Figures only: nothing
here passes or fails.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy and torch start their pools
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np

from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import load_config
from formpursuit.sim.batched import run_batch
from formpursuit.world.compiled import AVAILABLE as COMPILED

TARGET_RATIO = 10.0


def pin_to_one_cpu() -> str:
    if hasattr(os, "sched_setaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    return "not pinned (no sched_setaffinity here)"


def formpursuit_run(batch: int, steps: int, n: int, kernel: str) -> Callable[[], float]:
    cfg = load_config(overrides=[f"world.timeout_s={steps / 15:.12g}"])

    def run() -> float:
        policy = make_policy("static_arc", cfg)
        t0 = time.perf_counter()
        res = run_batch(cfg, policy, n, seed=0, episodes=batch, kernel=kernel)
        wall = time.perf_counter() - t0
        return float(res.end_step.sum()) / wall

    return run


def vmas_run(batch: int, steps: int, n: int) -> Callable[[], float] | None:
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(1)
    env = vmas.make_env(
        "simple_tag", num_envs=batch, device="cpu", continuous_actions=True, seed=0,
        num_adversaries=n, num_good_agents=1,
    )
    gen = torch.Generator().manual_seed(0)
    actions = [torch.rand((batch, 2), generator=gen) * 2 - 1 for _ in env.agents]  # fixed, in [-1, 1]

    def run() -> float:
        env.reset()
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        wall = time.perf_counter() - t0
        return batch * steps / wall

    return run


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--n", type=int, default=6, help="chasers / defenders")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--results", metavar="FILE.json",
                    help="write the rates into this results file (key speed_vs_vmas), keeping the others")
    args = ap.parse_args(argv)
    pinned = pin_to_one_cpu()
    print(f"numpy {np.__version__}, python {sys.version.split()[0]}, {pinned}, "
          f"load average {os.getloadavg()[0]:.2f}")
    kernels = ["numpy", "compiled"] if COMPILED else ["numpy"]
    runs: dict[str, Callable[[], float]] = {
        f"formpursuit ({k} kernel)": formpursuit_run(args.batch, args.steps, args.n, k) for k in kernels
    }
    theirs = vmas_run(args.batch, args.steps, args.n)
    if theirs is None:
        print("vmas is not installed: `pip install vmas==1.5.2` (with torch==2.13.0) to measure the ratio")
    else:
        runs["vmas simple_tag"] = theirs
    if not COMPILED:
        print("numba is not installed: `pip install numba==0.68.1` to measure the compiled kernel")
    for run in runs.values():  # warm-up: imports, compilation, caches, allocator
        run()
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(args.repeat):  # in turn, so that a busy machine slows every one alike
        for name, run in runs.items():
            rates[name].append(run())
    print(f"B = {args.batch}, {args.steps} steps, {args.n} + 1 agents, {args.repeat} runs each (median)")
    med = {name: statistics.median(r) for name, r in rates.items()}
    for name, r in rates.items():
        print(f"  {name:<31} {med[name]:>12,.0f} steps/s  (min {min(r):,.0f}, max {max(r):,.0f})")
    if "vmas simple_tag" in med:
        for k in kernels:
            ratio = med[f"formpursuit ({k} kernel)"] / med["vmas simple_tag"]
            verdict = "meets" if ratio >= TARGET_RATIO else "misses"
            print(f"  {k} kernel / vmas: {ratio:.1f}x ({verdict} the {TARGET_RATIO:.0f}x target)")
    if args.results:
        write_results(args, med, kernels, sys.argv[1:] if argv is None else argv)
    return 0


def write_results(args: argparse.Namespace, med: dict[str, float], kernels: list[str],
                  argv: list[str]) -> None:
    """The ``speed_vs_vmas`` entry of the results file (docs/results.json), in its stored columns."""
    from formpursuit.evaluation.results_file import command_line, measured_here, table_entry, write_entry

    order = [f"formpursuit ({k} kernel)" for k in ("compiled", "numpy") if k in kernels] + ["vmas simple_tag"]
    rows = [[name, f"{med[name]:,.0f}"] for name in order if name in med]
    values = {f"{k} kernel / vmas": f"{med[f'formpursuit ({k} kernel)'] / med['vmas simple_tag']:.1f}x"
              for k in ("compiled", "numpy") if k in kernels and "vmas simple_tag" in med}
    entry = table_entry(
        "Batched simulator against VMAS simple_tag", command_line("python bench/bench_vs_vmas.py", argv),
        ["simulator", "episode-steps/s"], rows, ["l", "r"], measured=measured_here(),
        setup=f"{args.n} chasers, 1 evader, B = {args.batch}, {args.steps} steps, one core, median of "
              f"{args.repeat} runs timed in turn; target >= {TARGET_RATIO:.0f}x.",
        **({"values": values} if values else {"notes": ["vmas was not installed: no ratio."]}))
    write_entry(args.results, "speed_vs_vmas", entry)
    print(f"wrote 'speed_vs_vmas' into {args.results}")


if __name__ == "__main__":
    raise SystemExit(main())
