"""Benchmark (and tuning harness) of the PSO-MPC expert.  Prints figures; not a pass/fail test.

    python bench/bench_pso.py                      # latency of one decision, seconds per batched step
    python bench/bench_pso.py --decisions 2000     # more samples for the single-decision figures
    python bench/bench_pso.py --batches --evaluate 1000 --repeat 2   # and the 1000-episode evaluation
    python bench/bench_pso.py --kernels numpy      # one kernel only (default: compiled,numpy in turn)
    python bench/bench_pso.py --tune --episodes 100 --set expert.k_cap=0.3 --set expert.k_pro=4 ...
                                                   # success / breach / timeout / mean capture time
    python bench/bench_pso.py --search 40 --episodes 100   # random search of the cost weights and inertia
                                                   # (log-uniform in SEARCH_SPACE), one --tune line each

Single decision: ONE defender, ``expert.particles`` x ``expert.iterations`` (paper: 5 x 5, one evaluation
of the initial particles plus 5 updates), horizon ``expert.n_p``, team of ``--n`` defenders; the
previous-solution warm start is on, as in a running episode.  Batched step: :meth:`ExpertPolicy.act` for
``B`` episodes x ``n`` defenders, from the initial states of ``B`` seeded episodes.  Every figure is
measured for the expert's cost kernels (``--kernels``) in alternation in one run, with the ratio per pair.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from formpursuit.policies.base import Observation
from formpursuit.policies.expert import ExpertPolicy
from formpursuit.settings.config import Config, load_config
from formpursuit.sim.batched import Outcome, episode_rngs, initial_state, run_batch
from formpursuit.world import compiled


def _kernels(names: str) -> list[str]:
    """The kernels to time: those asked for that this machine has (compiled needs numba)."""
    wanted = [k.strip() for k in names.split(",") if k.strip()]
    if "compiled" in wanted and not compiled.AVAILABLE:
        print("numba is not installed: timing the numpy kernel only")
        wanted.remove("compiled")
    return wanted


def _summary(label: str, ms: np.ndarray) -> str:
    return (f"{label}: median {np.median(ms):.3f} ms, p99 {np.percentile(ms, 99):.3f} ms, "
            f"min {ms.min():.3f} ms")


def bench_single(cfg: Config, n: int, decisions: int, seed: int, kernels: list[str]) -> None:
    """One decision at a time, the kernels in alternation (decision k of each kernel back to back), each
    with its own generator of the same seed and its own warm start."""
    pols = {k: ExpertPolicy(cfg, kernel=k) for k in kernels}
    rngs = {k: np.random.default_rng(seed) for k in kernels}
    state = initial_state(cfg, n, episode_rngs(seed, 1))
    theta = state.theta[0, 0]
    s_a = np.concatenate([state.attacker_pos[0], state.attacker_vel[0]])
    previous = {k: np.zeros((cfg.expert.n_c, 5)) for k in kernels}
    for k in kernels:
        for _ in range(50):  # warm-up (numba's compilation, caches, allocator)
            previous[k], _ = pols[k].solve(theta, s_a, n, rngs[k], previous=previous[k])
    times = {k: np.empty(decisions) for k in kernels}
    same = 0
    for j in range(decisions):
        best = []
        for k in kernels:
            t0 = time.perf_counter()
            previous[k], _ = pols[k].solve(theta, s_a, n, rngs[k], previous=previous[k])
            times[k][j] = time.perf_counter() - t0
            best.append(previous[k])
        same += all(np.array_equal(best[0], b) for b in best[1:])
    e = cfg.expert
    print(f"single decision (1 defender, {e.particles} particles x {e.iterations} iterations, N_p={e.n_p}, "
          f"N_c={e.n_c}, n={n}), {decisions} decisions per kernel, in alternation:")
    for k in kernels:
        print("  " + _summary(f"{k:8s}", times[k] * 1e3))
    if len(kernels) == 2:
        a, b = kernels
        ratio = times[a] / times[b]
        print(f"  ratio {a}/{b} per pair: median {np.median(ratio):.2f} (median times "
              f"{np.median(times[a]) / np.median(times[b]):.2f}); equal decisions {same}/{decisions}")


def bench_batch(cfg: Config, n: int, batch: int, steps: int, seed: int, kernels: list[str]) -> None:
    """:meth:`ExpertPolicy.act` for ``batch`` episodes x ``n`` defenders, the kernels in alternation."""
    pols = {k: ExpertPolicy(cfg, kernel=k) for k in kernels}
    state = initial_state(cfg, n, episode_rngs(seed, batch))
    obs = Observation(
        theta=state.theta,
        attacker=np.concatenate([state.attacker_pos, state.attacker_vel], axis=-1),
        defender_pos=state.defender_pos,
        defender_vel=state.defender_vel,
        episode=np.arange(batch),
        step=0,
    )
    for k in kernels:
        pols[k].reset(batch, n, np.random.default_rng(seed))
        pols[k].act(obs, np.random.default_rng(seed))  # warm-up
    times = {k: np.empty(steps) for k in kernels}
    for j in range(steps):
        for k in kernels:
            t0 = time.perf_counter()
            pols[k].act(obs, np.random.default_rng(seed + j))
            times[k][j] = time.perf_counter() - t0
    line = ", ".join(f"{k} {np.median(times[k]):.4f} s/step "
                     f"({np.median(times[k]) / (batch * n) * 1e6:.1f} us per decision)" for k in kernels)
    print(f"batched step B={batch} x n={n} ({batch * n} decisions), median of {steps}: {line}")
    if len(kernels) == 2:
        a, b = kernels
        print(f"  ratio {a}/{b} per pair: median {np.median(times[a] / times[b]):.2f}")


def bench_evaluate(cfg: Config, n: int, episodes: int, workers: int, seed: int, repeat: int,
                   kernels: list[str]) -> None:
    """``evaluate`` of the expert (what ``formpursuit evaluate --policy expert`` runs), the kernels in
    alternation, ``repeat`` runs each; numba's compilation in each worker is part of the time."""
    from formpursuit.evaluation.evaluate import evaluate

    walls: dict[str, list[float]] = {k: [] for k in kernels}
    for r in range(repeat):
        for k in kernels:
            res = evaluate(cfg, "expert", n, episodes, seed, progress=False, workers=workers, kernel=k)
            walls[k].append(res.wall_time_s)
            cap = res.outcome == Outcome.CAPTURE
            t = res.end_step[cap] * cfg.world.dt
            print(f"evaluate expert, {episodes} episodes, {workers} workers, kernel {k}, run {r + 1}: "
                  f"{res.wall_time_s:.1f} s, success {cap.mean():.3f}, mean capture time {t.mean():.2f} s",
                  flush=True)
    if len(kernels) == 2:
        a, b = kernels
        ratio = np.array(walls[a]) / np.array(walls[b])
        print(f"  ratio {a}/{b} per pair: {', '.join(f'{x:.2f}' for x in ratio)}")


