"""ROS 2 episodes with the shipped actor against the batched simulator on the same seeds (figures only).

    .venv/bin/python bench/ros_vs_batched.py --episodes 20 --policy actor [--launch-arg=--single-process]
    .venv/bin/python bench/ros_vs_batched.py --episodes 20 --roster config/rosters/lab.yaml \
        --timeout 240                                            # the simulated lab
    .venv/bin/python bench/ros_vs_batched.py --episodes 20 --scenario avoid_all   # a harder attacker

Runs ``formpursuit-launch --defenders 6 --policy P --seed S`` for S = 0..E-1 (each in its own network
namespace on loopback), reads each run's JSON outcome, runs the batched simulator on the same initial states
(``episode_rngs(S, 1)``), and prints both side by side with the capture count and mean capture time, the
largest command each robot sent (as the simulator received it) against the command limits, and, from each
run's summary, the contacts the simulator node reported and the smallest separations (docs/bodies.md).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import load_config
from formpursuit.sim.batched import Outcome, run_batch

NAMES = {Outcome.TIMEOUT: "timeout", Outcome.CAPTURE: "captured", Outcome.BREACH: "breached"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--policy", default="actor")
    ap.add_argument("--defenders", type=int, default=6)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--roster", default="",
                    help="the launcher's roster (its configuration serves both worlds)")
    ap.add_argument("--config", default=None, help="formpursuit YAML merged over the scenario (both worlds)")
    ap.add_argument("--scenario", default="paper", help="scenario of config/scenarios (both worlds), e.g. "
                    "one of the harder attackers")
    ap.add_argument("--params-file", action="append", default=[], help="node parameters (repeatable)")
    ap.add_argument("--launch-arg", action="append", default=[],
                    help="extra formpursuit-launch argument, e.g. --launch-arg=--single-process (repeatable)")
    args = ap.parse_args()
    if args.roster and args.config is None:
        from formpursuit.settings.roster import load_roster

        args.config = load_roster(args.roster).config
    cfg = load_config(args.config, scenario=args.scenario, overrides=[f"world.timeout_s={args.timeout}"])
    extra = [*(["--roster", args.roster] if args.roster else []),
             *(["--config", args.config] if args.config else []), "--scenario", args.scenario,
             *(a for f in args.params_file for a in ("--params-file", f))]
    peaks: list[dict[str, list[float]]] = []
    launch = str(Path(sys.executable).with_name("formpursuit-launch"))
    ros: list[tuple[str, float]] = []
    batched: list[tuple[str, float]] = []
    bodies: list[tuple[dict[str, object], dict[str, object]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for s in range(args.episodes):
            result = Path(tmp) / f"seed{s}.json"
            subprocess.run([launch, "--defenders", str(args.defenders), "--policy", args.policy, "--seed",
                            str(s), "--timeout", str(args.timeout), "--result-file", str(result),
                            *extra, *args.launch_arg],
                           capture_output=True, timeout=args.timeout + 90, check=False)
            d = json.loads(result.read_text()) if result.is_file() else {"state": "missing"}
            ros.append((d["state"], float(d.get("time_s") or np.nan)))
            bodies.append((d.get("contacts") or {}, d.get("separation") or {}))
            peaks.append(d.get("command_peaks", {}))
            r = run_batch(cfg, make_policy(args.policy, cfg), args.defenders, seed=s, episodes=1)
            batched.append((NAMES[Outcome(int(r.outcome[0]))], float(r.end_step[0] * cfg.world.dt)))
            contacts, sep = bodies[-1]
            touch = "/".join(str(contacts.get(k, "-")) for k in ("defender_defender", "wall", "attacker"))
            print(f"seed {s:2d}: ros {ros[-1][0]:9s} {ros[-1][1]:6.2f} s | batched {batched[-1][0]:9s} "
                  f"{batched[-1][1]:6.2f} s | contacts (defender/wall/attacker) {touch}, closest defenders "
                  f"{_figure(sep.get('defenders_min_centre_m'))} m", flush=True)
    for label, rows in (("ros", ros), ("batched", batched)):
        t = [x for st, x in rows if st == "captured"]
        mean = np.mean(t) if t else np.nan
        print(f"{label}: {len(t)}/{len(rows)} captured, mean capture time {mean:.2f} s")
    if any(peaks):
        robots = sorted({r for p in peaks for r in p})
        for r in robots:
            v = max(p[r][0] for p in peaks if r in p)
            w = max(p[r][1] for p in peaks if r in p)
            lim = next(p[r][2:] for p in peaks if r in p)
            verdict = "within" if v <= lim[0] and w <= lim[1] else "BEYOND"
            print(f"{r}: largest command |v| {v:.9g} m/s, |omega| {w:.9g} rad/s, {verdict} the limits "
                  f"({lim[0]:g}, {lim[1]:g})")
    if any(c for c, _ in bodies):
        total = {k: sum(int(c.get(k, 0) or 0) for c, _ in bodies) for k in ("defender_defender", "wall",
                                                                              "attacker")}
        with_any = sum(1 for c, _ in bodies if any(int(c.get(k, 0) or 0) for k in total))
        closest = [float(x) for _, sp in bodies if (x := sp.get("defenders_min_centre_m")) is not None]
        walls = [float(x) for _, sp in bodies if (x := sp.get("min_wall_gap_m")) is not None]
        print(f"contacts over {len(bodies)} runs: {total} ({with_any} runs with any); closest defenders "
              f"{min(closest) if closest else float('nan'):.4f} m, closest to a wall (gap) "
              f"{min(walls) if walls else float('nan'):.4f} m")
    both = [(a[1], b[1]) for a, b in zip(ros, batched, strict=True) if a[0] == b[0] == "captured"]
    if both:
        r_mean, b_mean = np.mean([a for a, _ in both]), np.mean([b for _, b in both])
        print(f"captured in both ({len(both)}): ros {r_mean:.2f} s, batched {b_mean:.2f} s "
              f"({100 * (r_mean / b_mean - 1):+.1f}%)")
    return 0


def _figure(x: object) -> str:
    return "n/a" if x is None else f"{float(x):.4f}"  # type: ignore[arg-type]


if __name__ == "__main__":
    raise SystemExit(main())
