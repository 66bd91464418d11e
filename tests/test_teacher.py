"""Learning from any registered policy (``train.teacher``) and an actor that sees the team size
(``train.actor_input: phi_sincos_n``): short seeded runs, the file round trip and the policies built on it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from formpursuit.learn import nets  # noqa: E402
from formpursuit.learn.collect import ActorDrivenTeacher  # noqa: E402
from formpursuit.learn.losses import read_losses  # noqa: E402
from formpursuit.learn.trainer import Trainer  # noqa: E402
from formpursuit.policies.actor import ActorPolicy, NumpyActor, actor_features  # noqa: E402
from formpursuit.policies.base import Observation  # noqa: E402
from formpursuit.policies.registry import make_policy  # noqa: E402
from formpursuit.settings.config import Config, ConfigError  # noqa: E402
from formpursuit.sim.batched import Outcome, episode_rngs, initial_state, run_batch, step  # noqa: E402
from formpursuit.world.control import clip_rates  # noqa: E402

TEACH = {
    "train.teacher": "schedule",
    "train.actor_input": "phi_sincos_n",
    "train.augment": "0",
    "train.team_sizes": "[4,8]",
    "train.steps": "240",
    "train.parallel_episodes": "8",
    "train.checkpoint_every": "120",
    "train.validate_every": "0",
    "train.fc_compare": "false",
    "train.model_updates": "2",
    "train.actor_updates": "20",
    "train.actor_minibatch": "64",
    "world.timeout_s": "30",
}


def teach_cfg(cfg: Config, **extra: str) -> Config:
    return cfg.replace(**{**TEACH, **extra})


def _probe(n_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Shape estimates and attacker states of the paper's field, for reading an actor."""
    rng = np.random.default_rng(seed)
    theta = np.column_stack([rng.uniform(-8, 8, (n_samples, 2)), rng.uniform(-np.pi, np.pi, n_samples),
                             rng.uniform(0.3, 2.5, n_samples), rng.uniform(-4, 1, n_samples)])
    s_a = np.column_stack([rng.uniform(-15, 15, (n_samples, 2)), rng.uniform(-2, 2, (n_samples, 2))])
    return theta, s_a


def test_the_team_size_actor_round_trips_to_numpy(cfg: Config, tmp_path: Path) -> None:
    c = cfg.replace(**{"train.team_sizes": "[4,10]"})
    actor = nets.ActorNet.from_config(c, input_transform="phi_sincos_n", seed=5)
    assert actor.uses_team_size and actor.in_offset.shape == (11,)
    assert float(actor.in_offset[-1]) == 7.0 and float(actor.in_scale[-1]) == 3.0  # 4..10 -> [-1, 1]
    with torch.no_grad():  # beyond the init's small weights, so that n matters visibly
        for layer in actor.linears():
            layer.weight.mul_(3.0)
    theta, s_a = _probe(64, 1)
    n = np.random.default_rng(2).integers(4, 11, 64)
    path = tmp_path / "a.npz"
    nets.save_actor(actor, path)
    numpy_actor = NumpyActor.load(path)
    assert numpy_actor.input_transform == "phi_sincos_n" and numpy_actor.uses_team_size
    for size in (n, 6):  # one team size per sample, or one for all
        ref = actor.act(theta, s_a, size)
        np.testing.assert_allclose(numpy_actor(theta, s_a, size), ref, rtol=0, atol=1e-9)
    # the 11th input is n itself, after phi_sincos's ten
    feats = actor_features(theta, s_a, "phi_sincos_n", n)
    # exact: the same numpy cos and sin of the same arrays in the same process
    np.testing.assert_array_equal(feats[:, :10], actor_features(theta, s_a, "phi_sincos"))
    np.testing.assert_array_equal(feats[:, 10], n)
    assert np.abs(numpy_actor(theta, s_a, 4) - numpy_actor(theta, s_a, 10)).max() > 1e-3
    # [B, n, 5] with one team size per episode [B, 1]
    team = numpy_actor(theta[:6].reshape(2, 3, 5), s_a[:2, None, :], np.array([[4], [9]]))
    np.testing.assert_allclose(team[1, 2], numpy_actor(theta[5], s_a[1], 9), atol=1e-14)
    # without n, or with a team size that is not one, a clear error
    with pytest.raises(ValueError, match="team size n"):
        numpy_actor(theta, s_a)
    with pytest.raises(ValueError, match="team size n"):
        numpy_actor(theta, s_a, 0)
    with pytest.raises(ValueError, match="team size n"):
        actor.act(theta, s_a)
    with pytest.raises(ValueError, match="does not broadcast"):
        numpy_actor(theta, s_a, np.array([4, 5]))
    # the other transforms still load and ignore n; an unknown one is refused by name
    raw = nets.actor_to_dict(nets.ActorNet.from_config(cfg, seed=1))
    np.testing.assert_array_equal(NumpyActor(raw)(theta, s_a), NumpyActor(raw)(theta, s_a, 8))  # same path
    with pytest.raises(ValueError, match="unknown input transform 'phi_n'"):
        NumpyActor({**raw, "input_transform": np.array("phi_n")})


