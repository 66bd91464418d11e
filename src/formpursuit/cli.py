"""The ``formpursuit`` command: ``evaluate``, ``table``, ``plot``, ``contacts``, ``demo``, ``train``,
``select`` and ``figures``.

Every subcommand takes ``--config FILE`` (merged over the scenario), repeated ``--set section.key=value``
and ``--scenario NAME`` (default ``paper``), applied in that order over ``config/paper.yaml``.  A bad
configuration or argument prints one line naming the problem (no traceback) and exits with status 2.

    formpursuit evaluate --policy schedule --defenders 6 --episodes 1000 --seed 0 --json out/eval.json
    formpursuit table --policies direct,schedule --scenarios all --episodes 500 --out out/table.md
    formpursuit plot --trajectories out/traj.npz --episode 0 --out out/
    formpursuit contacts out/traj.npz
    formpursuit demo
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from formpursuit import __version__
from formpursuit.attackers.registry import make_strategy, strategy_specs
from formpursuit.evaluation.evaluate import EvalResult, evaluate
from formpursuit.evaluation.results_file import ResultsFileError
from formpursuit.policies.registry import PolicyError, best_policy, make_policy, policy_specs
from formpursuit.progress import ProgressCallback, episode_bar
from formpursuit.settings.config import Config, ConfigError, load_config, scenario_names
from formpursuit.settings.units import SimilarityWarning
from formpursuit.world.compiled import KernelUnavailable
from formpursuit.world.spawn import SpawnError
from formpursuit.world.strategy import StrategyError

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """Bad arguments or configuration: reported on one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of printing the usage block and exiting, so errors stay one line."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def _names(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


# --- shared helpers ------------------------------------------------------------------------------------


def _load(args: argparse.Namespace, scenario: str | None = None) -> Config:
    cfg = load_config(args.config, scenario or args.scenario, args.overrides, strategy=_attacker_spec(args))
    make_strategy(cfg)  # StrategyError: one line naming the problem
    return cfg


def _attacker_spec(args: argparse.Namespace) -> str | None:
    """``--attacker``, with a ``file.py:Class`` made absolute (worker processes and nodes get the same)."""
    spec: str | None = getattr(args, "attacker", None)
    if spec is None:
        return None
    where, sep, cls = spec.rpartition(":")
    if sep and where.endswith(".py"):
        return f"{Path(where).expanduser().resolve()}:{cls}"
    return spec


LEARNED = ("actor", "expert+actor")


def _policy_kwargs(args: argparse.Namespace, name: str) -> dict[str, Any]:
    """``--weights`` goes to the learned policies only (the baselines and the expert take none)."""
    weights = getattr(args, "weights", None)
    return {"weights": weights} if weights and name in LEARNED else {}


def _check_policy(name: str, cfg: Config, args: argparse.Namespace | None = None) -> None:
    # PolicyError names the available policies
    make_policy(name, cfg, **(_policy_kwargs(args, name) if args is not None else {}))


def _check_writable(option: str, path: str | None) -> None:
    if path is None:
        return
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: folder {parent} does not exist")


def _npz_path(path: str) -> str:
    return path if path.endswith(".npz") else path + ".npz"  # np.savez adds the suffix itself


def _provenance(args: argparse.Namespace, result: EvalResult) -> dict[str, Any]:
    """A result's JSON plus how its configuration was given (the resolved one is under ``config``)."""
    return {**result.to_json(), "config_file": args.config, "overrides": list(args.overrides)}


def _write_json(path: str, data: Any) -> None:
    with open(path, "w") as fh:
        json.dump(data, fh, indent=2)
        fh.write("\n")


