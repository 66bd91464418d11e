"""Throughput of the batched simulator with a cheap policy, and where a step's time goes.

    .venv/bin/python bench/bench_sim.py                 # B = 1, 100, 1000; n = 6; static_arc
    .venv/bin/python bench/bench_sim.py --profile       # plus a per-function breakdown at the largest B
    .venv/bin/python bench/bench_sim.py --traffic       # plus the memory traffic of one step against
                                                        #   the machine's bandwidth
    .venv/bin/python bench/bench_sim.py --full          # plus a real 1000 x 120 s evaluation, 1 and 2 workers

``static_arc`` never captures, so every episode runs to the timeout and a run of ``S`` steps is exactly
``B * S`` episode-steps.  The projection is the wall time of 1000 episodes x 120 s at 15 Hz
(1.8 M episode-steps) at the measured B = 1000 rate, in one process; the target is < 30 s.  Figures only:
nothing here passes or fails, and a busy machine shows lower rates (each figure is the best of --repeat).
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import time

import numpy as np

from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import Config, load_config
from formpursuit.sim import batched as sim
from formpursuit.world.compiled import AVAILABLE as COMPILED

TARGET_S = 30.0


# --- measurements -------------------------------------------------------------------------------------


def timed_run(cfg: Config, policy: str, n: int, batch: int, repeat: int, kernel: str) -> tuple[float, int]:
    """Best wall time of ``repeat`` runs of ``batch`` episodes, and the episode-steps of one run."""
    best, steps = float("inf"), 0
    for r in range(repeat):
        pol = make_policy(policy, cfg)
        t0 = time.perf_counter()
        res = sim.run_batch(cfg, pol, n, seed=r, episodes=batch, kernel=kernel)
        best = min(best, time.perf_counter() - t0)
        steps = int(res.end_step.sum())
    return best, steps


def _config(args: argparse.Namespace, steps: int) -> Config:
    """The configuration of the runs (``--config``, ``--set``), with a timeout of ``steps`` steps."""
    base = load_config(args.config, overrides=args.set)
    return load_config(args.config, overrides=[*args.set, f"world.timeout_s={steps * base.world.dt:.12g}"])


def throughput_table(args: argparse.Namespace, kernel: str) -> dict[int, float]:
    rates: dict[int, float] = {}
    print(f"\n{kernel} kernel: policy {args.policy}, n = {args.n}, best of {args.repeat}")
    print(f"{'B':>6} {'steps':>6} {'wall [s]':>9} {'ms/step':>8} {'episode-steps/s':>16}")
    for batch in args.batches:
        steps = args.steps if batch > 1 else max(args.steps, 600)
        cfg = _config(args, steps)
        wall, ep_steps = timed_run(cfg, args.policy, args.n, batch, args.repeat, kernel)
        per_step = wall / max(ep_steps / batch, 1)
        rates[batch] = ep_steps / wall
        print(f"{batch:>6} {ep_steps // batch:>6} {wall:>9.3f} {per_step * 1e3:>8.3f} {rates[batch]:>16,.0f}")
    return rates


def projected_wall(rates: dict[int, float]) -> float:
    """Seconds of 1000 episodes x 120 s at 15 Hz at the largest batch's rate, in one process."""
    return 1000 * (120 * 15) / rates[max(rates)]


def projection(rates: dict[int, float], label: str) -> None:
    total = 1000 * (120 * 15)
    big = max(rates)
    wall = projected_wall(rates)
    verdict = "meets" if wall < TARGET_S else "misses"
    print(
        f"projected 1000 episodes x 120 s at 15 Hz ({total / 1e6:.1f} M episode-steps) "
        f"at the B = {big} rate, {label}: {wall:.1f} s in one process "
        f"({verdict} the {TARGET_S:.0f} s target); "
        f"{wall / 2:.1f} s if two workers scale perfectly"
    )


