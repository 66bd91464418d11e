"""Nothing spawns inside anything: with bodies, the spawn keeps the collision filter's own distances
(world.spawn.spawn_clearances) between defenders, from the attacker and from the walls; points draw exactly
the paper's spawns."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.settings.config import Config, config_dir, load_config
from formpursuit.world.control import project_theta
from formpursuit.world.spawn import Spawn, episode_rngs, spawn, spawn_clearances

LAB = config_dir() / "lab.yaml"


def _old_spawn(cfg: Config, n: int, rngs: list[np.random.Generator]) -> Spawn:
    """The sampler as it was before bodies (a copy): the reference of the points' spawns."""
    w, d, f = cfg.world, cfg.defender, cfg.formation
    hx, hy, m = w.field_x / 2, w.field_y / 2, cfg.attacker.spawn_margin
    B = len(rngs)
    dp, ap, theta = np.zeros((B, n, 2)), np.zeros((B, 2)), np.zeros((B, n, 5))
    band_area_x = (2 * hx) * m
    band_area_y = (2 * hy - 2 * m) * m
    for b, rng in enumerate(rngs):
        r = np.sqrt(rng.uniform(d.spawn_r_min**2, d.spawn_r_max**2, size=n))
        ang = rng.uniform(-np.pi, np.pi, size=n)
        pos = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=-1)
        if rng.uniform() < band_area_x / (band_area_x + band_area_y):
            a = np.array([rng.uniform(-hx, hx), rng.choice([-1.0, 1.0]) * rng.uniform(hy - m, hy)])
        else:
            a = np.array([rng.choice([-1.0, 1.0]) * rng.uniform(hx - m, hx), rng.uniform(-hy + m, hy - m)])
        centroid = pos.mean(axis=0)
        phi0 = math.atan2(a[1] - centroid[1], a[0] - centroid[0])
        across = np.array([-math.sin(phi0), math.cos(phi0)])
        pos = pos[np.argsort(pos @ across)]
        guess = np.array([centroid[0], centroid[1], phi0, f.zeta_init, 0.0])
        theta[b] = guess + rng.normal(size=(n, 5)) * np.asarray(f.init_noise)
        dp[b] = pos
        ap[b] = a
    return Spawn(dp, ap, project_theta(theta, f.zeta_min, f.zeta_max, f.beta_max))


def _same(a: Spawn, b: Spawn) -> None:
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)  # bit for bit: the same draws, the same arithmetic


def _violations(cfg: Config, s: Spawn) -> dict[str, int]:
    """Counts of what must never happen in a spawn with bodies (vectorised over every episode)."""
    c = spawn_clearances(cfg)
    dp, ap = s.defender_pos, s.attacker_pos
    n = dp.shape[1]
    pair = np.linalg.norm(dp[:, :, None] - dp[:, None], axis=-1)[:, *np.triu_indices(n, k=1)]
    hx, hy = cfg.world.field_x / 2, cfg.world.field_y / 2
    wall_d = np.minimum(hx - np.abs(dp[..., 0]), hy - np.abs(dp[..., 1]))
    wall_a = np.minimum(hx - np.abs(ap[..., 0]), hy - np.abs(ap[..., 1]))
    return {
        "pairs closer than D_dd": int(np.count_nonzero(pair < c.defender_defender)),
        "attacker-defender closer than D_da": int(np.count_nonzero(
            np.linalg.norm(dp - ap[:, None], axis=-1) < c.defender_attacker)),
        "defenders within their wall gap": int(np.count_nonzero(wall_d < c.wall_defender)),
        "attackers within their wall gap": int(np.count_nonzero(wall_a < c.wall_attacker)),
        "bodies through a wall": int(np.count_nonzero(wall_d < cfg.bodies.defender_radius)
                                     + np.count_nonzero(wall_a < cfg.bodies.attacker_radius)),
    }


def _in_their_regions(cfg: Config, s: Spawn) -> None:
    """Redraws come from the same regions: the annulus and the attacker's band."""
    d, w, m = cfg.defender, cfg.world, cfg.attacker.spawn_margin
    r = np.linalg.norm(s.defender_pos, axis=-1)
    assert (r >= d.spawn_r_min - 1e-12).all() and (r <= d.spawn_r_max + 1e-12).all()  # 1e-12: sqrt, cos
    ax, ay = np.abs(s.attacker_pos).T
    assert ((ax >= w.field_x / 2 - m) | (ay >= w.field_y / 2 - m)).all()