def _fmt_time(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def _fmt_rate(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


TABLE_COLUMNS = ("policy", "scenario", "success", "95% CI (Wilson)", "mean capture time [s]", "median [s]",
                 "breach", "timeout", "stoppable", "success / stoppable", "min separation [m]",
                 "contacts (defender / wall / attacker)")
TABLE_ALIGN = ("l", "l", "r", "c", "r", "r", "r", "r", "r", "r", "r", "c")


def _fmt_contacts(r: EvalResult) -> str:
    """Episodes with a defender, a wall and an attacker contact (``-``: no walls)."""
    counts = r.contact_counts()
    if counts is None:
        return "n/a"
    dd, wall, att = counts
    return f"{dd} / {'-' if wall is None else wall} / {att}"


def result_row(r: EvalResult) -> list[str]:
    """One evaluation as the cells of :data:`TABLE_COLUMNS`, formatted as the tables print them."""
    lo, hi = r.success_ci95
    return [r.policy, r.scenario or "custom", f"{r.success_rate:.3f}", f"[{lo:.3f}, {hi:.3f}]",
            _fmt_time(r.mean_capture_time_s), _fmt_time(r.median_capture_time_s), f"{r.breach_rate:.3f}",
            f"{r.timeout_rate:.3f}", _fmt_rate(r.stoppable_rate), _fmt_rate(r.success_per_stoppable),
            _fmt_rate(r.min_separation_m), _fmt_contacts(r)]


def _caption(results: Sequence[EvalResult]) -> str:
    first = results[0]
    timeouts = sorted({r.timeout_s for r in results})
    episodes = sorted({r.episodes for r in results})
    return (f"{first.defenders} defenders, {', '.join(map(str, episodes))} episodes per row, "
            f"seed {first.seed}, "
            f"timeout {', '.join(f'{t:g}' for t in timeouts)} s (world.timeout_s; not given by the paper). "
            "Mean and median capture times are over the successful episodes; contacts count episodes "
            "(docs/bodies.md, Metrics).")


def results_table(results: Sequence[EvalResult]) -> str:
    """Markdown table, one row per (policy, scenario) evaluation, with a caption of the shared settings."""
    rule = {"l": "---", "r": "---:", "c": ":---:"}
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "| " + " | ".join(rule[a] for a in TABLE_ALIGN) + " |"]
    lines += ["| " + " | ".join(result_row(r)) + " |" for r in results]
    if results:
        lines += ["", _caption(results)]
    return "\n".join(lines)


def _write_results(args: argparse.Namespace, results: Sequence[EvalResult], title: str) -> None:
    """``--results FILE``: the rows as one entry of the results file (docs/results.json), under
    ``--results-key``, keeping its other entries."""
    from formpursuit.evaluation.results_file import command_line, measured_here, table_entry, write_entry

    entry = table_entry(title, command_line("formpursuit", args.argv), TABLE_COLUMNS,
                        [result_row(r) for r in results], TABLE_ALIGN, measured=measured_here(),
                        setup=_caption(results))
    write_entry(args.results, args.results_key, entry)
    print(f"wrote {args.results_key!r} into {args.results}")


# --- subcommands ---------------------------------------------------------------------------------------


def cmd_evaluate(args: argparse.Namespace) -> int:
    cfg = _load(args)
    _check_policy(args.policy, cfg, args)
    _check_writable("--json", args.json)
    _check_writable("--trajectories", args.trajectories)
    _check_writable("--results", args.results)
    result = evaluate(
        cfg,
        args.policy,
        args.defenders,
        args.episodes,
        args.seed,
        batch_size=args.batch_size,
        record=args.trajectories is not None,
        progress=not args.no_progress,
        scenario=args.scenario,
        workers=args.workers,
        policy_kwargs=_policy_kwargs(args, args.policy),
        kernel=args.kernel,
    )
    for line in result.summary_lines():
        print(line)
    if args.json is not None:
        _write_json(args.json, _provenance(args, result))
        print(f"wrote {args.json}")
    if args.results is not None:
        _write_results(args, [result], f"{args.policy} on {args.scenario}")
    if args.trajectories is not None and result.trajectories is not None:
        path = _npz_path(args.trajectories)
        result.trajectories.config_json = json.dumps(cfg.to_dict())
        result.trajectories.save(path)
        print(f"wrote {path}")
    return EXIT_OK


def _table_scenarios(args: argparse.Namespace) -> list[str]:
    names: list[str] = args.scenarios or [args.scenario]
    if names == ["all"]:  # the paper's setting first: the demo plots the first scenario
        known = scenario_names()
        return sorted(known, key=lambda s: (s != "paper", s))
    return names


def cmd_table(args: argparse.Namespace) -> int:
    scenarios = _table_scenarios(args)
    policies: list[str] = args.policies
    cfgs = {s: _load(args, s) for s in scenarios}  # every configuration is checked before any work
    seen: dict[str, str] = {}
    for name, cfg in cfgs.items():  # a --config file or --set merged after the scenarios can erase them
        key = json.dumps(cfg.to_dict(), sort_keys=True)
        if key in seen:
            print(f"warning: scenarios {seen[key]} and {name} give the same configuration here (--config / "
                  "--set override every key they differ in): their rows will be the same", file=sys.stderr)
        seen.setdefault(key, name)
    for p in policies:
        _check_policy(p, cfgs[scenarios[0]], args)
    _check_writable("--out", args.out)
    _check_writable("--json", args.json)
    _check_writable("--results", args.results)
    results = _run_table(args, policies, scenarios, cfgs)
    if args.sanity:
        results += [_free_run_row(cfgs[s], s, args) for s in scenarios]
    table = results_table(results)
    print(table)
    if args.out is not None:
        Path(args.out).write_text(table + "\n")
        print(f"wrote {args.out}")
    if args.json is not None:
        _write_json(args.json, [_provenance(args, r) for r in results])
        print(f"wrote {args.json}")
    if args.results is not None:
        _write_results(args, results, f"{', '.join(policies)} over {', '.join(scenarios)}")
    return EXIT_OK


def _free_run_row(cfg: Config, scenario: str, args: argparse.Namespace) -> EvalResult:
    """The sanity row of a scenario: its attacker with no defender (docs/attackers.md), as a result row."""
    import time

    from formpursuit.evaluation.attackers import free_run

    start = time.perf_counter()
    outcome, end = free_run(cfg, args.seed, args.episodes)
    return EvalResult(policy="no defenders", defenders=0, episodes=args.episodes, seed=args.seed,
                      scenario=scenario, config=cfg, outcome=outcome, end_step=end, batch_size=args.episodes,
                      workers=1, wall_time_s=time.perf_counter() - start)


def _run_table(
    args: argparse.Namespace, policies: list[str], scenarios: list[str], cfgs: dict[str, Config]
) -> list[EvalResult]:
    total = len(policies) * len(scenarios) * args.episodes
    results = []
    with episode_bar(total, "table", not args.no_progress) as bar:

        def advance(k: int) -> None:
            bar.update(k)

        progress: bool | ProgressCallback = advance if not bar.disable else False
        for p in policies:
            for s in scenarios:
                bar.set_description(f"{p} / {s}")
                results.append(
                    evaluate(
                        cfgs[s],
                        p,
                        args.defenders,
                        args.episodes,
                        args.seed,
                        batch_size=args.batch_size,
                        progress=progress,
                        scenario=s,
                        workers=args.workers,
                        policy_kwargs=_policy_kwargs(args, p),
                        kernel=args.kernel,
                    )
                )
    return results


def cmd_plot(args: argparse.Namespace) -> int:
    from formpursuit.evaluation.plots import plot_episode
    from formpursuit.sim.batched import Trajectories

    cfg = _load(args)
    path = Path(args.trajectories)
    if not path.is_file():
        raise UsageError(f"--trajectories {path}: no such file")
    try:
        traj = Trajectories.load(str(path))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"--trajectories {path}: not a trajectories file ({_one_line(exc)})") from None
    batch = traj.outcome.shape[0]
    if not 0 <= args.episode < batch:
        raise UsageError(f"--episode {args.episode}: out of range, the file holds episodes 0..{batch - 1}")
    stored = traj.config()
    explicit = bool(args.config or args.overrides or args.scenario != "paper")
    if stored is not None and not explicit:
        cfg = stored  # the field, disk and radii the episodes ran with
        print(f"using the configuration stored in {path}")
    elif stored is not None and stored.to_dict() != cfg.to_dict():
        print(f"note: plotting with the configuration given here, not the one stored in {path}")
    for written in plot_episode(traj, args.episode, cfg, args.out):
        print(f"wrote {written}")
    return EXIT_OK


