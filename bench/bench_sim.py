"""Throughput of the batched simulator with a cheap policy, and where a step's time goes.

    .venv/bin/python bench/bench_sim.py                 # B = 1, 100, 1000; n = 6; static_arc
    .venv/bin/python bench/bench_sim.py --profile       # plus a per-function breakdown at the largest B
    .venv/bin/python bench/bench_sim.py --proposed      # plus the same with the slot, negotiation and
                                                        #   graph kernels proposed for control.py
                                                        #   (checked equal to the current ones)
    .venv/bin/python bench/bench_sim.py --full          # plus a real 1000 x 120 s evaluation, 1 and 2 workers

``static_arc`` never captures, so every episode runs to the timeout and a run of ``S`` steps is exactly
``B * S`` episode-steps.  The projection is the wall time of 1000 episodes x 120 s at 15 Hz
(1.8 M episode-steps) at the measured B = 1000 rate, in one process; the target is < 30 s.  Figures only:
nothing here passes or fails, and a busy machine shows lower rates (each figure is the best of --repeat).
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import os
import pstats
import sys
import time
from collections.abc import Iterator

import numpy as np

from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import Config, load_config
from formpursuit.sim import batched as sim
from formpursuit.world import control
from formpursuit.world.dynamics import Array, wrap_angle
from formpursuit.world.formation import _coefficients

TARGET_S = 30.0


# --- proposed kernels (suggested for src/formpursuit/world/control.py; identical results)
# ----------------------


def own_slots_direct(theta: Array, theta_dot: Array) -> tuple[Array, Array]:
    """Slot ``i`` of ``F(theta_i, n)`` and its velocity, per coordinate.

    ``formation.own_slot_reference`` computes the same sums over ``[..., n, n-1, 2]`` arrays built with
    ``np.stack`` (unit and perpendicular vectors); here ``p_i* = p_c + zeta sum_k M[i, k] [cos, sin](psi_k)``
    and its time derivative are summed per coordinate from ``cos psi`` and ``sin psi`` alone.
    """
    n = theta.shape[-2]
    if n == 1:
        return theta[..., :2].copy(), theta_dot[..., :2].copy()
    c, m = _coefficients(n)  # c [n-1], m [n, n-1]: row i of m belongs to defender i
    zeta = theta[..., 3:4]
    psi = theta[..., 2:3] + np.pi / 2 + c * theta[..., 4:5]  # [..., n, n-1]
    cos, sin = np.cos(psi), np.sin(psi)
    mc, ms = m * cos, m * sin
    ref = theta[..., :2].copy()
    ref[..., 0] += zeta[..., 0] * mc.sum(-1)
    ref[..., 1] += zeta[..., 0] * ms.sum(-1)
    turn = zeta * (theta_dot[..., 2:3] + c * theta_dot[..., 4:5])  # zeta * psi_k'
    zdot = theta_dot[..., 3:4]
    vel = theta_dot[..., :2].copy()
    vel[..., 0] += (zdot * mc - turn * ms).sum(-1)
    vel[..., 1] += (zdot * ms + turn * mc).sum(-1)
    return ref, vel


def negotiation_matmul(theta: Array, adj: Array, c_neg: float) -> Array:
    """Eq. 3 with ``sum_j a_ij (theta_j - theta_i) = (A theta)_i - deg_i theta_i`` for the linear
    components; only ``phi`` needs the wrapped pairwise differences."""
    a = adj.astype(theta.dtype)
    out = a @ theta - a.sum(-1, keepdims=True) * theta
    dphi = wrap_angle(theta[..., None, :, 2] - theta[..., :, None, 2])  # [..., i, j]
    out[..., 2] = (a * dphi).sum(-1)
    return c_neg * out


def comm_graph_squared(p: Array, r_com: float) -> np.ndarray:
    """Adjacency from squared distances per axis: no ``linalg.norm`` over ``[..., n, n, 2]``, no sqrt."""
    dx = p[..., :, None, 0] - p[..., None, :, 0]
    dy = p[..., :, None, 1] - p[..., None, :, 1]
    adj = dx * dx + dy * dy < r_com * r_com
    adj &= ~np.eye(p.shape[-2], dtype=bool)
    return adj


PROPOSED = {
    "own_slots": own_slots_direct,
    "negotiation_term": negotiation_matmul,
    "comm_graph": comm_graph_squared,
}


@contextlib.contextmanager
def proposed_kernels() -> Iterator[None]:
    """Swap the proposed kernels into ``sim``'s namespace for the duration (a what-if measurement)."""
    saved = {name: getattr(sim, name) for name in PROPOSED}
    for name, fn in PROPOSED.items():
        setattr(sim, name, fn)
    try:
        yield
    finally:
        for name, fn in saved.items():
            setattr(sim, name, fn)


