"""The imitation-learning loop: short seeded runs that learn, resume and export."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from formpursuit.learn.collect import restart_finished, virtual_problems  # noqa: E402
from formpursuit.learn.losses import read_losses  # noqa: E402
from formpursuit.learn.trainer import Trainer  # noqa: E402
from formpursuit.policies.actor import NumpyActor  # noqa: E402
from formpursuit.settings.config import Config  # noqa: E402
from formpursuit.sim.batched import Outcome, episode_rngs, initial_state  # noqa: E402

SHORT = {
    "train.steps": "120",
    "train.parallel_episodes": "8",
    "train.checkpoint_every": "60",
    "train.augment": "16",
    "world.timeout_s": "30",
    "train.validate_every": "60",
    "train.validate_episodes": "8",
}


def short_cfg(cfg: Config, **extra: str) -> Config:
    return cfg.replace(**{**SHORT, **extra})


def test_short_run_lowers_both_losses(cfg: Config, tmp_path: Path) -> None:
    c = short_cfg(cfg)
    Trainer(c, tmp_path, seed=3).run(progress_bar=False)
    loss = read_losses(tmp_path / "losses.csv")
    assert loss["step"][-1] == 120 and len(loss["step"]) == 12
    m, a = loss["model_loss"], loss["actor_loss"]
    assert np.all(np.isfinite(m)) and np.all(np.isfinite(a))
    assert m[-3:].mean() < 0.05 * m[:2].mean()  # the structured model converges within rounds
    assert a[-4:].mean() < 0.8 * a[:2].mean()
    assert np.all(loss["fc_loss"][2:] > m[2:])  # structured below fully connected after a few rounds
    val = loss["val_success"]
    assert np.isfinite(val[[5, 11]]).all() and np.isnan(val[[0, 6]]).all()  # validated at steps 60, 120
    rows = [i for i in range(len(val)) if np.isfinite(val[i])]
    best = max(rows, key=lambda i: (val[i], -loss["val_capture_s"][i]))  # first best, as the trainer keeps
    assert (tmp_path / "actor_last.npz").stat().st_size > 0
    assert json.loads((tmp_path / "summary.json").read_text())["progress"]["best_step"] == loss["step"][best]
    for name in ("actor.npz", "model.npz", "checkpoint.pt", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0
    actor = NumpyActor.load(tmp_path / "actor.npz")
    theta = np.tile([0.0, 0.0, 0.0, 1.5, 0.0], (3, 1))
    out = actor(theta, np.array([[5.0, 5.0, 0.0, 0.0]] * 3))
    assert out.shape == (3, 5) and np.all(np.abs(out) <= np.asarray(c.rates.a_max) + 1e-9)


def test_same_seed_same_training(cfg: Config, tmp_path: Path) -> None:
    c = short_cfg(cfg, **{"train.steps": "40", "train.checkpoint_every": "40"})
    Trainer(c, tmp_path / "a", seed=1).run(progress_bar=False)
    Trainer(c, tmp_path / "b", seed=1).run(progress_bar=False)
    la, lb = read_losses(tmp_path / "a" / "losses.csv"), read_losses(tmp_path / "b" / "losses.csv")
    for k in ("model_loss", "actor_loss", "k_ap", "captures"):
        np.testing.assert_array_equal(la[k], lb[k])


def test_interrupt_then_resume_continues_where_it_stopped(cfg: Config, tmp_path: Path) -> None:
    c = short_cfg(cfg, **{"train.steps": "60", "train.checkpoint_every": "50"})
    Trainer(c, tmp_path / "whole", seed=2).run(progress_bar=False)
    t = Trainer(c, tmp_path / "split", seed=2)

    def interrupt(row: dict[str, float]) -> None:
        if row["step"] >= 30:
            t._request_stop(2, None)  # what SIGINT (Ctrl-C) does

    t.run(progress_bar=False, on_round=interrupt)
    assert t.progress.step == 30  # stopped early, checkpointed although no checkpoint was due
    with pytest.raises(ValueError, match="another configuration"):
        Trainer(c.replace(**{"train.minibatch": "8"}), tmp_path / "split", seed=2).load_checkpoint()
    Trainer(c, tmp_path / "split", seed=2).run(progress_bar=False)
    a = read_losses(tmp_path / "whole" / "losses.csv")
    b = read_losses(tmp_path / "split" / "losses.csv")
    np.testing.assert_array_equal(a["step"], b["step"])
    np.testing.assert_allclose(b["actor_loss"], a["actor_loss"], rtol=1e-9)
    np.testing.assert_allclose(b["k_ap"], a["k_ap"], rtol=1e-9)
    np.testing.assert_array_equal(b["captures"], a["captures"])


def test_restart_finished_refills_the_batch(cfg: Config) -> None:
    s = initial_state(cfg, 6, episode_rngs(0, 4))
    outcome = s.outcome.copy()
    outcome[[1, 3]] = Outcome.CAPTURE
    import dataclasses

    s = dataclasses.replace(s, outcome=outcome)
    new, nxt = restart_finished(cfg, s, seed=0, first_id=4)
    assert nxt == 6 and new.active.all()
    fresh = initial_state(cfg, 6, episode_rngs(0, 2, offset=4))
    np.testing.assert_array_equal(new.attacker_pos[[1, 3]], fresh.attacker_pos)
    np.testing.assert_array_equal(new.attacker_pos[[0, 2]], s.attacker_pos[[0, 2]])


def test_virtual_problems_are_admissible(cfg: Config) -> None:
    rng = np.random.default_rng(0)
    real_t = np.tile([0.0, 0.0, 3.1, 1.5, -5.0], (10, 1))
    real_s = np.tile([5.0, 5.0, 2.4, 0.5], (10, 1))
    th, sa = virtual_problems(cfg, real_t, real_s, 200, rng)
    f = cfg.formation
    assert th.shape == (200, 5) and sa.shape == (200, 4)
    assert np.all((th[:, 2] >= -np.pi) & (th[:, 2] < np.pi))
    assert np.all((th[:, 3] >= f.zeta_min) & (th[:, 3] <= f.zeta_max))
    assert np.all(np.abs(th[:, 4]) <= f.beta_max)
    assert np.all(np.linalg.norm(sa[:, 2:], axis=-1) <= cfg.attacker.v_max + 1e-9)


def test_restarted_episode_times_out_from_its_own_start(cfg: Config) -> None:
    """A restarted episode gets the whole timeout, not what is left of the batch's."""
    import dataclasses

    from formpursuit.policies.base import Observation, Policy, PolicyAction
    from formpursuit.sim.batched import step

    class Hold(Policy):
        def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
            return PolicyAction(theta_dot=np.zeros_like(obs.theta), u=None)

    c = cfg.replace(**{"world.timeout_s": "1", "attacker.k_ap": "0", "attacker.k_ad": "0"})
    s = initial_state(c, 6, episode_rngs(0, 3))
    rng = np.random.default_rng(0)
    for _ in range(10):
        s, _ = step(c, s, Hold(), rng)
    out = s.outcome.copy()
    out[0] = Outcome.CAPTURE  # pretend episode 0 ended at step 10
    s, _ = restart_finished(c, dataclasses.replace(s, outcome=out), seed=0, first_id=3)
    ends = {}
    for _ in range(40):
        prev = s
        s, _ = step(c, s, Hold(), rng)
        for b in np.flatnonzero(prev.active & ~s.active):
            ends[int(b)] = (int(s.step), int(s.outcome[b]))
        if not s.active.any():
            break
    steps = c.world.max_steps
    timeout = Outcome.TIMEOUT
    assert ends == {1: (steps, timeout), 2: (steps, timeout), 0: (10 + steps, timeout)}


