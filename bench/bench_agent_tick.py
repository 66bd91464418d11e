"""Cost of one robot's tick: ``DefenderAgent.tick`` (the defender step for itself among the neighbours it
hears) as a defender node runs it, in microseconds per tick; figures only.

    .venv/bin/python bench/bench_agent_tick.py [--ticks 2000] [--policy schedule]

A team of 6 at paper scale, the robot hearing 5 neighbours, W-MSR trimming 1 and the bounded negotiation
term (the nodes' settings); the attacker once far from the disk (no threat) and once close enough for the
last line to act.  Each figure is the median of 5 rounds of ``--ticks`` ticks.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from formpursuit.policies.registry import make_policy
from formpursuit.robot.agent import DefenderAgent
from formpursuit.settings.config import load_config


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--policy", default="schedule")
    args = ap.parse_args()
    cfg = load_config()
    rng = np.random.default_rng(0)
    agent = DefenderAgent(cfg, 6, 2, make_policy(args.policy, cfg), [0.0, 0.0, 0.5, 2.0, 0.1], trim_f=1,
                          bound_negotiation=True)
    agent.reset(rng)
    neighbours = [(np.array([1.0 * j, 0.5]), np.array([0.1 * j, 0.0, 0.5, 2.0, 0.1])) for j in range(5)]
    cases = (("far (no threat)", [8.0, 0.0, -1.0, 0.0]), ("close (last line)", [3.5, 0.0, -2.0, 0.0]))
    for label, attacker in cases:
        rounds = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(args.ticks):
                agent.tick([0.2, 0.1], [0.0, 0.0], attacker, neighbours, cfg.world.dt, rng)
            rounds.append((time.perf_counter() - t0) / args.ticks * 1e6)
        print(f"attacker {label:18s} {statistics.median(rounds):7.0f} us per tick "
              f"(rounds {min(rounds):.0f}..{max(rounds):.0f}, policy {args.policy})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
