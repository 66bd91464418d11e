"""How far the expert's eq. 1 model of the attacker goes against the suite of harder attackers.

For each scenario, episodes are run with the ``schedule`` policy (deterministic, no attacker model of its own)
and recorded; at every recorded step the expert's default prediction (eq. 1 with the configuration's numbers
against the nearest defender, ``AnalyticAttackerModel``) is rolled ``N_p`` steps ahead from the attacker's
true state, with the defenders' *true* later positions (a better forecast of the defenders than the expert
has), and compared with where the attacker really went.  Printed per scenario: the median and 90th percentile
of the position error after 1 step and after ``N_p`` steps [m], in units of ``r_cap``.  A constant-velocity
forecast (the attacker keeps its velocity) is printed beside it as the simplest alternative.

    .venv/bin/python bench/bench_attacker_models.py --episodes 100 --scenarios paper,avoid_all,gap
"""

from __future__ import annotations

import argparse

import numpy as np

from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import load_config
from formpursuit.sim.batched import run_batch
from formpursuit.world.attacker import AnalyticAttackerModel, nearest_defender

SUITE = "paper,avoid_all,gap,circle,feint,mpc,orbit,close"


def errors(scenario: str, episodes: int, seed: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                    np.ndarray]:
    cfg = load_config(scenario=scenario)
    res = run_batch(cfg, make_policy("schedule", cfg), n, seed, episodes, record=True, kernel="numpy")
    tr = res.trajectories
    assert tr is not None
    steps = cfg.expert.n_p
    model = AnalyticAttackerModel.from_config(cfg.attacker, cfg.world.dt)
    e1, ek, c1, ck = [], [], [], []
    for b in range(episodes):
        end = int(tr.end_step[b])
        if end <= steps:
            continue
        pa = tr.attacker_pos[b, : end + 1].astype(np.float64)
        va = tr.attacker_vel[b, : end + 1].astype(np.float64)
        dp = tr.defender_pos[b, : end + 1].astype(np.float64)
        dv = tr.defender_vel[b, : end + 1].astype(np.float64)
        starts = np.arange(0, end - steps)
        s = np.concatenate([pa[starts], va[starts]], axis=-1)
        for k in range(steps):
            t = starts + k
            near, _ = nearest_defender(s[:, :2], dp[t])
            sd = np.concatenate([dp[t, near], dv[t, near]], axis=-1)
            s = model.predict(s, sd)
            err = np.linalg.norm(s[:, :2] - pa[t + 1], axis=-1) / cfg.world.r_cap
            cv = np.linalg.norm(pa[starts] + va[starts] * (k + 1) * cfg.world.dt - pa[t + 1], axis=-1)
            cv /= cfg.world.r_cap
            if k == 0:
                e1.append(err)
                c1.append(cv)
            if k == steps - 1:
                ek.append(err)
                ck.append(cv)
    return tuple(np.concatenate(x) for x in (e1, ek, c1, ck))  # type: ignore[return-value]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", default=SUITE)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--defenders", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"position error of the prediction [r_cap], schedule policy, {args.episodes} episodes, "
          f"{args.defenders} defenders, seed {args.seed}; median / 90th percentile")
    print("| scenario | eq. 1 model, 1 step | eq. 1 model, N_p steps | constant velocity, 1 step | "
          "constant velocity, N_p steps |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name in args.scenarios.split(","):
        cols = errors(name, args.episodes, args.seed, args.defenders)
        cells = " | ".join(f"{np.median(c):.3f} / {np.quantile(c, 0.9):.3f}" for c in cols)
        print(f"| {name} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