def _percent(k: int, total: int) -> str:
    return f"{k}/{total} ({100.0 * k / total:.1f}%)"


def cmd_contacts(args: argparse.Namespace) -> int:
    """Audit a trajectories file: separations and contacts per episode (docs/bodies.md, "Metrics")."""
    import numpy as np

    from formpursuit.sim.batched import Trajectories
    from formpursuit.sim.contacts import ContactTally, audit_positions

    path = Path(args.trajectories)
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    for option, value in (("--radius", args.radius), ("--attacker-radius", args.attacker_radius)):
        if value is not None and not (value >= 0 and np.isfinite(value)):
            raise UsageError(f"{option} {value}: must be a finite radius >= 0 [m]")
    _check_writable("--json", args.json)
    try:
        traj = Trajectories.load(str(path))
        stored = traj.config()
    except (OSError, ValueError, KeyError, TypeError, ConfigError) as exc:
        raise UsageError(f"{path}: not a trajectories file ({_one_line(exc)})") from None
    r_d = traj.defender_radius if args.radius is None else args.radius
    r_a = traj.attacker_radius if args.attacker_radius is None else args.attacker_radius
    half = None
    if stored is not None and stored.world.walls:
        half = (stored.world.field_x / 2, stored.world.field_y / 2)
    episodes = int(traj.outcome.shape[0])
    if episodes == 0:
        raise UsageError(f"{path}: holds no episode")
    tally = audit_positions(traj.defender_pos, traj.attacker_pos, traj.outcome, traj.end_step,
                            ContactTally.empty(episodes, r_d, r_a, half))
    summary = tally.summary(traj.dt)
    n = int(traj.defender_pos.shape[2])
    src_d = "given" if args.radius is not None else "the file's"
    src_a = "given" if args.attacker_radius is not None else "the file's"
    print(f"{path}: {episodes} episodes, {n} defenders; defender radius {r_d:g} m ({src_d}), attacker radius "
          f"{r_a:g} m ({src_a})")
    sep = tally.min_separation[np.isfinite(tally.min_separation)]
    if sep.size:
        print(f"min defender separation: {sep.min():.4f} m (gap {sep.min() - 2 * r_d:.4f} m); per episode "
              f"median {np.median(sep):.4f} m, max {sep.max():.4f} m")
    else:
        print("min defender separation: n/a (one defender)")
    print(f"episodes with a defender contact: {_percent(int(tally.defender_contact.sum()), episodes)}")
    print(f"episodes with overlapping spawns (a contact at step 0): "
          f"{_percent(int(tally.spawn_contact.sum()), episodes)}")
    if half is None:
        why = "no walls" if stored is not None else "the file holds no configuration"
        print(f"episodes with a wall contact: n/a ({why})")
    else:
        print(f"episodes with a wall contact: {_percent(int(tally.wall_contact.sum()), episodes)}")
    print(f"episodes with an attacker contact before capture: "
          f"{_percent(int(tally.attacker_contact.sum()), episodes)}")
    first = tally.first_contact_step[tally.first_contact_step >= 0] * traj.dt
    if first.size:
        print(f"first contact: earliest {first.min():.2f} s, median {np.median(first):.2f} s "
              f"(over the {first.size} episodes with one)")
    else:
        print("first contact: none")
    if args.per_episode:
        flags = (("defender", tally.defender_contact), ("wall", tally.wall_contact),
                 ("attacker", tally.attacker_contact))
        for k in range(episodes):
            kinds = [name for name, flag in flags if flag[k]]
            step = int(tally.first_contact_step[k])
            sep_k = tally.min_separation[k]
            print(f"episode {k}: min separation {'n/a' if not np.isfinite(sep_k) else f'{sep_k:.4f} m'}, "
                  f"contacts {', '.join(kinds) or 'none'}"
                  + ("" if step < 0 else f", first at {step * traj.dt:.2f} s"))
    if args.json is not None:
        _write_json(args.json, {"trajectories": str(path), "episodes": episodes, "defenders": n,
                                "dt": traj.dt, **summary})
        print(f"wrote {args.json}")
    if args.fail_on_contact and bool(tally.any_contact.any()):
        return EXIT_FAILURE
    return EXIT_OK


