"""Benchmark (and tuning harness) of the PSO-MPC expert.  Prints figures; not a pass/fail test.

    python bench/bench_pso.py                      # latency of one decision, seconds per batched step
    python bench/bench_pso.py --decisions 2000     # more samples for the single-decision figures
    python bench/bench_pso.py --batches --evaluate 1000 --repeat 2   # and the 1000-episode evaluation
    python bench/bench_pso.py --kernels numpy      # one kernel only (default: compiled,numpy in turn)
    python bench/bench_pso.py --profile 100        # where an evaluation's time goes (first kernel)
    python bench/bench_pso.py --pieces             # ns per call of the compiled loop's parts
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
from pathlib import Path
from typing import Any

import numpy as np

from formpursuit.policies.base import Observation
from formpursuit.policies.expert import ExpertPolicy
from formpursuit.settings.config import Config, load_config
from formpursuit.sim.batched import Outcome, episode_rngs, initial_state, run_batch
from formpursuit.world import compiled

clock = time.process_time
"""This process's CPU time by default: other work on a shared machine then does not inflate the in-process
figures (``--wall``: wall-clock time instead).  The evaluation's figure is ``evaluate``'s own wall time."""


def _clock_name() -> str:
    return "wall-clock" if clock is time.perf_counter else "CPU"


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
            t0 = clock()
            previous[k], _ = pols[k].solve(theta, s_a, n, rngs[k], previous=previous[k])
            times[k][j] = clock() - t0
            best.append(previous[k])
        same += all(np.array_equal(best[0], b) for b in best[1:])
    e = cfg.expert
    print(f"single decision (1 defender, {e.particles} particles x {e.iterations} iterations, N_p={e.n_p}, "
          f"N_c={e.n_c}, n={n}), {decisions} decisions per kernel, in alternation, {_clock_name()} time:")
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
            t0 = clock()
            pols[k].act(obs, np.random.default_rng(seed + j))
            times[k][j] = clock() - t0
    line = ", ".join(f"{k} {np.median(times[k]):.4f} s/step "
                     f"({np.median(times[k]) / (batch * n) * 1e6:.1f} us per decision)" for k in kernels)
    print(f"batched step B={batch} x n={n} ({batch * n} decisions), median of {steps}, {_clock_name()} time: "
          f"{line}")
    if len(kernels) == 2:
        a, b = kernels
        print(f"  ratio {a}/{b} per pair: median {np.median(times[a] / times[b]):.2f}")


def _cpu_with_children() -> float:
    """User + system CPU seconds of this process and of its reaped children (the evaluation's workers)."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def bench_evaluate(cfg: Config, n: int, episodes: int, workers: int, seed: int, repeat: int,
                   kernels: list[str]) -> None:
    """``evaluate`` of the expert (what ``formpursuit evaluate --policy expert`` runs), the kernels in
    alternation, ``repeat`` runs each: its wall time and the CPU time of this process and its workers
    (numba's compilation in each worker included)."""
    from formpursuit.evaluation.evaluate import evaluate

    walls: dict[str, list[float]] = {k: [] for k in kernels}
    cpus: dict[str, list[float]] = {k: [] for k in kernels}
    for r in range(repeat):
        for k in kernels:
            cpu0 = _cpu_with_children()
            res = evaluate(cfg, "expert", n, episodes, seed, progress=False, workers=workers, kernel=k)
            cpus[k].append(_cpu_with_children() - cpu0)
            walls[k].append(res.wall_time_s)
            cap = res.outcome == Outcome.CAPTURE
            t = res.end_step[cap] * cfg.world.dt
            print(f"evaluate expert, {episodes} episodes, {workers} workers, kernel {k}, run {r + 1}: "
                  f"wall {res.wall_time_s:.1f} s, CPU {cpus[k][-1]:.1f} s, success {cap.mean():.3f}, "
                  f"mean capture time {t.mean():.2f} s", flush=True)
    if len(kernels) == 2:
        a, b = kernels
        wall = np.array(walls[a]) / np.array(walls[b])
        cpu = np.array(cpus[a]) / np.array(cpus[b])
        print(f"  ratio {a}/{b} per pair: wall {', '.join(f'{x:.2f}' for x in wall)}; "
              f"CPU {', '.join(f'{x:.2f}' for x in cpu)}")


def bench_profile(cfg: Config, n: int, episodes: int, seed: int, kernel: str) -> None:
    """Where an expert evaluation's time goes: ``episodes`` episodes in this process under cProfile, the
    functions with the largest own time, as shares of the total."""
    import cProfile
    import pstats

    run_batch(cfg, ExpertPolicy(cfg, kernel=kernel), n, seed=seed, episodes=2, kernel=kernel)  # compile
    prof = cProfile.Profile(clock)
    prof.enable()
    t0 = clock()
    run_batch(cfg, ExpertPolicy(cfg, kernel=kernel), n, seed=seed, episodes=episodes, kernel=kernel)
    wall = clock() - t0
    prof.disable()
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    rows = sorted(((v[2], f"{Path(k[0]).name}:{k[2]}") for k, v in stats.items()), reverse=True)
    total = sum(r[0] for r in rows)
    print(f"profile of {episodes} episodes in one process, kernel {kernel}: {wall:.1f} s under cProfile "
          f"({_clock_name()} time)")
    for own, name in rows[:10]:
        print(f"  {100 * own / total:5.1f}%  {own:7.2f} s  {name}")