def test_training_never_meets_the_evaluation_episodes(cfg: Config) -> None:
    from formpursuit.learn.seeds import training_episode_seed

    for seed in (0, 1, 7):
        evals = initial_state(cfg, 6, episode_rngs(seed, 50)).attacker_pos
        trains = initial_state(cfg, 6, episode_rngs(training_episode_seed(seed), 50)).attacker_pos
        d = np.linalg.norm(evals[:, None] - trains[None], axis=-1)
        assert d.min() > 1e-6


@pytest.mark.slow
def test_figures_command_writes_the_papers_figures(cfg: Config, tmp_path: Path) -> None:
    import io

    from matplotlib.figure import Figure

    from formpursuit.cli import main
    from formpursuit.evaluation.evaluate import evaluate
    from formpursuit.evaluation.plots import trajectories_figure
    from formpursuit.learn import nets
    from formpursuit.learn.losses import losses_figure

    c = short_cfg(cfg, **{"train.steps": "20", "train.checkpoint_every": "20"})
    run = tmp_path / "run"
    Trainer(c, run, seed=0).run(progress_bar=False)
    status = main(["figures", "--weights", str(run / "actor.npz"), "--train-dir", str(run), "--out",
                   str(tmp_path / "figs"), "--set", "world.timeout_s=5"])
    assert status == 0
    pngs = sorted(p.name for p in (tmp_path / "figs").glob("*.png"))
    tags = ("fig5a_expert", "fig5b_fig6_actor", "fig7_actor_n5", "fig7_actor_n8")
    assert pngs == ["fig4_losses.png"] + [f"{tag}_episode0000_{kind}.png" for tag in tags
                                          for kind in ("shape", "trajectories")]

    def rendered(fig: Figure) -> bytes:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=120)
        return buf.getvalue()

    # Fig. 4: the run's logged losses, one curve per network (the structured model, the fully connected one,
    # the actor) on the rounds that logged them, each with its band, and the paper's 0.02 for the actor
    loss = read_losses(run / "losses.csv")
    fig4 = losses_figure(run / "losses.csv")
    ax_m, ax_a = fig4.axes
    assert [ln.get_label() for ln in ax_m.lines] == ["structured network (SN)", "fully connected (FCN)"]
    assert [ln.get_label() for ln in ax_a.lines] == ["actor network", "0.02 (paper)"]
    for line, key in zip([*ax_m.lines, ax_a.lines[0]], ("model_loss", "fc_loss", "actor_loss"), strict=True):
        ok = np.isfinite(loss[key])
        assert ok.sum() >= 1
        np.testing.assert_array_equal(line.get_xdata(), loss["step"][ok])
        np.testing.assert_array_equal(line.get_ydata(), loss[key][ok])
    assert len(ax_m.collections) == 2 and len(ax_a.collections) == 1
    assert (tmp_path / "figs" / "fig4_losses.png").read_bytes() == rendered(fig4)
    # Fig. 7 with 8 defenders: the actor's episode 0 of seed 0, eight paths
    c5 = cfg.replace(**{"world.timeout_s": "5"})
    res = evaluate(c5, "actor", 8, 1, 0, record=True, progress=False,
                   policy_kwargs={"weights": str(run / "actor.npz")})
    assert res.trajectories is not None
    fig7 = trajectories_figure(res.trajectories, 0, c5)
    paths = fig7.axes[0].lines[0:24:3]  # each defender's path, start and end markers, then the attacker's
    assert len(fig7.axes[0].lines) == 3 * 8 + 4
    assert [ln.get_label() for ln in paths] == [f"defender {i + 1}" for i in range(8)]
    end = int(res.trajectories.end_step[0])
    for i, line in enumerate(paths):
        np.testing.assert_array_equal(line.get_xydata(), res.trajectories.defender_pos[0, : end + 1, i])
    assert (tmp_path / "figs" / "fig7_actor_n8_episode0000_trajectories.png").read_bytes() == rendered(fig7)
    assert nets.ALPHA_PI == c.train.lr_actor  # the paper's learning rates are the defaults


