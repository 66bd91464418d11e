"""Choose the knobs of the ``encircle`` policy by a small evolution strategy over the suite of attackers.

Each candidate (an :class:`formpursuit.policies.baselines.EncircleParams`) runs ``--episodes`` episodes of
every scenario of the suite with 6 defenders, and of ``paper`` with 4 and 10, on the seed ``--seed`` (not the
seed 0 of the README's tables, so the tables are measured on episodes the tuning never saw).  Its score is
the mean over those rows of ``success - 3 max(0, breach - 0.02)``; against ``orbit``, an attacker that never
commits, a timeout is the honest outcome and the row scores ``0.5 + 0.5 success - 10 breach``.  Each
generation draws 7 candidates around the mean (in the unit box of the ranges below) beside the mean itself;
the best three make the next mean; the spread shrinks by 0.9 a generation.  Every generation's best three
are appended to ``--log`` as JSON lines.

    .venv/bin/python scripts/tune_encircle.py --generations 14 --episodes 96 --log out/tune_encircle.jsonl

The defaults of ``EncircleParams`` are the best candidate of such a run (docs/attackers.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import warnings
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

SUITE = ("paper", "avoid_all", "gap", "circle", "feint", "mpc", "orbit", "close")
EXTRA = (("paper", 4), ("paper", 10))
NEVER_COMMITS = ("orbit",)
SPACE: dict[str, tuple[float, float]] = {
    "zeta_line": (0.5, 3.0), "zeta_final": (0.3, 1.5), "wrap_far": (2.0, 14.0), "wrap_near": (0.5, 6.0),
    "lead": (0.0, 1.5), "enclose": (1.0, 4.0), "gain": (1.0, 6.0), "ring_zeta": (1.5, 3.0),
    "stall_far": (0.0, 14.0), "stall_speed": (0.1, 2.5), "standoff": (0.0, 4.0), "centre": (0.0, 1.0),
    "centre_max": (2.0, 8.0), "leash": (3.0, 30.0), "beta_open": (0.0, 0.9),
}


def params_of(z: np.ndarray) -> dict[str, float]:
    """The knobs of a point of the unit box."""
    out = {k: lo + float(np.clip(z[i], 0.0, 1.0)) * (hi - lo)
           for i, (k, (lo, hi)) in enumerate(SPACE.items())}
    out["wrap_near"] = min(out["wrap_near"], out["wrap_far"] - 0.3)
    return out


def unit_of(params: dict[str, float]) -> np.ndarray:
    return np.array([(params[k] - lo) / (hi - lo) for k, (lo, hi) in SPACE.items()])


def score(params: dict[str, float], episodes: int, seed: int,
          overrides: tuple[str, ...] = ()) -> tuple[float, dict[str, list[float]]]:
    """The candidate's score and its rows ``label -> [success, breach]``."""
    from formpursuit.evaluation.evaluate import evaluate
    from formpursuit.policies.baselines import EncircleParams
    from formpursuit.settings.config import load_config

    warnings.filterwarnings("ignore")  # the similarity warning of the hand-designed policies
    kw = {"params": EncircleParams(**params)}
    rows: dict[str, list[float]] = {}
    parts = []
    for scenario, n in [(s, 6) for s in SUITE] + list(EXTRA):
        cfg = load_config(None, scenario=scenario, overrides=overrides)
        r = evaluate(cfg, "encircle", n, episodes, seed, progress=False, scenario=scenario, policy_kwargs=kw)
        success, breach = float(np.mean(r.outcome == 1)), float(np.mean(r.outcome == 2))
        rows[f"{scenario}_n{n}"] = [success, breach]
        if scenario in NEVER_COMMITS:
            parts.append(0.5 + 0.5 * success - 10.0 * breach)
        else:
            parts.append(success - 3.0 * max(0.0, breach - 0.02))
    return float(np.mean(parts)), rows


def main(argv: list[str] | None = None) -> int:
    from formpursuit.policies.baselines import EncircleParams

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--generations", type=int, default=14)
    ap.add_argument("--episodes", type=int, default=96, help="episodes per row and candidate")
    ap.add_argument("--seed", type=int, default=4242, help="episode seed of every candidate")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--start", default="", help="JSON of knobs to start from (default: EncircleParams())")
    ap.add_argument("--log", type=Path, default=Path("out/tune_encircle.jsonl"))
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="configuration override of every row (repeatable); today's knobs were tuned with "
                         "defence.last_line_s=0, before the last line existed")
    args = ap.parse_args(argv)
    start = dataclasses.asdict(EncircleParams()) | (json.loads(args.start) if args.start else {})
    mean, sigma = unit_of(start), np.full(len(SPACE), 0.2)
    rng = np.random.default_rng(1)
    args.log.parent.mkdir(parents=True, exist_ok=True)
    best: tuple[float, dict[str, float], dict[str, Any]] | None = None
    with ProcessPoolExecutor(args.workers) as pool, args.log.open("a") as log:
        for gen in range(args.generations):
            zs = [mean] + [np.clip(mean + sigma * rng.standard_normal(len(SPACE)), 0, 1) for _ in range(7)]
            cands = [params_of(z) for z in zs]
            results = list(pool.map(partial(score, episodes=args.episodes, seed=args.seed,
                                           overrides=tuple(args.overrides)), cands))
            order = np.argsort([-r[0] for r in results])
            for i in order[:3]:
                log.write(json.dumps({"generation": gen, "score": results[i][0], "params": cands[i],
                                      "rows": results[i][1]}) + "\n")
            log.flush()
            if best is None or results[order[0]][0] > best[0]:
                best = (results[order[0]][0], cands[order[0]], results[order[0]][1])
            print(f"generation {gen}: best {results[order[0]][0]:.3f}, best so far {best[0]:.3f}", flush=True)
            mean = (np.array([0.5, 0.3, 0.2])[:, None] * np.array([zs[i] for i in order[:3]])).sum(axis=0)
            sigma = 0.9 * sigma
    assert best is not None
    rounded = {k: round(v, 3) for k, v in best[1].items()}
    print(json.dumps({"score": best[0], "params": rounded, "rows": best[2]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