def cmd_demo(args: argparse.Namespace) -> int:
    from formpursuit.evaluation.plots import plot_episode

    policy = args.policy or best_policy()
    scenarios = _table_scenarios(args)
    compare = [c for c in args.compare if c != policy]
    cfgs = {s: _load(args, s) for s in scenarios}
    for p in [policy, *compare]:
        _check_policy(p, cfgs[scenarios[0]], args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"demo: {policy} ({'chosen' if args.policy else 'best available'}) "
        f"against {', '.join(compare) or 'nothing'}, {args.defenders} defenders, "
        f"{args.episodes} episodes per row, scenarios {', '.join(scenarios)}",
        flush=True,
    )
    results = _run_table(args, [policy, *compare], scenarios, cfgs)
    table = results_table(results)
    (out / "results.md").write_text(table + "\n")
    _write_json(str(out / "results.json"), [_provenance(args, r) for r in results])

    # One recorded episode of the chosen policy (episode `--episode` of the same seed) for the figures.
    shown = evaluate(
        cfgs[scenarios[0]],
        policy,
        args.defenders,
        args.episode + 1,
        args.seed,
        kernel=args.kernel,
        record=True,
        progress=False,
        scenario=scenarios[0],
        policy_kwargs=_policy_kwargs(args, policy),
    )
    assert shown.trajectories is not None
    traj_path = str(out / "demo_trajectories.npz")
    shown.trajectories.config_json = json.dumps(cfgs[scenarios[0]].to_dict())
    shown.trajectories.save(traj_path)
    figures = plot_episode(shown.trajectories, args.episode, cfgs[scenarios[0]], out, prefix=f"{policy}_")
    print()
    print(table)
    print()
    for p in [out / "results.md", out / "results.json", Path(traj_path), *figures]:
        print(f"wrote {p}")
    return EXIT_OK


