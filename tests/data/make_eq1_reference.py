"""Writes ``eq1_reference.npz``: seeded batches of the batched simulator with the paper's attacker (eq. 1).

The committed file was written by the simulator *before* attacker strategies became pluggable (eq. 1 was
then wired into ``sim.batched`` directly), so ``tests/test_strategies.py`` holds today's default strategy to
the old outcomes and states episode for episode.  Run from the repository's root:

    .venv/bin/python tests/data/make_eq1_reference.py

Only rerun it on purpose (a deliberate change of the simulator's numbers), and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from formpursuit.policies.registry import make_policy, shipped_actor_path
from formpursuit.settings.config import load_config
from formpursuit.sim.batched import State, run_batch

CASES = (("paper", "schedule", 6), ("arena", "actor", 4), ("cautious", "direct", 5), ("evasive", "actor", 6))
"""(scenario, policy, team size) of each recorded batch."""
SLOTS_ONLY = ("defence.last_line_s=0",)
"""The file predates the last line (``formpursuit.world.intercept``): the defence then tracked slots only."""
EPISODES, SEED, OFFSET = 60, 11, 7
ACTOR = shipped_actor_path().with_name("actor_expert.npz")
"""The ``actor`` of the recorded batches: the one shipped when the file was written, which the paper's loop
taught with the PSO expert (the shipped ``actor.npz`` has since been replaced)."""


def record(kernel: str) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for scenario, policy, n in CASES:
        cfg = load_config(scenario=scenario, overrides=SLOTS_ONLY)
        last: list[State] = []

        def keep_final(_prev: State, new: State, _info: object, last: list[State] = last) -> None:
            if not new.active.any():
                last.append(new)

        kw = {"weights": str(ACTOR)} if policy == "actor" else {}
        res = run_batch(cfg, make_policy(policy, cfg, **kw), n, SEED, EPISODES, offset=OFFSET, kernel=kernel,
                        on_step=keep_final)
        key = f"{scenario}_{policy}_{n}"
        out[f"{key}_outcome"] = res.outcome
        out[f"{key}_end_step"] = res.end_step
        final = last[-1]  # the float64 state every episode was frozen in
        for name in ("attacker_pos", "attacker_vel", "defender_pos", "defender_vel", "theta"):
            out[f"{key}_{name}"] = getattr(final, name)
    return out


def main() -> None:
    data = record("numpy")
    path = Path(__file__).with_name("eq1_reference.npz")
    np.savez_compressed(path, **data)
    print(f"wrote {path.name}: {len(data)} arrays")


if __name__ == "__main__":
    main()