def check_proposed(n: int) -> float:
    """Largest difference between the current and the proposed kernels on random input."""
    rng = np.random.default_rng(0)
    theta = rng.normal(size=(200, n, 5))
    theta_dot = rng.normal(size=(200, n, 5))
    p = rng.normal(size=(200, n, 2)) * 3.0
    adj = control.comm_graph(p, 4.0)
    a, b = control.own_slots(theta, theta_dot), own_slots_direct(theta, theta_dot)
    neg = control.negotiation_term(theta, adj, 1.5) - negotiation_matmul(theta, adj, 1.5)
    graph = np.count_nonzero(adj != comm_graph_squared(p, 4.0))
    return float(max(np.abs(a[0] - b[0]).max(), np.abs(a[1] - b[1]).max(), np.abs(neg).max(), graph))


# --- measurements -------------------------------------------------------------------------------------


def timed_run(cfg: Config, policy: str, n: int, batch: int, repeat: int) -> tuple[float, int]:
    """Best wall time of ``repeat`` runs of ``batch`` episodes, and the episode-steps of one run."""
    best, steps = float("inf"), 0
    for r in range(repeat):
        pol = make_policy(policy, cfg)
        t0 = time.perf_counter()
        res = sim.run_batch(cfg, pol, n, seed=r, episodes=batch)
        best = min(best, time.perf_counter() - t0)
        steps = int(res.end_step.sum())
    return best, steps


def throughput_table(args: argparse.Namespace, label: str) -> dict[int, float]:
    rates: dict[int, float] = {}
    print(f"\n{label}: policy {args.policy}, n = {args.n}, best of {args.repeat}")
    print(f"{'B':>6} {'steps':>6} {'wall [s]':>9} {'ms/step':>8} {'episode-steps/s':>16}")
    for batch in args.batches:
        steps = args.steps if batch > 1 else max(args.steps, 600)
        cfg = load_config(overrides=[f"world.timeout_s={steps * (1 / 15):.12g}"])
        wall, ep_steps = timed_run(cfg, args.policy, args.n, batch, args.repeat)
        per_step = wall / max(ep_steps / batch, 1)
        rates[batch] = ep_steps / wall
        print(f"{batch:>6} {ep_steps // batch:>6} {wall:>9.3f} {per_step * 1e3:>8.3f} {rates[batch]:>16,.0f}")
    return rates


def projection(rates: dict[int, float], label: str) -> None:
    total = 1000 * (120 * 15)
    big = max(rates)
    wall = total / rates[big]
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
    ("sim.step (everything)", "batched.py", "step"),
]


def profile(args: argparse.Namespace, proposed: bool) -> None:
    batch = max(args.batches)
    cfg = load_config(overrides=[f"world.timeout_s={args.steps * (1 / 15):.12g}"])
    pol = make_policy(args.policy, cfg)
    prof = cProfile.Profile()
    ctx = proposed_kernels() if proposed else contextlib.nullcontext()
    with ctx:
        prof.enable()
        sim.run_batch(cfg, pol, args.n, seed=0, episodes=batch)
        prof.disable()
    stats = pstats.Stats(prof)
    table = stats.stats  # type: ignore[attr-defined]  # {(file, line, func): (cc, nc, tt, ct, callers)}
    total = sum(v[2] for v in table.values())
    names = {k: fn.__name__ for k, fn in PROPOSED.items()} if proposed else {}
    print(
        f"\nprofile at B = {batch}, {args.steps} steps{' (proposed kernels)' if proposed else ''}; "
        f"cumulative time per function (cProfile adds overhead)"
    )
    print(f"{'function':<44} {'ms/step':>8} {'share':>6}")
    for label, fname, func in PROFILE_ROWS:
        func = names.get(func, func)
        fname = "bench_sim.py" if func in names.values() else fname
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