def cmd_train(args: argparse.Namespace) -> int:
    """Imitation learning (Sec. III-C): writes losses, checkpoints and the numpy actor to ``--out``."""
    try:
        from formpursuit.learn.losses import plot_losses
        from formpursuit.learn.trainer import Trainer
    except ImportError as exc:  # torch is an optional extra
        raise UsageError(f"training needs torch (pip install -e '.[train]'): {exc}") from None
    cfg = _load(args)
    out = Path(args.out)
    trainer = Trainer(cfg, out, seed=args.seed)
    try:
        progress = trainer.run(progress_bar=not args.no_progress)
    except ValueError as exc:  # a checkpoint of another configuration in --out
        raise UsageError(str(exc)) from None
    figure = plot_losses(out / "losses.csv", out / "losses.png")
    summary = json.loads((out / "summary.json").read_text())
    print(
        f"trained {progress.step} steps ({progress.episodes} episodes, {progress.captures} captured) "
        f"in {progress.wall_s:.0f} s"
    )
    errs = ", ".join(f"{k} {100 * v:.2f}%" for k, v in summary["model_rel_error"].items())
    print(f"model numbers {summary['model_params']} (error {errs})")
    for name in ("actor.npz", "model.npz", "losses.csv", "checkpoint.pt"):
        print(f"wrote {out / name}")
    print(f"wrote {figure}")
    if progress.step < cfg.train.steps:
        print(f"interrupted at step {progress.step}: run the same command again to resume", file=sys.stderr)
        return 130
    return EXIT_OK


def cmd_select(args: argparse.Namespace) -> int:
    """Re-validate a run's best snapshots on more validation episodes; the best becomes its ``actor.npz``."""
    try:
        from formpursuit.learn.validate import reselect
    except ImportError as exc:
        raise UsageError(f"select needs torch (pip install -e '.[train]'): {exc}") from None
    run = Path(args.run)
    try:
        cands = reselect(run, args.episodes, args.top, progress_bar=not args.no_progress)
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    for c in cands:
        parts = " ".join(f"{s:.4f}" for s, _ in c.parts)
        print(f"step {c.step:6d}: training score {c.train_score:.4f} -> {c.score[0]:.4f} "
              f"({c.score[1]:.2f} s; parts {parts})")
    best = cands[0]
    print(f"kept step {best.step}: wrote {run / 'actor.npz'} and {run / 'selection.csv'}")
    return EXIT_OK


