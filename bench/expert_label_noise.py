"""How noisy are the PSO expert's labels? Figures only: the floor of the actor's imitation loss.

    .venv/bin/python bench/expert_label_noise.py [--episodes 16] [--seed 5]

Runs the expert on ``--episodes`` paper episodes, samples states it visited (20 steps per episode, every
defender), and solves each problem twice with independent generators, seeded by the actor the paper's loop
taught (``shipped/actor_expert.npz``) as in training and unseeded.  For two independent labels ``y1, y2``
of one problem, the loss of the best deterministic imitator is at least
``E|y - E[y]|^2_W = E|y1 - y2|^2_W / 2`` (``W = diag(1 / a_max^2)``, the actor loss's weights), whatever
the network.
"""

from __future__ import annotations

import argparse

import numpy as np

from formpursuit.policies.actor import NumpyActor
from formpursuit.policies.expert import ExpertPolicy
from formpursuit.policies.registry import shipped_actor_path
from formpursuit.settings.config import load_config
from formpursuit.sim.batched import run_batch


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args()
    cfg = load_config()
    n = cfg.train.defenders
    run = run_batch(cfg, ExpertPolicy(cfg), n, seed=args.seed, episodes=args.episodes, record=True)
    tr = run.trajectories
    assert tr is not None
    rng = np.random.default_rng(0)
    thetas, attackers = [], []
    for b in range(tr.theta.shape[0]):
        end = int(tr.end_step[b])
        for k in rng.choice(end, size=min(end, 20), replace=False):
            s_a = np.concatenate([tr.attacker_pos[b, k], tr.attacker_vel[b, k]])
            for i in range(n):
                thetas.append(tr.theta[b, k, i])
                attackers.append(s_a)
    theta = np.array(thetas, dtype=np.float64)
    s_a = np.array(attackers, dtype=np.float64)
    w = 1.0 / np.asarray(cfg.rates.a_max, dtype=np.float64) ** 2
    guess = NumpyActor.load(shipped_actor_path().with_name("actor_expert.npz"))(theta, s_a, n)
    expert = ExpertPolicy(cfg)
    for label, g in (("seeded by the paper-loop actor", guess), ("unseeded", None)):
        y1, _ = expert.solve(theta, s_a, n, np.random.default_rng(1), guess=g)
        y2, _ = expert.solve(theta, s_a, n, np.random.default_rng(2), guess=g)
        floor = ((y1[:, 0] - y2[:, 0]) ** 2 * w).sum(-1) / 2
        actor = ((y1[:, 0] - guess) ** 2 * w).sum(-1)
        print(f"{len(theta)} problems, {label}: loss floor E|y1 - y2|^2_W / 2 = {floor.mean():.3f} "
              f"(median {np.median(floor):.3f}); paper-loop actor against y1: {actor.mean():.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