def traffic(args: argparse.Namespace) -> None:
    """Memory one step needs against the machine's bandwidth: the time a step would take if moving bytes
    were its only cost.  Two counts: the state itself (read once, written once: the least any simulator
    moves) and the peak of the numpy temporaries a step holds at once (each written and read)."""
    import tracemalloc

    batch = max(args.batches)
    cfg = load_config(overrides=[f"world.timeout_s={args.steps * (1 / 15):.12g}"])
    pol = make_policy(args.policy, cfg)
    state = sim.initial_state(cfg, args.n, sim.episode_rngs(0, batch))
    rng = np.random.default_rng(0)
    for _ in range(3):
        state, _ = sim.step(cfg, state, pol, rng)
    steps = 20
    t0 = time.perf_counter()
    for _ in range(steps):
        state, _ = sim.step(cfg, state, pol, rng)
    wall = (time.perf_counter() - t0) / steps
    tracemalloc.start()
    total_alloc = 0
    for _ in range(steps):
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        state, _ = sim.step(cfg, state, pol, rng)
        total_alloc += tracemalloc.get_traced_memory()[1] - before
    tracemalloc.stop()
    per_step = total_alloc / steps
    state_bytes = sum(a.nbytes for a in (state.defender_pos, state.defender_vel, state.attacker_pos,
                                         state.attacker_vel, state.theta))
    bw = bandwidth_gb_s()
    floor = 2 * per_step / (bw * 1e9)
    print(
        f"\nmemory traffic at B = {batch}: state {state_bytes / 1e6:.2f} MB (read + written: "
        f"{2 * state_bytes / 1e6:.2f} MB), peak of a step's temporaries {per_step / 1e6:.2f} MB "
        f"(written + read: {2 * per_step / 1e6:.2f} MB)"
    )
    print(
        f"machine copy bandwidth {bw:.1f} GB/s -> memory-bound floor {floor * 1e3:.3f} ms/step against "
        f"{wall * 1e3:.3f} ms measured ({wall / floor:.0f}x above it: the step is bound by the number of "
        "numpy calls and their per-call overhead, not by memory)"
    )


def full_evaluation(args: argparse.Namespace) -> None:
    from formpursuit.evaluation.evaluate import evaluate

    cfg = load_config()
    print(f"\nfull evaluation: {args.policy}, 1000 episodes x {cfg.world.timeout_s:g} s, n = {args.n}")
    for workers in (1, 2):
        res = evaluate(cfg, args.policy, args.n, 1000, 0, workers=workers, progress=False)
        print(f"  workers {workers}: {res.wall_time_s:.1f} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--policy", default="static_arc")
    ap.add_argument("--n", type=int, default=6)
    ap.add_argument("--batches", type=lambda s: [int(x) for x in s.split(",")], default=[1, 100, 1000])
    ap.add_argument("--steps", type=int, default=150, help="steps per run (B = 1 runs at least 600)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--proposed", action="store_true")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--traffic", action="store_true", help="memory traffic of one step vs the bandwidth")
    args = ap.parse_args(argv)
    print(
        f"numpy {np.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    rates = throughput_table(args, "current core")
    projection(rates, "current core")
    if args.profile:
        profile(args, proposed=False)
    if args.proposed:
        print(f"\nproposed kernels differ from the current ones by at most {check_proposed(args.n):.1e}")
        with proposed_kernels():
            rates_p = throughput_table(args, "proposed kernels")
        projection(rates_p, "proposed kernels")
        for batch in rates:
            print(f"  speed-up at B = {batch}: x{rates_p[batch] / rates[batch]:.2f}")
        if args.profile:
            profile(args, proposed=True)
    if args.traffic:
        traffic(args)
    if args.full:
        full_evaluation(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