def test_model_learns_the_attacker_within_2000_transitions(cfg: Config, tmp_path: Path) -> None:
    """The issue's target, in the loop itself: all 4 numbers within 5% after at most 2000 transitions."""
    c = cfg.replace(**{"train.parallel_episodes": "8", "train.steps": "250", "train.augment": "0",
                       "train.actor_updates": "0", "train.validate_every": "0",
                       "train.checkpoint_every": "250", "train.fc_compare": "false"})
    Trainer(c, tmp_path, seed=4).run(progress_bar=False)
    loss = read_losses(tmp_path / "losses.csv")
    true = {"k_ap": 17.5, "k_ad": 8.0, "r_safe": 1.0, "r_avo": 10.0}
    err = np.max([np.abs(loss[k] - v) / v for k, v in true.items()], axis=0)
    within = loss["transitions"][err < 0.05]
    assert within.size and within[0] <= 2000, (within[:3], err[:10])
    assert err[0] > 0.05  # it started off (the initial guess is perturbed by up to 30%)


def test_split_episodes_and_the_actor_learning_rate(cfg: Config) -> None:
    from formpursuit.learn.collect import split_episodes
    from formpursuit.learn.trainer import actor_lr

    assert split_episodes(32, 4) == [8, 8, 8, 8]
    assert split_episodes(10, 4) == [3, 3, 2, 2] and sum(split_episodes(31, 6)) == 31
    c = cfg.replace(**{"train.steps": "1000", "train.lr_actor": "0.001", "train.lr_actor_final": "0.2"})
    assert actor_lr(c, 0) == pytest.approx(1e-3)
    assert actor_lr(c, 500) == pytest.approx(6e-4)
    assert actor_lr(c, 1000) == pytest.approx(2e-4) and actor_lr(c, 5000) == pytest.approx(2e-4)
    assert actor_lr(cfg, 10**6) == cfg.train.lr_actor  # the default keeps it constant