def test_clearances_of_the_lab() -> None:
    cfg = load_config(LAB)
    c = spawn_clearances(cfg)
    d_dd, d_da, gap_d, gap_a = c  # a plain tuple too
    assert d_dd == pytest.approx(0.21 + 0.02, rel=1e-12)  # rel: float rounding of the sum
    assert d_da == cfg.world.r_cap  # 0.25 m: the capture distance is more than contact plus the margin
    assert gap_d == pytest.approx(0.105 + 0.02, rel=1e-12)
    assert gap_a == pytest.approx(0.105 + 0.02, rel=1e-12)
    assert d_da >= cfg.world.r_cap
    assert spawn_clearances(load_config()) == (0.0, 0.0, 0.0, 0.0)  # points keep none
    opened = spawn_clearances(load_config(LAB, overrides=["world.walls=false"]))
    assert (opened.wall_defender, opened.wall_attacker) == (0.0, 0.0)  # wall gaps only with walls
    big_cap = spawn_clearances(load_config(LAB, overrides=["world.r_cap=0.5"]))
    assert big_cap.defender_attacker == 0.5  # never a spawn inside the capture distance


@pytest.mark.parametrize(("n", "episodes"), [(5, 10_000), (8, 3_000)])
def test_lab_spawns_keep_every_clearance(n: int, episodes: int) -> None:
    cfg = load_config(LAB)
    s = spawn(cfg, n, episode_rngs(7, episodes))
    assert _violations(cfg, s) == dict.fromkeys(_violations(cfg, s), 0)
    _in_their_regions(cfg, s)


def test_paper_field_with_bodies_keeps_every_clearance() -> None:
    cfg = load_config(config_dir() / "bodies.yaml", overrides=["world.walls=true"])
    s = spawn(cfg, 10, episode_rngs(3, 1_000))
    assert _violations(cfg, s) == dict.fromkeys(_violations(cfg, s), 0)
    _in_their_regions(cfg, s)


def test_the_unchanged_sampler_would_violate_them() -> None:
    """The test above is not empty: without redraws the lab's spawns overlap and leave the walls."""
    cfg = load_config(LAB)
    v = _violations(cfg, _old_spawn(cfg, 5, episode_rngs(7, 2_000)))
    assert v["pairs closer than D_dd"] > 0 and v["attackers within their wall gap"] > 0


@pytest.mark.parametrize(("path", "overrides"), [
    (None, ()),
    (None, ("world.walls=true",)),
    (LAB, ("bodies.defender_radius=0", "bodies.attacker_radius=0")),
])
def test_points_draw_the_old_spawns_bit_for_bit(path: object, overrides: tuple[str, ...]) -> None:
    cfg = load_config(path, overrides=overrides)  # type: ignore[arg-type]
    assert not cfg.bodies.any
    for n in (1, 6):
        _same(spawn(cfg, n, episode_rngs(0, 300)), _old_spawn(cfg, n, episode_rngs(0, 300)))


def test_a_spawn_that_fits_is_left_as_it_was() -> None:
    """Only offending samples are drawn again: an episode whose usual draws fit is the old spawn."""
    cfg = load_config(LAB)
    new, old = spawn(cfg, 4, episode_rngs(1, 500)), _old_spawn(cfg, 4, episode_rngs(1, 500))
    fitting = np.array([not any(_violations(cfg, Spawn(*(x[k : k + 1] for x in old))).values())
                        for k in range(500)])
    assert 0 < fitting.sum() < 500
    for x, y in zip(new, old, strict=True):
        np.testing.assert_array_equal(x[fitting], y[fitting])
        assert not np.array_equal(x[~fitting], y[~fitting])


def test_spawns_are_reproducible_in_any_batch_split() -> None:
    cfg = load_config(LAB)
    whole = spawn(cfg, 6, episode_rngs(11, 60))
    _same(whole, spawn(cfg, 6, episode_rngs(11, 60)))
    parts = [spawn(cfg, 6, episode_rngs(11, k, offset=o)) for o, k in ((0, 1), (1, 29), (30, 30))]
    _same(whole, Spawn(*(np.concatenate(xs) for xs in zip(*parts, strict=True))))


def test_a_team_that_cannot_fit_is_a_clear_error() -> None:
    cfg = load_config(LAB)
    with pytest.raises(ValueError, match=r"defender\.spawn_r_min.*defender\.spawn_r_max"):
        spawn(cfg, 40, episode_rngs(0, 1))  # refused at once: 40 discs exceed the annulus's area
    ring = load_config(LAB, overrides=["defender.spawn_r_min=0.5", "defender.spawn_r_max=0.5"])
    # a circle of 0.5 m holds at most pi / asin(D_dd / 1 m) ~ 13 defenders; 14 passes the area bound
    # and fails after the bounded redraws
    with pytest.raises(ValueError, match=r"cannot spawn 14 defenders .*widen the annulus"):
        spawn(ring, 14, episode_rngs(0, 1))
    assert spawn(ring, 6, episode_rngs(0, 5)).defender_pos.shape == (5, 6, 2)  # 6 fit on it
    with pytest.raises(ValueError, match=r"attacker\.spawn_margin"):  # the band cannot hold the body
        load_config(LAB, overrides=["attacker.spawn_margin=0.12"])