def bench_pieces(cfg: Config, n: int, repeat: int) -> None:
    """The compiled loop's parts, each called ``repeat`` times in a compiled loop of its own: ns per call
    (one step of one rollout calls the slots, the terms with the nearest slot, and the attacker's step)."""
    import numba

    from formpursuit.policies import cost
    from formpursuit.world import attacker, control, formation

    ro = ExpertPolicy(cfg, kernel="compiled").rollout(n)
    c, m, est, geo, _, _, att = ro._loop_args

    @numba.njit
    def slots(k: int, th: np.ndarray, c: np.ndarray, m: np.ndarray) -> float:
        xs, ys, acc = np.empty(m.shape[0]), np.empty(m.shape[0]), 0.0
        for _ in range(k):
            th[2] += 1e-7
            formation.slots_scalar(th, c, m, xs, ys)
            acc += xs[0]
        return acc

    @numba.njit
    def terms(k: int, xs: np.ndarray, ys: np.ndarray, geo: np.ndarray) -> float:
        r, scratch, acc = np.empty(xs.size), np.empty((5, xs.size)), 0.0
        for j in range(k):
            pax = 0.1 + j * 1e-9
            attacker.nearest_scalar(pax, 5.0, xs, ys, r)
            out = cost.terms_scalar(pax, 5.0, xs, ys, r, 0.0, 0.0, geo, scratch)
            acc += out[0] + out[1]
        return acc

    @numba.njit
    def step(k: int, att: np.ndarray) -> float:
        pax, pay, vax, vay = 3.0, 4.0, 0.0, 0.0
        for _ in range(k):
            pax, pay, vax, vay = attacker.complex_step_scalar(pax, pay, vax, vay, 0.5, 0.2, 3.0, att)
        return pax

    @numba.njit
    def trajectory(k: int, th0: np.ndarray, x: np.ndarray, hold: np.ndarray, est: np.ndarray) -> float:
        th, acc = np.empty((hold.size + 1, 5)), 0.0
        for _ in range(k):
            th0[0] += 1e-9
            control.open_loop_scalar(th0, x, hold, est, th)
            acc += th[-1, 0]
        return acc

    theta = np.array([0.1, 0.2, 0.3, cfg.formation.zeta_init, -1.0])
    xs = np.linspace(-1.0, 1.0, n)
    x = np.random.default_rng(0).uniform(-0.1, 0.1, ro._hold.max() * 5 + 5)
    calls = {
        "slots F(theta, n)": lambda k: slots(k, theta.copy(), c, m),
        "nearest slot + step terms": lambda k: terms(k, xs, xs * 0.5, geo),
        "attacker step (eq. 1)": lambda k: step(k, att),
        "theta trajectory (per rollout)": lambda k: trajectory(k, theta.copy(), x, ro._hold, est),
    }
    print(f"the compiled loop's parts (n = {n}), ns per call, best of 3 x {repeat}:")
    for label, fn in calls.items():
        fn(10)
        best = min(_timed(fn, repeat) for _ in range(3))
        print(f"  {label:32s} {best / repeat * 1e9:7.1f}")


def _timed(fn: Any, repeat: int) -> float:
    t0 = clock()
    fn(repeat)
    return clock() - t0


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
                    help="also time the expert's evaluation of EPISODES episodes (1000: evaluate_wall)")
    ap.add_argument("--workers", type=int, default=2, help="workers of --evaluate")
    ap.add_argument("--repeat", type=int, default=1, help="runs of --evaluate per kernel")
    ap.add_argument("--profile", type=int, default=0, metavar="EPISODES",
                    help="profile EPISODES episodes of the expert (first kernel of --kernels) and stop")
    ap.add_argument("--pieces", action="store_true", help="time the compiled loop's parts and stop")
    ap.add_argument("--wall", action="store_true", help="wall-clock time instead of this process's CPU time")
    ap.add_argument("--tune", action="store_true", help="run episodes and print outcome figures instead")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--search", type=int, default=0, metavar="K", help="random search: K sampled configs")
    ap.add_argument("--search-seed", type=int, default=0)
    args = ap.parse_args()
    cfg = load_config(scenario=args.scenario, overrides=args.set)
    global clock
    if args.wall:
        clock = time.perf_counter
    if args.search:
        search(cfg, args.n, args.episodes, args.seed, args.search, args.search_seed)
        return
    if args.tune:
        tune(cfg, args.n, args.episodes, args.seed, f"{args.scenario} {' '.join(args.set) or '(config)'}")
        return
    kernels = _kernels(args.kernels)
    if args.profile:
        bench_profile(cfg, args.n, args.profile, args.seed, kernels[0])
        return
    if args.pieces:
        bench_pieces(cfg, args.n, 200_000)
        return
    if args.decisions:
        bench_single(cfg, args.n, args.decisions, args.seed, kernels)
    for b in args.batches:
        bench_batch(cfg, args.n, b, args.steps, args.seed, kernels)
    if args.evaluate:
        bench_evaluate(cfg, args.n, args.evaluate, args.workers, args.seed, args.repeat, kernels)


if __name__ == "__main__":
    main()