def test_a_teacher_of_planar_inputs_is_refused(cfg: Config, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"train\.teacher: policy 'direct' returns planar inputs u"):
        Trainer(teach_cfg(cfg, **{"train.teacher": "direct"}), tmp_path / "d", seed=0)
    with pytest.raises(ConfigError, match=r"train\.teacher: unknown policy 'nobody'"):
        Trainer(teach_cfg(cfg, **{"train.teacher": "nobody"}), tmp_path / "u", seed=0)
    with pytest.raises(ConfigError, match=r"train\.augment: 16 virtual problems need the PSO expert"):
        teach_cfg(cfg, **{"train.augment": "16"})
    assert not (tmp_path / "d").exists()  # refused before anything was written


def test_the_schedule_teaches_an_actor_that_sees_the_team_size(cfg: Config, tmp_path: Path) -> None:
    c = teach_cfg(cfg)
    t = Trainer(c, tmp_path, seed=4)
    assert t.expert is None and all(g.expert is None and g.teacher.name == "schedule" for g in t.groups)
    assert [g.n for g in t.groups] == [4, 8] and t.actor_buf.fields["n"] == ()
    untrained = nets.actor_to_dict(t.policy_actor)
    t.run(progress_bar=False)
    loss = read_losses(tmp_path / "losses.csv")
    a = loss["actor_loss"]
    assert len(a) == 24 and np.all(np.isfinite(a))
    assert a[-6:].mean() < 0.6 * a[:2].mean()  # the imitation loss falls
    # every stored label is the schedule's rate for that defender and team size
    data = t.actor_buf.data()
    assert set(np.unique(data["n"])) == {4.0, 8.0}
    schedule = make_policy("schedule", c)
    for n in (4, 8):
        rows = data["n"] == n
        theta = data["theta"][rows][: 8 * n].reshape(-1, n, 5)
        s_a = data["s_a"][rows][: 8 * n].reshape(-1, n, 4)[:, 0]
        obs = Observation(theta=theta, attacker=s_a, defender_pos=np.zeros((*theta.shape[:2], 2)),
                          defender_vel=np.zeros((*theta.shape[:2], 2)), episode=np.arange(len(theta)), step=0)
        want = schedule.act(obs, np.random.default_rng(0)).theta_dot
        assert want is not None
        np.testing.assert_allclose(data["theta_dot"][rows][: 8 * n].reshape(-1, n, 5),
                                   clip_rates(want, np.asarray(c.rates.a_max)), atol=1e-12)
    # the exported actor imitates better than the untrained one, on held-out episodes of the schedule
    exported = NumpyActor.load(tmp_path / "actor.npz")
    w = 1.0 / np.asarray(c.rates.a_max) ** 2
    for n in (4, 8):
        state = initial_state(c, n, episode_rngs(99, 4))  # episodes the training never met
        err_new, err_old = [], []
        for _ in range(150):
            s_a = np.concatenate([state.attacker_pos, state.attacker_vel], -1)[state.active]
            th = state.theta[state.active]
            obs = Observation(theta=th, attacker=s_a, defender_pos=state.defender_pos[state.active],
                              defender_vel=state.defender_vel[state.active],
                              episode=np.flatnonzero(state.active), step=state.step)
            label = schedule.act(obs, np.random.default_rng(0)).theta_dot
            assert label is not None
            label = clip_rates(label, np.asarray(c.rates.a_max))
            err_new.append((((exported(th, s_a[:, None], n) - label) ** 2) * w).sum(-1).ravel())
            err_old.append((((NumpyActor(untrained)(th, s_a[:, None], n) - label) ** 2) * w).sum(-1).ravel())
            state, _ = step(c, state, schedule, np.random.default_rng(0))
            if not state.active.any():
                break
        assert np.concatenate(err_new).mean() < 0.6 * np.concatenate(err_old).mean()
    theta, s_a = _probe(400, 9)
    # the output depends on n: same theta and s_a, other team size, other rates
    assert np.abs(exported(theta, s_a, 4) - exported(theta, s_a, 8)).max() > 1e-2
    # the exported file runs as the `actor` policy for 4 and 8 defenders, fed the team size
    policy = make_policy("actor", c, weights=str(tmp_path / "actor.npz"))
    for n in (4, 8):
        res = run_batch(c, policy, n, seed=3, episodes=6)
        assert res.outcome.shape == (6,) and np.all(res.outcome != Outcome.RUNNING)
        obs = Observation(theta=theta[:2, None], attacker=s_a[:2], defender_pos=np.zeros((2, 1, 2)),
                          defender_vel=np.zeros((2, 1, 2)), episode=np.arange(2), step=0, n_team=n)
        rates = policy.act(obs, np.random.default_rng(0)).theta_dot
        assert rates is not None
        np.testing.assert_allclose(rates[:, 0], exported(theta[:2], s_a[:2], n), atol=1e-12)