def _key_names(args: argparse.Namespace) -> list[str]:
    names = [n.strip() for n in (args.names or "").split(",") if n.strip()]
    if getattr(args, "defenders", None):
        names += [f"{args.robot_prefix}{i}" for i in range(args.defenders)] + [args.attacker_robot, "sim",
                                                                                "ref", "cmdr"]
    if not names:
        raise UsageError("give --names a,b,... and/or --defenders N")
    return list(dict.fromkeys(names))


def cmd_keys(args: argparse.Namespace) -> int:
    """``keys init|add|show``: the key files of authenticated team messages (docs/security.md)."""
    from formpursuit.security.keys import KeyFileError, add_keys, fingerprint, init_keys, load_keyring

    try:
        if args.keys_command == "init":
            paths = init_keys(args.dir, _key_names(args))
        elif args.keys_command == "add":
            paths = add_keys(args.dir, _key_names(args))
        else:
            ring = load_keyring(args.dir)
            for name in ring:
                print(f"{name}  {fingerprint(ring.get(name) or b'')}")
            return EXIT_OK
    except KeyFileError as exc:
        raise UsageError(str(exc)) from None
    for path in paths:
        print(f"wrote {path} (mode 0600)")
    print("copy each robot's own key and the keys it verifies to that robot only (docs/security.md)")
    return EXIT_OK