PROFILE_ROWS = [
    ("policy.act (static_arc)", "baselines.py", "act"),
    ("control.own_slots", "control.py", "own_slots"),
    ("  formation.own_slot_reference", "formation.py", "own_slot_reference"),
    ("  formation.formation (old own_slots)", "formation.py", "formation"),
    ("  formation.formation_jacobian (old)", "formation.py", "formation_jacobian"),
    ("control.negotiation_term", "control.py", "negotiation_term"),
    ("control.comm_graph", "control.py", "comm_graph"),
    ("control.tracking_input", "control.py", "tracking_input"),
    ("control.project_theta", "control.py", "project_theta"),
    ("attacker (nearest + eq. 1)", "attacker.py", "attacker_input"),
    ("attacker.nearest_defender", "attacker.py", "nearest_defender"),
    ("dynamics.integrate", "dynamics.py", "integrate"),
    ("compiled loop (defenders, physics, outcome)", "kernel.py", "advance"),
    ("sim.step (everything)", "batched.py", "step"),
]


def profile(args: argparse.Namespace, kernel: str) -> None:
    batch = max(args.batches)
    cfg = _config(args, args.steps)
    pol = make_policy(args.policy, cfg)
    sim.run_batch(cfg, pol, args.n, seed=0, episodes=2, kernel=kernel)  # compile outside the profile
    prof = cProfile.Profile()
    prof.enable()
    sim.run_batch(cfg, pol, args.n, seed=0, episodes=batch, kernel=kernel)
    prof.disable()
    stats = pstats.Stats(prof)
    table = stats.stats  # type: ignore[attr-defined]  # {(file, line, func): (cc, nc, tt, ct, callers)}
    total = sum(v[2] for v in table.values())
    print(
        f"\nprofile at B = {batch}, {args.steps} steps, {kernel} kernel; "
        f"cumulative time per function (cProfile adds overhead)"
    )
    print(f"{'function':<44} {'ms/step':>8} {'share':>6}")
    for label, fname, func in PROFILE_ROWS:
        cum = sum(v[3] for k, v in table.items() if k[2] == func and os.path.basename(k[0]) == fname)
        if cum:
            print(f"{label:<44} {cum / args.steps * 1e3:>8.3f} {cum / total:>6.1%}")
    for label, key in (("numpy einsum (all callers, self)", "c_einsum"), ("ndarray.copy (self)", "copy")):
        own = sum(v[2] for k, v in table.items() if key in k[2])
        print(f"{label:<44} {own / args.steps * 1e3:>8.3f} {own / total:>6.1%}")