SEARCH_SPACE = {
    "k_cap": (0.03, 3.0),
    "k_pro": (0.3, 30.0),
    "k_dis": (0.005, 0.5),
    "k_ali": (0.01, 3.0),
    "k_ene": (0.001, 0.1),
}
"""Log-uniform ranges of the random search; ``inertia`` is uniform in [0.5, 1.0], ``capture_model`` either."""


def search(cfg: Config, n: int, episodes: int, seed: int, samples: int, search_seed: int) -> None:
    rng = np.random.default_rng(search_seed)
    for _ in range(samples):
        sets = {
            f"expert.{k}": f"{float(np.exp(rng.uniform(np.log(lo), np.log(hi)))):.3g}"
            for k, (lo, hi) in SEARCH_SPACE.items()
        }
        sets["expert.inertia"] = f"{rng.uniform(0.5, 1.0):.2f}"
        sets["expert.capture_model"] = str(rng.choice(["speed_ratio", "capture_disk"]))
        label = " ".join(f"{k}={v}" for k, v in sets.items())
        tune(cfg.replace(**sets), n, episodes, seed, label)


def tune(cfg: Config, n: int, episodes: int, seed: int, label: str) -> None:
    t0 = time.perf_counter()
    res = run_batch(cfg, ExpertPolicy(cfg), n, seed=seed, episodes=episodes)
    wall = time.perf_counter() - t0
    t = res.end_step * cfg.world.dt
    cap = res.outcome == Outcome.CAPTURE
    mean_cap = float(t[cap].mean()) if cap.any() else float("nan")
    breach = (res.outcome == Outcome.BREACH).mean()
    timeout = (res.outcome == Outcome.TIMEOUT).mean()
    print(
        f"{label}: episodes {episodes} seed {seed} timeout {cfg.world.timeout_s:g}s "
        f"| success {cap.mean():.3f} "
        f"breach {breach:.3f} timeout {timeout:.3f} | mean capture time {mean_cap:.2f}s | wall {wall:.1f}s",
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    ap.add_argument("--n", type=int, default=6, help="team size")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--decisions", type=int, default=500)
    ap.add_argument("--batches", type=int, nargs="*", default=[100, 1000])
    ap.add_argument("--steps", type=int, default=5, help="batched steps timed per batch size")
    ap.add_argument("--kernels", default="compiled,numpy",
                    help="the expert's cost kernels to time, in alternation (comma-separated)")
    ap.add_argument("--evaluate", type=int, default=0, metavar="EPISODES",
                    help="also time the expert's evaluation of EPISODES episodes (1000: the README's row)")
    ap.add_argument("--workers", type=int, default=2, help="workers of --evaluate")
    ap.add_argument("--repeat", type=int, default=1, help="runs of --evaluate per kernel")
    ap.add_argument("--tune", action="store_true", help="run episodes and print outcome figures instead")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--search", type=int, default=0, metavar="K", help="random search: K sampled configs")
    ap.add_argument("--search-seed", type=int, default=0)
    args = ap.parse_args()
    cfg = load_config(scenario=args.scenario, overrides=args.set)
    if args.search:
        search(cfg, args.n, args.episodes, args.seed, args.search, args.search_seed)
        return
    if args.tune:
        tune(cfg, args.n, args.episodes, args.seed, f"{args.scenario} {' '.join(args.set) or '(config)'}")
        return
    kernels = _kernels(args.kernels)
    bench_single(cfg, args.n, args.decisions, args.seed, kernels)
    for b in args.batches:
        bench_batch(cfg, args.n, b, args.steps, args.seed, kernels)
    if args.evaluate:
        bench_evaluate(cfg, args.n, args.evaluate, args.workers, args.seed, args.repeat, kernels)


if __name__ == "__main__":
    main()