def test_validation_parts_cover_the_suite(cfg: Config) -> None:
    from formpursuit.learn.validate import aggregate_score, validation_parts

    [only] = validation_parts(cfg)
    assert only.label == "run_n6" and only.cfg == cfg and only.n == 6
    c = cfg.replace(**{"train.validate_scenarios": "[cautious, arena]",
                       "train.validate_defenders": "[5, 6, 8]"})
    parts = validation_parts(c)
    assert [p.label for p in parts] == ["cautious_n6", "arena_n6", "cautious_n5", "cautious_n8"]
    assert [p.n for p in parts] == [6, 6, 5, 8]
    assert parts[0].cfg.attacker.k_ap == 5.0 and not parts[0].cfg.world.walls and parts[1].cfg.world.walls
    assert aggregate_score([(1.0, 6.0), (0.5, 10.0)]) == (0.75, 8.0)
    assert aggregate_score([(1.0, 6.0), (0.0, math.inf)])[1] == math.inf


MULTI = {
    "train.scenarios": "[paper, cautious]",
    "train.team_sizes": "[5, 6]",
    "train.validate_scenarios": "[paper, arena]",
    "train.validate_defenders": "[8]",
    "train.model_updates": "32",
    "train.actor_minibatch": "64",
    "train.lr_actor_final": "0.5",
    "train.actor_ema": "0.9",
}