def bandwidth_gb_s(size_mb: int = 256, repeat: int = 5) -> float:
    """Best copy bandwidth of this machine (read + write) over a buffer much larger than the caches."""
    src = np.ones(size_mb * 2**20 // 8)
    dst = np.empty_like(src)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        best = min(best, time.perf_counter() - t0)
    return 2 * src.nbytes / best / 1e9


def traffic(args: argparse.Namespace, kernel: str) -> None:
    """Memory one step needs against the machine's bandwidth: the time a step would take if moving bytes
    were its only cost.  Two counts: the state itself (read once, written once: the least any simulator
    moves) and the peak of the numpy temporaries a step holds at once (each written and read)."""
    import tracemalloc

    batch = max(args.batches)
    cfg = _config(args, args.steps)
    pol = make_policy(args.policy, cfg)
    state = sim.initial_state(cfg, args.n, sim.episode_rngs(0, batch))
    rng = np.random.default_rng(0)
    for _ in range(3):
        state, _ = sim.step(cfg, state, pol, rng, kernel=kernel)
    steps = 20
    t0 = time.perf_counter()
    for _ in range(steps):
        state, _ = sim.step(cfg, state, pol, rng, kernel=kernel)
    wall = (time.perf_counter() - t0) / steps
    tracemalloc.start()
    total_alloc = 0
    for _ in range(steps):
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        state, _ = sim.step(cfg, state, pol, rng, kernel=kernel)
        total_alloc += tracemalloc.get_traced_memory()[1] - before
    tracemalloc.stop()
    per_step = total_alloc / steps
    state_bytes = sum(a.nbytes for a in (state.defender_pos, state.defender_vel, state.attacker_pos,
                                         state.attacker_vel, state.theta))
    bw = bandwidth_gb_s()
    floor = 2 * per_step / (bw * 1e9)
    print(
        f"\nmemory traffic at B = {batch}, {kernel} kernel: state {state_bytes / 1e6:.2f} MB "
        f"(read + written: "
        f"{2 * state_bytes / 1e6:.2f} MB), peak of a step's temporaries {per_step / 1e6:.2f} MB "
        f"(written + read: {2 * per_step / 1e6:.2f} MB)"
    )
    print(
        f"machine copy bandwidth {bw:.1f} GB/s -> memory-bound floor {floor * 1e3:.3f} ms/step against "
        f"{wall * 1e3:.3f} ms measured ({wall / floor:.0f}x above it: not memory-bound)"
    )


def full_evaluation(args: argparse.Namespace) -> None:
    from formpursuit.evaluation.evaluate import evaluate

    cfg = load_config()
    print(f"\nfull evaluation: {args.policy}, 1000 episodes x {cfg.world.timeout_s:g} s, n = {args.n}")
    for workers in (1, 2):
        res = evaluate(cfg, args.policy, args.n, 1000, 0, workers=workers, progress=False)
        print(f"  workers {workers}: {res.wall_time_s:.1f} s")


def write_results(args: argparse.Namespace, rates: dict[str, dict[int, float]], argv: list[str]) -> None:
    """The ``speed_sim`` entry of the results file (docs/results.json), in the columns of its stored entry."""
    from formpursuit.evaluation.results_file import command_line, measured_here, table_entry, write_entry

    order = sorted(rates, key=lambda k: k != "compiled")  # compiled first, as stored
    rows = [[k, f"{projected_wall(rates[k]):.1f}"] for k in order]
    best = {k: f"{max(r.values()):,.0f}" for k, r in rates.items()}
    entry = table_entry(
        "Projected 1000 x 120 s evaluation of a cheap policy",
        command_line("python bench/bench_sim.py", argv),
        ["kernel", "projected wall [s]"], rows, ["l", "r"], measured=measured_here(),
        setup=f"`{args.policy}`, 1000 episodes x 120 s at 15 Hz at the B = {max(args.batches)} rate, in one "
              f"process; target < {TARGET_S:.0f} s.",
        values={f"{k} kernel, best rate [episode-steps/s]": v for k, v in best.items()})
    write_entry(args.results, "speed_sim", entry)
    print(f"wrote 'speed_sim' into {args.results}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--policy", default="static_arc")
    ap.add_argument("--config", default=None, help="a configuration file (default: the paper's)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a configuration override (repeatable), e.g. defence.filter=false")
    ap.add_argument("--n", type=int, default=6)
    ap.add_argument("--batches", type=lambda s: [int(x) for x in s.split(",")], default=[1, 100, 1000])
    ap.add_argument("--steps", type=int, default=150, help="steps per run (B = 1 runs at least 600)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--kernels", default="numpy,compiled" if COMPILED else "numpy",
                    help="the simulator kernels to measure, comma-separated")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--traffic", action="store_true", help="memory traffic of one step vs the bandwidth")
    ap.add_argument("--results", metavar="FILE.json",
                    help="write the projection into this results file (key speed_sim), keeping the others")
    args = ap.parse_args(argv)
    print(
        f"numpy {np.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.2f}; config {args.config or 'paper'} {' '.join(args.set)}"
    )
    kernels = args.kernels.split(",")
    rates = {k: throughput_table(args, k) for k in kernels}
    for k in kernels:
        projection(rates[k], f"{k} kernel")
    if len(kernels) == 2:
        first, second = rates[kernels[0]], rates[kernels[1]]
        for batch in first:
            print(f"  {kernels[1]} / {kernels[0]} at B = {batch}: x{second[batch] / first[batch]:.2f}")
    if args.results:
        write_results(args, rates, sys.argv[1:] if argv is None else argv)
    if args.profile:
        for k in kernels:
            profile(args, k)
    if args.traffic:
        for k in kernels:
            traffic(args, k)
    if args.full:
        full_evaluation(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