def test_a_taught_run_with_the_actor_driving_resumes_exactly(cfg: Config, tmp_path: Path) -> None:
    c = teach_cfg(cfg, **{"train.steps": "60", "train.checkpoint_every": "50", "train.actor_drives": "0.5",
                          "train.actor_updates": "5"})
    Trainer(c, tmp_path / "whole", seed=2).run(progress_bar=False)
    t = Trainer(c, tmp_path / "split", seed=2)

    def interrupt(row: dict[str, float]) -> None:
        if row["step"] >= 30:
            t._request_stop(2, None)

    t.run(progress_bar=False, on_round=interrupt)
    assert t.progress.step == 30
    with pytest.raises(ValueError, match="another configuration"):
        Trainer(c.replace(**{"train.teacher": "static_arc"}), tmp_path / "split", seed=2).load_checkpoint()
    Trainer(c, tmp_path / "split", seed=2).run(progress_bar=False)
    a = read_losses(tmp_path / "whole" / "losses.csv")
    b = read_losses(tmp_path / "split" / "losses.csv")
    np.testing.assert_array_equal(a["step"], b["step"])
    np.testing.assert_allclose(b["actor_loss"], a["actor_loss"], rtol=1e-9)
    np.testing.assert_array_equal(b["captures"], a["captures"])
    np.testing.assert_array_equal(b["episodes"], a["episodes"])