@pytest.mark.slow
def test_groups_learn_their_own_attackers_and_log_every_part(cfg: Config, tmp_path: Path) -> None:
    c = short_cfg(cfg, **MULTI)
    t = Trainer(c, tmp_path, seed=5)
    assert [(g.label, g.n, g.episodes) for g in t.groups] == [
        ("paper_n5", 5, 2), ("paper_n6", 6, 2), ("cautious_n5", 5, 2), ("cautious_n6", 6, 2)]
    assert [g.cfg.attacker.k_ap for g in t.groups] == [17.5, 17.5, 5.0, 5.0]
    assert len({g.episode_seed for g in t.groups}) == 4
    t.run(progress_bar=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for label, k_ap in (("paper_n5", 17.5), ("cautious_n6", 5.0)):
        learned = summary["groups"][label]["model_params"]["k_ap"]
        assert abs(learned - k_ap) < 0.1 * k_ap, (label, learned)  # each model learns its own attacker
    assert summary["model_params"] == summary["groups"]["paper_n5"]["model_params"]
    assert (tmp_path / "model_cautious_n6.npz").stat().st_size > 0
    loss = read_losses(tmp_path / "losses.csv")
    parts = ["paper_n6", "arena_n6", "paper_n8"]
    rows = np.flatnonzero(np.isfinite(loss["val_success"]))
    assert loss["step"][rows].tolist() == [60, 120]
    per = np.array([loss[f"val_{p}_success"][rows] for p in parts])
    assert np.all((per >= 0) & (per <= 1))
    np.testing.assert_allclose(loss["val_success"][rows], per.mean(axis=0))  # the score is the mean
    assert summary["progress"]["best_val"][0] == pytest.approx(loss["val_success"][rows].max())
    # actor samples come from every group: 2 episodes x (5 + 6 + 5 + 6) deciders per step, plus augment
    assert t.actor_buf.total_added >= 120 * 2 * (5 + 6 + 5 + 6)


@pytest.mark.slow
def test_groups_resume_where_they_stopped(cfg: Config, tmp_path: Path) -> None:
    c = short_cfg(cfg, **{**MULTI, "train.steps": "60", "train.checkpoint_every": "50",
                          "train.validate_every": "30", "train.validate_episodes": "4"})
    Trainer(c, tmp_path / "whole", seed=6).run(progress_bar=False)
    t = Trainer(c, tmp_path / "split", seed=6)

    def interrupt(row: dict[str, float]) -> None:
        if row["step"] >= 30:
            t._request_stop(2, None)

    t.run(progress_bar=False, on_round=interrupt)
    assert t.progress.step == 30
    Trainer(c, tmp_path / "split", seed=6).run(progress_bar=False)
    a = read_losses(tmp_path / "whole" / "losses.csv")
    b = read_losses(tmp_path / "split" / "losses.csv")
    for k in ("step", "captures", "episodes", "val_paper_n8_success"):
        np.testing.assert_array_equal(b[k], a[k])
    np.testing.assert_allclose(b["actor_loss"], a["actor_loss"], rtol=1e-9)
    np.testing.assert_allclose(b["k_ap"], a["k_ap"], rtol=1e-9)


def test_moving_average_of_the_actor(cfg: Config) -> None:
    from formpursuit.learn import nets
    from formpursuit.learn.trainer import update_average

    avg = nets.ActorNet.from_config(cfg, seed=0)
    live = nets.ActorNet.from_config(cfg, seed=1)
    a0 = [p.detach().clone() for p in avg.parameters()]
    lv = [p.detach().clone() for p in live.parameters()]
    update_average(avg, live, 0.75)
    for p, x, y in zip(avg.parameters(), a0, lv, strict=True):
        torch.testing.assert_close(p.detach(), 0.75 * x + 0.25 * y)
    for _ in range(200):
        update_average(avg, live, 0.75)
    for p, y in zip(avg.parameters(), lv, strict=True):
        torch.testing.assert_close(p.detach(), y)  # converges to a fixed actor
    assert all(p.requires_grad for p in avg.parameters())


def test_the_averaged_actor_is_the_one_exported(cfg: Config, tmp_path: Path) -> None:
    c = short_cfg(cfg, **{"train.steps": "40", "train.checkpoint_every": "40", "train.validate_every": "0",
                          "train.actor_ema": "0.95"})
    t = Trainer(c, tmp_path, seed=2)
    t.run(progress_bar=False)
    assert t.actor_avg is not None and t.policy_actor is t.actor_avg
    theta = np.tile([1.0, -2.0, 0.5, 1.5, -1.0], (4, 1))
    s_a = np.array([[6.0, 8.0, -1.0, -2.0]] * 4)
    exported = NumpyActor.load(tmp_path / "actor.npz")(theta, s_a)
    np.testing.assert_allclose(exported, t.actor_avg.act(theta, s_a), atol=1e-10)
    assert np.abs(exported - t.actor.act(theta, s_a)).max() > 1e-6  # not the latest weights


def test_selection_score_mean_or_min_over_chosen_parts(cfg: Config) -> None:
    from formpursuit.learn.validate import selection_score, validation_parts
    from formpursuit.settings.config import ConfigError

    suite = {"train.validate_scenarios": "[paper, evasive]", "train.validate_defenders": "[5, 8]"}
    c = cfg.replace(**suite)
    parts = validation_parts(c)
    assert [p.label for p in parts] == c.train.validation_labels() == ["paper_n6", "evasive_n6", "paper_n5",
                                                                         "paper_n8"]
    res = [(0.9, 6.0), (0.5, 10.0), (1.0, 8.0), (0.7, 4.0)]
    assert selection_score(c, parts, res) == pytest.approx((0.775, 7.0))
    lowest = c.replace(**{"train.validate_select": "min"})
    assert selection_score(lowest, parts, res) == pytest.approx((0.5, 7.0))
    some = lowest.replace(**{"train.validate_select_parts": "[paper_n6, paper_n8]"})
    assert selection_score(some, parts, res) == pytest.approx((0.7, 5.0))
    with pytest.raises(ConfigError, match=r"validate_select_parts.*arena_n6"):
        cfg.replace(**suite, **{"train.validate_select_parts": "[arena_n6]"})
    with pytest.raises(ConfigError, match="validate_select"):
        cfg.replace(**{"train.validate_select": "median"})
    with pytest.raises(ConfigError, match="actor_drives"):
        cfg.replace(**{"train.actor_drives": "1.5"})


@pytest.mark.slow
def test_the_min_score_picks_the_kept_actor_and_every_validation_is_kept(cfg: Config, tmp_path: Path) -> None:
    suite = {"train.validate_scenarios": "[paper, arena]", "train.validate_defenders": "[4]",
             "train.validate_select": "min", "train.validate_select_parts": "[paper_n6, paper_n4]",
             "defence.last_line_s": "0"}  # slots only: the last line evens out n = 6 and n = 4 here
    c = short_cfg(cfg, **suite)
    Trainer(c, tmp_path, seed=4).run(progress_bar=False)
    loss = read_losses(tmp_path / "losses.csv")
    rows = np.flatnonzero(np.isfinite(loss["val_score"]))
    assert loss["step"][rows].tolist() == [60, 120]
    six, four = loss["val_paper_n6_success"][rows], loss["val_paper_n4_success"][rows]
    assert np.any(six != four)  # the parts differ, so min and mean differ
    np.testing.assert_allclose(loss["val_score"][rows], np.minimum(six, four))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["progress"]["best_val"][0] == pytest.approx(np.minimum(six, four).max())
    best_step = summary["progress"]["best_step"]
    snaps = sorted(p.name for p in (tmp_path / "snapshots").iterdir())
    assert snaps == ["actor_000060.npz", "actor_000120.npz"]
    theta = np.tile([1.0, -2.0, 0.5, 1.5, -1.0], (4, 1))
    s_a = np.array([[6.0, 8.0, -1.0, -2.0]] * 4)
    kept = NumpyActor.load(tmp_path / "actor.npz")(theta, s_a)
    snap = NumpyActor.load(tmp_path / "snapshots" / f"actor_{best_step:06d}.npz")
    np.testing.assert_array_equal(kept, snap(theta, s_a))
    np.testing.assert_array_equal(NumpyActor.load(tmp_path / "actor_last.npz")(theta, s_a),
                                  NumpyActor.load(tmp_path / "snapshots" / "actor_000120.npz")(theta, s_a))

    # select re-validates on the validation episodes after training's: the same run validated on twice as
    # many episodes (validation does not change training) scored the mean of both halves
    from formpursuit.cli import main
    from formpursuit.learn.validate import reselect

    fresh = reselect(tmp_path, episodes=8, top=5, progress_bar=False)
    assert sorted(cand.step for cand in fresh) == [60, 120]
    Trainer(short_cfg(cfg, **suite, **{"train.validate_episodes": "16"}), tmp_path / "long", seed=4).run(
        progress_bar=False)
    both = read_losses(tmp_path / "long" / "losses.csv")
    for cand in fresh:
        i = int(np.flatnonzero(both["step"] == cand.step)[0])
        j = int(np.flatnonzero(loss["step"] == cand.step)[0])
        for label, (success, _) in zip(("paper_n6", "paper_n4"), cand.parts, strict=True):
            mean = (loss[f"val_{label}_success"][j] + success) / 2
            assert both[f"val_{label}_success"][i] == pytest.approx(mean)
    # on more episodes it keeps the best candidate as actor.npz, with a table and the choice in summary.json
    assert main(["select", str(tmp_path), "--episodes", "24", "--top", "1", "--no-progress"]) == 0
    table = (tmp_path / "selection.csv").read_text().splitlines()
    assert table[0].startswith("step,train_score,score")
    listed = [int(r.split(",")[0]) for r in table[1:]]
    assert best_step in listed  # training's own pick is always compared
    scores = [float(r.split(",")[2]) for r in table[1:]]
    assert scores == sorted(scores, reverse=True)
    chosen = json.loads((tmp_path / "summary.json").read_text())["selection"]
    assert chosen["step"] == listed[0] and chosen["first_episode"] == 8 and chosen["episodes"] == 24
    np.testing.assert_array_equal(
        NumpyActor.load(tmp_path / "actor.npz")(theta, s_a),
        NumpyActor.load(tmp_path / "snapshots" / f"actor_{listed[0]:06d}.npz")(theta, s_a))
    assert main(["select", str(tmp_path / "snapshots"), "--no-progress"]) == 2  # not a run folder


def test_driven_slots_spread_the_fraction() -> None:
    from formpursuit.learn.collect import driven_slots

    assert driven_slots(4, 0.5).tolist() == [False, True, False, True]
    assert driven_slots(8, 0.0).sum() == 0 and driven_slots(8, 1.0).all()
    assert driven_slots(5, 0.4).sum() == 2 and driven_slots(10, 0.3).sum() == 3
    assert driven_slots(3, 0.5).sum() == 1


def test_actor_driven_episodes_follow_the_actor_and_learn_the_experts_labels(cfg: Config,
                                                                             tmp_path: Path) -> None:
    from formpursuit.learn.collect import ActorDrivenExpert, driven_slots
    from formpursuit.policies.base import Observation, Policy, PolicyAction
    from formpursuit.policies.expert import ExpertPolicy
    from formpursuit.sim.batched import step

    # the wrapper: the expert's labels for every episode, the actor's rates executed in the driven slots
    state = initial_state(cfg, 6, episode_rngs(3, 4))
    s_a = np.concatenate([state.attacker_pos, state.attacker_vel], -1)
    obs = Observation(theta=state.theta, attacker=s_a, defender_pos=state.defender_pos,
                      defender_vel=state.defender_vel, episode=np.arange(4), step=0)
    const = 0.1 * np.asarray(cfg.rates.a_max)
    wrapped = ActorDrivenExpert(ExpertPolicy(cfg), lambda th, sa: np.broadcast_to(const, th.shape).copy(),
                                driven_slots(4, 0.5))
    wrapped.reset(4, 6, np.random.default_rng(0))
    out = wrapped.act(obs, np.random.default_rng(9)).theta_dot
    alone = ExpertPolicy(cfg)
    alone.reset(4, 6, np.random.default_rng(0))
    expert_rates = alone.act(obs, np.random.default_rng(9)).theta_dot
    assert out is not None and expert_rates is not None and wrapped.labels is not None
    np.testing.assert_array_equal(wrapped.labels, expert_rates)
    np.testing.assert_array_equal(out[[0, 2]], expert_rates[[0, 2]])
    np.testing.assert_array_equal(out[[1, 3]], np.broadcast_to(const, out[[1, 3]].shape))
    # with only some episodes active, the driven ones are found by their batch slot (obs.episode)
    sl = [1, 2]
    part = Observation(theta=state.theta[sl], attacker=s_a[sl], defender_pos=state.defender_pos[sl],
                       defender_vel=state.defender_vel[sl], episode=np.array(sl), step=0)
    rates = wrapped.act(part, np.random.default_rng(9)).theta_dot
    assert rates is not None and wrapped.labels is not None
    np.testing.assert_array_equal(rates[0], np.broadcast_to(const, rates[0].shape))  # slot 1: driven
    np.testing.assert_array_equal(rates[1], wrapped.labels[1])  # slot 2: the expert's
    assert not np.allclose(wrapped.labels[0], const)

    # in the trainer: a fully driven group moves exactly as the exported actor would, the buffer gets PSO's
    c = short_cfg(cfg, **{"train.actor_drives": "1.0"})
    t = Trainer(c, tmp_path, seed=8)
    g = t.groups[0]
    assert isinstance(g.policy, ActorDrivenExpert) and g.policy.driven.all()

    class Actor(Policy):
        def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
            s_a = np.repeat(obs.attacker[:, None, :], obs.theta.shape[1], axis=1)
            return PolicyAction(theta_dot=t.policy_actor.act(obs.theta, s_a), u=None)

    prev = g.state
    want, _ = step(g.cfg, prev, Actor(), np.random.default_rng(0))
    t._step_group(0, g)
    np.testing.assert_allclose(g.state.defender_pos, want.defender_pos, atol=1e-12)
    np.testing.assert_allclose(g.state.theta, want.theta, atol=1e-12)
    half = Trainer(short_cfg(cfg, **{"train.actor_drives": "0.5"}), tmp_path / "half", seed=8)
    gh = half.groups[0]
    assert isinstance(gh.policy, ActorDrivenExpert) and gh.policy.driven.sum() == 4
    before = gh.state
    half._step_group(0, gh)
    drove = gh.policy.driven
    by_actor, _ = step(gh.cfg, before, Actor(), np.random.default_rng(0))
    np.testing.assert_allclose(gh.state.theta[drove], by_actor.theta[drove], atol=1e-12)
    assert not np.allclose(gh.state.theta[~drove], want.theta[~drove])  # the expert drove the others
    labels = t.actor_buf.latest(8 * 6)["theta_dot"]
    assert g.policy.labels is not None
    np.testing.assert_allclose(labels, np.clip(g.policy.labels, -np.asarray(c.rates.a_max),
                                               np.asarray(c.rates.a_max)).reshape(-1, 5))
    assert not np.allclose(labels, t.policy_actor.act(prev.theta, np.repeat(
        np.concatenate([prev.attacker_pos, prev.attacker_vel], -1)[:, None], 6, axis=1)).reshape(-1, 5))


def test_mirrored_samples_solve_the_mirrored_problem(cfg: Config) -> None:
    from formpursuit.learn.collect import mirror_samples
    from formpursuit.policies.cost import rollout_cost
    from formpursuit.world.formation import formation

    rng = np.random.default_rng(21)
    B, n = 64, 6
    a_max = np.asarray(cfg.rates.a_max)
    theta = np.column_stack([rng.uniform(-6, 6, (B, 2)), rng.uniform(-np.pi, np.pi, B),
                             rng.uniform(0.3, 3, B), rng.uniform(-5, 5, B)])
    s_a = np.column_stack([rng.uniform(-10, 10, B), rng.uniform(-15, 15, B),
                           rng.uniform(-1.7, 1.7, (B, 2))])
    actions = rng.uniform(-1, 1, (B, cfg.expert.n_p, 5)) * a_max
    base = rollout_cost(theta, s_a, actions, n, None, cfg)
    for mx, my in ((True, False), (False, True), (True, True)):
        fx, fy = np.full(B, mx), np.full(B, my)
        th, sa, _ = mirror_samples(theta, s_a, actions[:, 0], fx, fy)
        acts = np.stack([mirror_samples(theta, s_a, actions[:, k], fx, fy)[2]
                         for k in range(cfg.expert.n_p)], axis=1)
        # the mirrored arc is the mirror image of the arc, slots in reverse order (one mirror) or in the same
        # order (both: a half turn)
        sign = np.array([-1.0 if mx else 1.0, -1.0 if my else 1.0])
        image = formation(theta, n) * sign
        np.testing.assert_allclose(formation(th, n), image if mx and my else image[:, ::-1], atol=1e-12)
        np.testing.assert_allclose(rollout_cost(th, sa, acts, n, None, cfg), base, rtol=1e-9, atol=1e-9)
        assert np.all(np.abs(th[:, 2]) <= np.pi)
        back = mirror_samples(th, sa, acts[:, 0], fx, fy)
        for got, want in zip(back, (theta, s_a, actions[:, 0]), strict=True):
            np.testing.assert_allclose(got, want, atol=1e-12)  # a mirror is its own inverse


def test_a_mirrored_run_learns(cfg: Config, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import formpursuit.learn.trainer as trainer_mod

    flips: list[np.ndarray] = []
    real = trainer_mod.mirror_samples

    def spy(theta, s_a, theta_dot, mirror_x, mirror_y):  # type: ignore[no-untyped-def]
        flips.append(np.stack([mirror_x, mirror_y]))
        return real(theta, s_a, theta_dot, mirror_x, mirror_y)

    monkeypatch.setattr(trainer_mod, "mirror_samples", spy)  # the name the loop calls
    c = short_cfg(cfg, **{"train.steps": "80", "train.validate_every": "0", "train.checkpoint_every": "80",
                          "train.mirror_augment": "true"})
    t = Trainer(c, tmp_path, seed=3)
    t.run(progress_bar=False)
    loss = read_losses(tmp_path / "losses.csv")["actor_loss"]
    assert np.all(np.isfinite(loss)) and loss[-2:].mean() < 0.8 * loss[:2].mean()
    assert len(flips) == t.progress.actor_updates  # every actor mini-batch went through the mirror
    share = np.concatenate(flips, axis=1).mean(axis=1)
    assert np.all((share > 0.4) & (share < 0.6))  # about half of the samples mirrored about each axis


def test_a_checkpoint_of_an_older_version_resumes(cfg: Config, tmp_path: Path) -> None:
    c = short_cfg(cfg, **{"train.steps": "20", "train.checkpoint_every": "20", "train.validate_every": "0"})
    Trainer(c, tmp_path, seed=2).run(progress_bar=False)
    blob = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    del blob["config"]["train"]["mirror_augment"]  # written before that key existed
    torch.save(blob, tmp_path / "checkpoint.pt")
    t = Trainer(c.replace(**{"train.steps": "30"}), tmp_path, seed=2)
    assert t.load_checkpoint() and t.progress.step == 20
    with pytest.raises(ValueError, match="another configuration"):
        Trainer(c.replace(**{"train.mirror_augment": "true"}), tmp_path, seed=2).load_checkpoint()


def test_training_in_a_similar_world_learns_the_same_policy(cfg: Config, tmp_path: Path) -> None:
    """Training at lab scale (lengths x 0.2, speeds x 0.05) learns the paper-scale actor and model, up to
    rescaling: the exported files carry their units, and the actor serves the other world unchanged."""
    from formpursuit.policies.scaled import Conversion
    from formpursuit.settings.units import scale_of, similar_config

    c = short_cfg(cfg, **{"train.steps": "40", "train.checkpoint_every": "40", "train.validate_every": "0",
                          "train.fc_compare": "false"})
    small = similar_config(c, 0.2, 0.05)
    Trainer(c, tmp_path / "paper", seed=2).run(progress_bar=False)
    Trainer(small, tmp_path / "lab", seed=2).run(progress_bar=False)
    big_actor = NumpyActor.load(tmp_path / "paper" / "actor.npz")
    lab_actor = NumpyActor.load(tmp_path / "lab" / "actor.npz")
    assert lab_actor.scale == scale_of(small) and big_actor.scale == scale_of(c)
    rng = np.random.default_rng(0)
    theta = np.column_stack([rng.uniform(-4, 4, (64, 2)), rng.uniform(-3, 3, 64), rng.uniform(0.3, 3, 64),
                             rng.uniform(-5, 0, 64)])
    s_a = np.column_stack([rng.uniform(-10, 10, (64, 2)), rng.uniform(-2.5, 2.5, (64, 2))])
    to_lab = Conversion.between(scale_of(c), scale_of(small))
    got = to_lab.rates_back(lab_actor(to_lab.theta(theta), to_lab.state(s_a)))
    # float-level agreement: rounding differs in the two worlds and Adam amplifies it a little (measured
    # 1.4e-6 relative after 40 steps); a non-covariant piece of training shows as percent-level differences
    np.testing.assert_allclose(got, big_actor(theta, s_a), rtol=1e-4, atol=1e-6)
    model_paper = np.load(tmp_path / "paper" / "model.npz")
    model_lab = np.load(tmp_path / "lab" / "model.npz")
    assert float(model_lab["scale_length"]) == 0.2
    k_ap_lab = float(model_paper["k_ap"]) * 0.05**2 / 0.2
    np.testing.assert_allclose(float(model_lab["k_ap"]), k_ap_lab, rtol=1e-4)
    np.testing.assert_allclose(float(model_lab["r_avo"]), float(model_paper["r_avo"]) * 0.2, rtol=1e-4)