def cmd_figures(args: argparse.Namespace) -> int:
    """The paper's figures from a trained policy: Fig. 4 (losses), 5 (expert vs actor), 6 (shapes), 7 (n)."""
    from formpursuit.evaluation.plots import plot_episode

    cfg = _load(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    kwargs = _policy_kwargs(args, "actor")
    _check_policy("actor", cfg, args)
    if args.train_dir:
        from formpursuit.learn.losses import plot_losses

        written.append(plot_losses(Path(args.train_dir) / "losses.csv", out / "fig4_losses.png"))
    lines = []
    for policy, n, tag in (("expert", 6, "fig5a_expert"), ("actor", 6, "fig5b_fig6_actor"),
                           ("actor", 5, "fig7_actor_n5"), ("actor", 8, "fig7_actor_n8")):
        res = evaluate(cfg, policy, n, args.episode + 1, args.seed, record=True, progress=False,
                       scenario=args.scenario, policy_kwargs=kwargs if policy == "actor" else None)
        assert res.trajectories is not None
        written += plot_episode(res.trajectories, args.episode, cfg, out, prefix=f"{tag}_")
        lines.append(f"{tag}: episode {args.episode} of seed {args.seed}: "
                     f"{['timeout', 'capture', 'breach'][int(res.trajectories.outcome[args.episode])]} "
                     f"at {res.trajectories.end_step[args.episode] * cfg.world.dt:.1f} s")
    for line in lines:
        print(line)
    for path in written:
        print(f"wrote {path}")
    return EXIT_OK


# --- parser --------------------------------------------------------------------------------------------


def _results_options(p: argparse.ArgumentParser, default_key: str) -> None:
    p.add_argument("--results", metavar="FILE.json",
                   help="write the rows into this results file (docs/results.json), keeping the others")
    p.add_argument("--results-key", default=default_key, metavar="KEY",
                   help=f"the entry to write or replace (default {default_key!r})")


def build_parser() -> argparse.ArgumentParser:
    common = _Parser(add_help=False)
    cfg_group = common.add_argument_group("configuration")
    cfg_group.add_argument("--config", metavar="FILE", help="YAML merged over the scenario (full or partial)")
    cfg_group.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one key (repeatable), e.g. --set world.timeout_s=60",
    )
    cfg_group.add_argument(
        "--scenario",
        default="paper",
        metavar="NAME",
        help=f"scenario file of config/scenarios (default paper; known: {', '.join(scenario_names())})",
    )
    cfg_group.add_argument(
        "--attacker",
        default=None,
        metavar="NAME|module:Class|file.py:Class",
        help="the attacker's strategy, replacing the scenario's (attacker.strategy; its parameters by --set "
             f"attacker.params.NAME=VALUE; registered: {', '.join(s.name for s in strategy_specs())}; "
             "docs/attackers.md)",
    )

    run = _Parser(add_help=False)
    run.add_argument(
        "--defenders", "-n", type=_positive_int, default=6, metavar="N", help="team size (default 6)"
    )
    run.add_argument(
        "--seed", type=_int, default=0, metavar="S", help="base seed of the episodes (default 0)"
    )
    run.add_argument(
        "--batch-size",
        type=_positive_int,
        default=None,
        metavar="K",
        help="episodes simulated together (default 500)",
    )
    run.add_argument(
        "--workers",
        type=_positive_int,
        default=1,
        metavar="W",
        help="processes running the chunks (default 1; same results for any value)",
    )
    run.add_argument(
        "--kernel",
        choices=("auto", "numpy", "compiled"),
        default="auto",
        help="the simulator's kernel and the expert's cost kernel: numpy arrays, or one compiled loop (needs "
        "numba, the 'fast' extra); auto (default) takes the compiled one where numba is installed. The "
        "simulator gives the same results either way; the expert's costs agree to rounding",
    )
    run.add_argument(
        "--no-progress", action="store_true", help="no progress bar (it is off anyway off a TTY)"
    )
    run.add_argument(
        "--weights",
        metavar="FILE.npz",
        default=None,
        help="trained actor for 'actor' / 'expert+actor' (default: the shipped one)",
    )

    # Names only: checking availability would import optional modules (the expert) on every call.
    policies_help = "registered: " + ", ".join(
        s.name + ("" if s.factory is not None else " (planned)") for s in policy_specs()
    )
    parser = _Parser(
        prog="formpursuit",
        description="Defenders in an arc formation against a faster attacker: Monte-Carlo evaluation, "
        "tables and figures. Every command takes --config, --set and --scenario.",
    )
    parser.add_argument("--version", action="version", version=f"formpursuit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("evaluate", parents=[common, run], help="Monte-Carlo evaluation of one policy")
    p.add_argument("--policy", required=True, metavar="NAME", help=policies_help)
    p.add_argument("--episodes", type=_positive_int, default=1000, metavar="E", help="default 1000")
    p.add_argument("--json", metavar="FILE", help="write the metrics and the resolved configuration")
    p.add_argument("--trajectories", metavar="FILE.npz", help="record every episode into this file")
    _results_options(p, "evaluate")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("table", parents=[common, run], help="Markdown table of policies x scenarios")
    p.add_argument(
        "--policies",
        type=_names,
        default=["direct", "static_arc", "schedule"],
        metavar="A,B",
        help=f"comma-separated (default direct,static_arc,schedule; {policies_help})",
    )
    p.add_argument(
        "--scenarios",
        type=_names,
        default=None,
        metavar="X,Y",
        help="comma-separated, or 'all' (default: the --scenario value)",
    )
    p.add_argument("--episodes", type=_positive_int, default=1000, metavar="E", help="per row (default 1000)")
    p.add_argument("--out", metavar="FILE.md", help="also write the table here")
    p.add_argument("--json", metavar="FILE", help="write every row's metrics as a JSON list")
    _results_options(p, "table")
    p.add_argument("--sanity", action="store_true",
                   help="add a row per scenario with its attacker alone, no defender (it must breach, "
                        "except one that never commits)")
    p.set_defaults(func=cmd_table)

    p = sub.add_parser("plot", parents=[common], help="figures of one recorded episode (PNG)")
    p.add_argument("--trajectories", required=True, metavar="FILE.npz", help="from 'evaluate --trajectories'")
    p.add_argument(
        "--episode", type=_int, default=0, metavar="K", help="episode index in the file (default 0)"
    )
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default out/)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("contacts", help="audit a trajectories file: separations and contacts per episode")
    p.add_argument("trajectories", metavar="FILE.npz", help="from 'evaluate --trajectories'")
    p.add_argument("--radius", type=float, default=None, metavar="R",
                   help="the defenders' radius [m] (default: the file's, 0 for a file from before bodies)")
    p.add_argument("--attacker-radius", type=float, default=None, metavar="R",
                   help="the attacker's radius [m] (default: the file's)")
    p.add_argument("--per-episode", action="store_true", help="also one line per episode")
    p.add_argument("--json", metavar="FILE", help="write the counts and the per-episode arrays")
    p.add_argument("--fail-on-contact", action="store_true",
                   help="exit with status 1 if any episode has a contact")
    p.set_defaults(func=cmd_contacts)

    p = sub.add_parser(
        "demo",
        parents=[common, run],
        help="evaluate the best available policy, print a table, plot one episode",
    )
    p.add_argument(
        "--policy", default=None, metavar="NAME", help=f"default: the best available ({policies_help})"
    )
    p.add_argument(
        "--compare",
        type=lambda s: [] if s.strip() in ("", "none") else _names(s),
        default=["actor", "direct"],
        metavar="A,B",
        help="policies evaluated alongside (default actor,direct; 'none' for none)",
    )
    p.add_argument(
        "--scenarios",
        type=_names,
        default=["all"],
        metavar="X,Y",
        help="comma-separated or 'all' (default all); the first one is plotted",
    )
    p.add_argument("--episodes", type=_positive_int, default=300, metavar="E", help="per row (default 300)")
    p.add_argument(
        "--episode", type=_int, default=0, metavar="K", help="episode to record and plot (default 0)"
    )
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default out/)")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "train", parents=[common], help="imitation learning of the model and actor networks (resumable)"
    )
    p.add_argument("--out", required=True, metavar="DIR", help="losses, checkpoints and exported networks")
    p.add_argument("--seed", type=_int, default=0, metavar="S", help="seed of the whole run (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser(
        "select", help="re-validate a training run's best snapshots on more episodes, keep the best one"
    )
    p.add_argument("run", metavar="DIR", help="a 'train --out' folder")
    p.add_argument("--episodes", type=_positive_int, default=2000, metavar="E",
                   help="validation episodes per scored part (default 2000)")
    p.add_argument("--top", type=_positive_int, default=8, metavar="K",
                   help="snapshots re-validated: the K best by their training score (default 8)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_select)

    p = sub.add_parser("keys", help="key files of authenticated team messages: init, add, show")
    ks = p.add_subparsers(dest="keys_command", required=True)
    for name, text in (("init", "make a key directory (mode 0700) with one key per name (files 0600)"),
                       ("add", "add keys to a key directory (never replaces one)")):
        q = ks.add_parser(name, help=text)
        q.add_argument("dir", metavar="DIR")
        q.add_argument("--names", default="", help="comma-separated principal names (d0,d1,a,sim,ref)")
        q.add_argument("--defenders", type=_positive_int, default=0, metavar="N",
                       help="also the names of a run of N defenders: <prefix>0..N-1, the attacker, sim, ref, "
                            "cmdr")
        q.add_argument("--robot-prefix", default="d")
        q.add_argument("--attacker-robot", default="a")
    q = ks.add_parser("show", help="list the names and public fingerprints (never the secrets)")
    q.add_argument("dir", metavar="DIR")
    p.set_defaults(func=cmd_keys)

    p = sub.add_parser("figures", parents=[common], help="the paper's Figs. 4-7 for a trained actor (PNG)")
    p.add_argument("--weights", metavar="FILE.npz", default=None, help="actor (default: the shipped one)")
    p.add_argument("--train-dir", metavar="DIR", default=None, help="a 'train --out' folder, for Fig. 4")
    p.add_argument("--seed", type=_int, default=0, metavar="S", help="seed of the shown episodes")
    p.add_argument("--episode", type=_int, default=0, metavar="K", help="episode shown (default 0)")
    p.add_argument("--out", default="out/figures", metavar="DIR", help="output folder")
    p.set_defaults(func=cmd_figures)
    return parser


_default_showwarning = warnings.showwarning


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    """Warnings of this package read as one line of the command's own output."""
    if issubclass(category, SimilarityWarning):
        print(f"formpursuit: warning: {message}", file=sys.stderr)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``formpursuit`` console script and of ``python -m formpursuit``."""
    parser = build_parser()
    warnings.showwarning = _show_warning
    try:
        args = parser.parse_args(argv)
        args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line a results entry names
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        if getattr(args, "episode", 0) < 0:
            raise UsageError(f"--episode {args.episode}: must be >= 0")
        status: int = args.func(args)
        return status
    except UsageError as exc:
        print(f"formpursuit: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except ConfigError as exc:
        print(f"formpursuit: config error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except (PolicyError, KernelUnavailable, StrategyError, ResultsFileError, SpawnError) as exc:
        print(f"formpursuit: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"formpursuit: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("formpursuit: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK


__all__ = ["build_parser", "main", "results_table"]