def test_the_actor_drives_while_the_teacher_labels(cfg: Config, tmp_path: Path) -> None:
    c = teach_cfg(cfg, **{"train.actor_drives": "0.5", "train.team_sizes": "[6]"})
    t = Trainer(c, tmp_path, seed=8)
    g = t.groups[0]
    assert isinstance(g.policy, ActorDrivenTeacher) and g.policy.driven.sum() == 4
    with torch.no_grad():  # an actor far from the schedule, so that who drove is visible
        for layer in t.policy_actor.linears():
            layer.weight.mul_(4.0)
    before = g.state
    t._step_group(0, g)
    drove = g.policy.driven

    class Actor(ActorPolicy):
        def __init__(self) -> None:
            super().__init__(NumpyActor(nets.actor_to_dict(t.policy_actor)))

    by_actor, _ = step(g.cfg, before, Actor(), np.random.default_rng(0))
    by_teacher, _ = step(g.cfg, before, make_policy("schedule", c), np.random.default_rng(0))
    np.testing.assert_allclose(g.state.theta[drove], by_actor.theta[drove], atol=1e-12)
    np.testing.assert_allclose(g.state.theta[~drove], by_teacher.theta[~drove], atol=1e-12)
    assert not np.allclose(by_actor.theta[drove], by_teacher.theta[drove])
    # the labels of every slot, the driven ones too, are the schedule's
    labels = t.actor_buf.latest(8 * 6)
    assert g.policy.labels is not None
    np.testing.assert_allclose(labels["theta_dot"],
                               clip_rates(g.policy.labels, np.asarray(c.rates.a_max)).reshape(-1, 5))
    np.testing.assert_array_equal(labels["n"], np.full(48, 6.0))


def test_a_robot_feeds_its_live_team_size_to_the_actor(cfg: Config, tmp_path: Path) -> None:
    from formpursuit.policies.scaled import Conversion, ScaledPolicy
    from formpursuit.robot.agent import DefenderAgent

    c = cfg.replace(**{"train.team_sizes": "[4,10]"})
    actor = nets.ActorNet.from_config(c, input_transform="phi_sincos_n", seed=3)
    with torch.no_grad():
        for layer in actor.linears():
            layer.weight.mul_(3.0)
    path = tmp_path / "n.npz"
    nets.save_actor(actor, path)
    policy = make_policy("actor", c, weights=str(path))
    theta0 = [1.0, -2.0, 0.3, 1.2, -0.5]
    agent = DefenderAgent(c, 6, 2, policy, theta0)
    own, vel, s_a = np.array([1.0, -2.5]), np.zeros(2), np.array([9.0, 4.0, -1.0, -0.5])
    rate6 = agent.policy_rate(own, vel, s_a, np.random.default_rng(0))
    agent.n, agent.slot = 4, 1  # what the node does when its membership sees two teammates leave
    rate4 = agent.policy_rate(own, vel, s_a, np.random.default_rng(0))
    exported = NumpyActor.load(path)
    np.testing.assert_allclose(rate6, np.clip(exported(theta0, s_a, 6), -np.asarray(c.rates.a_max),
                                              np.asarray(c.rates.a_max)), atol=1e-12)
    np.testing.assert_allclose(rate4, np.clip(exported(theta0, s_a, 4), -np.asarray(c.rates.a_max),
                                              np.asarray(c.rates.a_max)), atol=1e-12)
    assert np.abs(rate6 - rate4).max() > 1e-3
    # a change of units keeps the team size
    scaled = ScaledPolicy(ActorPolicy(exported), Conversion(2.0, 1.5))
    obs = [Observation(theta=np.array(theta0)[None, None], attacker=s_a[None], defender_pos=own[None, None],
                       defender_vel=vel[None, None], episode=np.arange(1), step=0, n_team=k) for k in (4, 9)]
    r = [scaled.act(o, np.random.default_rng(0)).theta_dot for o in obs]
    assert r[0] is not None and r[1] is not None and np.abs(r[0] - r[1]).max() > 1e-3


def test_the_actor_has_the_hidden_layers_the_configuration_names(cfg: Config, tmp_path: Path) -> None:
    t = Trainer(teach_cfg(cfg, **{"train.actor_hidden": "[7, 5, 3]", "train.steps": "20"}), tmp_path, seed=0)
    t.run(progress_bar=False)
    exported = NumpyActor.load(tmp_path / "actor.npz")
    assert exported.dims == (11, 7, 5, 3, 5)
    with pytest.raises(ConfigError, match=r"train\.actor_hidden"):
        cfg.replace(**{"train.actor_hidden": "[]"})
    with pytest.raises(ConfigError, match=r"train\.actor_hidden"):
        cfg.replace(**{"train.actor_hidden": "[18, 0]"})
