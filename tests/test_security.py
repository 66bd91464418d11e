"""Key files, message codes, replay and freshness (formpursuit.security), and the trust rules a defender
applies to authenticated teammates (formpursuit.robot.trust, W-MSR in world.control)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from formpursuit.robot.agent import V_DES_FACTOR, DefenderAgent
from formpursuit.robot.trust import NeighbourTable, PeerBounds, stamp_is_plausible
from formpursuit.security.auth import Drop, Freshness, MessageCounter, Signer, TrustCounters, Verifier
from formpursuit.security.keys import KeyFileError, add_keys, fingerprint, init_keys, load_keyring
from formpursuit.settings.config import load_config
from formpursuit.world.control import (
    NEGOTIATION_BOUND_FACTOR,
    comm_graph,
    negotiation_for,
    negotiation_term,
    resilient_negotiation_for,
    resilient_negotiation_term,
    trimmed_mask,
)


# ------------------------------------------------------------------------------------------------ keys
def test_keys_are_private_files_and_load_back(tmp_path: Path) -> None:
    d = tmp_path / "keys"
    paths = init_keys(d, ["d0", "d1", "sim"])
    assert [p.name for p in paths] == ["d0.key", "d1.key", "sim.key"]
    assert stat.S_IMODE(d.stat().st_mode) == 0o700
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in paths)
    ring = load_keyring(d)
    assert list(ring) == ["d0", "d1", "sim"] and len({ring.get(n) for n in ring}) == 3
    assert all(fingerprint(ring.get(n) or b"") not in (p.read_text() for p in paths) for n in ring)
    assert "d0=" in repr(ring) and (ring.get("d0") or b"").hex() not in repr(ring)  # repr hides secrets
    add_keys(d, ["ref"])
    assert "ref" in load_keyring(d)
    with pytest.raises(KeyFileError, match="exists"):
        add_keys(d, ["d0"])
    with pytest.raises(KeyFileError, match="no key for d9"):
        load_keyring(d, ["d0", "d9"])


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o660])
def test_a_key_readable_by_others_is_refused(tmp_path: Path, mode: int) -> None:
    d = tmp_path / "keys"
    (path,) = init_keys(d, ["d0"])
    os.chmod(path, mode)
    with pytest.raises(KeyFileError, match="chmod 600"):
        load_keyring(d)
    os.chmod(path, 0o600)
    os.chmod(d, 0o755)
    with pytest.raises(KeyFileError, match="chmod 700"):
        load_keyring(d)


@pytest.mark.parametrize("text", ["", "zz" * 32, "ab" * 31, "ab" * 33])
def test_a_malformed_key_is_refused(tmp_path: Path, text: str) -> None:
    d = tmp_path / "keys"
    (path,) = init_keys(d, ["d0"])
    path.write_text(text)
    with pytest.raises(KeyFileError, match="hex digits"):
        load_keyring(d)


@pytest.mark.parametrize("name", ["", "0d", "d-1", "a/b", "x" * 65, "../d0"])
def test_key_names_are_name_tokens(tmp_path: Path, name: str) -> None:
    with pytest.raises(KeyFileError, match="key name"):
        init_keys(tmp_path / "k", [name])


# ------------------------------------------------------------------------------------------------ codes
KEY, OTHER = bytes(range(32)), bytes(range(1, 33))


def _verifier(counters: TrustCounters | None = None) -> Verifier:
    from formpursuit.security.keys import KeyRing

    return Verifier(KeyRing({"d1": KEY, "d2": OTHER}), Freshness(0.5, 0.2), counters)


def test_verifier_accepts_exactly_the_signed_fresh_new_messages() -> None:
    signer = Signer("d1", KEY, MessageCounter(clock_us=100.0))
    v = _verifier()
    body = b"payload"
    c1, mac1 = signer.sign("shape", 2, 10.0, body)
    assert v.verify("shape", 2, "d1", c1, 10.0, body, mac1, now=10.1) is None
    assert v.verify("shape", 2, "d1", c1, 10.0, body, mac1, now=10.1) is Drop.REPLAY  # the same again
    c2, mac2 = signer.sign("shape", 2, 10.2, body)
    assert c2 > c1
    assert v.verify("shape", 2, "d1", c2, 10.2, b"payloaD", mac2, now=10.3) is Drop.BAD_MAC  # content
    assert v.verify("shape", 2, "d2", c2, 10.2, body, mac2, now=10.3) is Drop.BAD_MAC  # another sender
    assert v.verify("status", 2, "d1", c2, 10.2, body, mac2, now=10.3) is Drop.BAD_MAC  # another kind
    assert v.verify("shape", 2, "d1", c2 + 1, 10.2, body, mac2, now=10.3) is Drop.BAD_MAC  # counter
    assert v.verify("shape", 2, "d1", c2, 10.3, body, mac2, now=10.3) is Drop.BAD_MAC  # stamp
    assert v.verify("shape", 2, "d9", c2, 10.2, body, mac2, now=10.3) is Drop.UNKNOWN_KEY
    assert v.verify("shape", 2, "d1", c2, 10.2, body, bytes(32), now=10.3) is Drop.UNSIGNED
    assert v.verify("shape", 2, "d1", c2, 10.2, body, mac2, now=10.3) is None  # forgeries moved nothing
    d = v.counters.dropped
    assert (d[Drop.REPLAY], d[Drop.BAD_MAC], d[Drop.UNKNOWN_KEY], d[Drop.UNSIGNED]) == (1, 5, 1, 1)
    assert v.counters.accepted["d1"] == 2


def test_a_future_stamp_is_dropped_and_never_silences_the_sender() -> None:
    signer = Signer("d1", KEY, MessageCounter(clock_us=0.0))
    v = _verifier()
    c, mac = signer.sign("shape", 2, 1e6, b"")
    assert v.verify("shape", 2, "d1", c, 1e6, b"", mac, now=5.0) is Drop.FUTURE
    assert v.counters.clock_offset["d1"] == 5.0 - 1e6  # the offset is measured and kept per sender
    table = NeighbourTable()
    for t in (5.0, 5.1, 5.2):  # the sender's next honest messages get through and are used
        c, mac = signer.sign("shape", 2, t, b"")
        assert v.verify("shape", 2, "d1", c, t, b"", mac, now=t + 0.01) is None
        assert table.offer(1, t, [0.0, 0.0], [0.0] * 5)
    assert table.alive(5.25, 0.5) == [1]
    c, mac = signer.sign("shape", 2, 4.0, b"")
    assert v.verify("shape", 2, "d1", c, 4.0, b"", mac, now=5.3) is Drop.STALE
    assert not stamp_is_plausible(5.6, 5.3, 0.2) and stamp_is_plausible(5.45, 5.3, 0.2)


def test_a_restarted_sender_is_not_a_replay() -> None:
    v = _verifier()
    first = Signer("d1", KEY, MessageCounter(clock_us=1_000.0))
    for _ in range(50):
        c, mac = first.sign("shape", 2, 1.0, b"")
        assert v.verify("shape", 2, "d1", c, 1.0, b"", mac, now=1.0) is None
    later = Signer("d1", KEY, MessageCounter(clock_us=2_000.0))  # the robot restarted 1 ms later
    c, mac = later.sign("shape", 2, 1.0, b"")
    assert v.verify("shape", 2, "d1", c, 1.0, b"", mac, now=1.0) is None


def test_without_keys_only_freshness_applies() -> None:
    v = Verifier(None, Freshness(0.5, 0.2))
    assert not v.required
    assert v.verify("shape", 2, "d1", 0, 1.0, b"", b"", now=1.0) is None
    assert v.verify("shape", 2, "d1", 0, 1.0, b"", b"", now=1.0) is None  # no counters without keys
    assert v.verify("shape", 2, "d1", 0, 2.0, b"", b"", now=1.0) is Drop.FUTURE


# ------------------------------------------------------------------------------------------------ bounds
@pytest.fixture(scope="module")
def cfg():  # type: ignore[no-untyped-def]
    return load_config()


def test_peer_bounds_keep_honest_and_drop_impossible_broadcasts(cfg) -> None:  # type: ignore[no-untyped-def]
    b = PeerBounds.from_config(cfg)
    ok = [1.0, 2.0, 0.5, 1.5, -1.0]
    assert b.check([0.0, 0.0], ok) is None
    bad = {"centre": [1e300, 0.0, 0.5, 1.5, 0.0], "phi": [0.0, 0.0, 4.0, 1.5, 0.0],
           "zeta": [0.0, 0.0, 0.0, 1e298, 0.0], "beta": [0.0, 0.0, 0.0, 1.5, -7.0],
           "nan": [0.0, float("nan"), 0.0, 1.5, 0.0]}
    for theta in bad.values():
        assert b.check([0.0, 0.0], theta) is Drop.OUT_OF_BOUNDS
    assert b.check([1.7e308, 0.0], ok) is Drop.OUT_OF_BOUNDS
    assert b.check([0.0, 0.0], ok, mocap=[0.4, 0.0]) is None
    assert b.check([0.0, 0.0], ok, mocap=[3.0, 0.0]) is Drop.MOCAP_MISMATCH  # claims to be elsewhere
    assert b.check([0.0, 0.0], ok, mocap=[3.0, 0.0], mocap_dt=2.0) is None  # it could have moved so far


# ------------------------------------------------------------------------------------------------ W-MSR
def test_trimming_with_f_zero_is_eq3_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(2, 11))
        theta = rng.normal(size=(4, n, 5)) * [3.0, 3.0, 2.0, 1.0, 2.0]
        adj = comm_graph(rng.uniform(-4, 4, size=(4, n, 2)), 4.0)
        # exact: the same products (mask or adj times the wrapped differences) and the same numpy sum
        assert np.array_equal(resilient_negotiation_term(theta, adj, 1.5, 0),
                              negotiation_term(theta, adj, 1.5))
        assert np.array_equal(resilient_negotiation_for(theta[0, 0], theta[0, 1:], 1.5, 0),
                              negotiation_for(theta[0, 0], theta[0, 1:], 1.5))


def test_trimming_drops_the_f_most_extreme_values_on_each_side() -> None:
    own = np.zeros(5)
    nb = np.array([[1.0] * 5, [2.0] * 5, [-1.0] * 5, [-3.0] * 5, [0.0] * 5, [5.0] * 5])
    team = np.concatenate([own[None], nb])
    star = np.zeros((7, 7), dtype=bool)
    star[0, 1:] = True
    keep = trimmed_mask(team, star, 1)[0, 1:, 0]
    assert keep.tolist() == [True, True, True, False, True, False]  # 5 (largest) and -3 (smallest) out
    keep2 = trimmed_mask(team, star, 2)[0, 1:, 0]
    assert keep2.tolist() == [True, False, False, False, True, False]
    # fewer than F values on a side: all of them go
    assert trimmed_mask(team, star, 5)[0, 1:, 0].tolist() == [False, False, False, False, True, False]


def test_one_adversarial_neighbour_cannot_move_the_estimate_beyond_the_honest_ones() -> None:
    rng = np.random.default_rng(4)
    for _ in range(200):
        own = rng.normal(size=5)
        honest = own + rng.normal(size=(4, 5)) * 0.3
        liar = rng.choice([-1.0, 1.0], size=5) * 10.0 ** rng.uniform(1, 6, size=5)
        for k in range(5):
            nb = np.insert(honest, k, liar, axis=0)
            term = resilient_negotiation_for(own, nb, 1.5, 1)
            diffs = honest - own
            diffs[:, 2] = (diffs[:, 2] + np.pi) % (2 * np.pi) - np.pi
            lo = 1.5 * np.minimum(diffs, 0).sum(axis=0)
            hi = 1.5 * np.maximum(diffs, 0).sum(axis=0)
            assert np.all(term >= lo - 1e-9) and np.all(term <= hi + 1e-9)


def test_the_tick_stays_finite_and_bounded_whatever_the_neighbours_say(cfg) -> None:  # type: ignore[no-untyped-def]
    from formpursuit.policies.registry import make_policy

    rng = np.random.default_rng(7)
    a_max = np.asarray(cfg.rates.a_max)
    for trim in (0, 1):
        agent = DefenderAgent(cfg, 6, 0, make_policy("schedule", cfg), [0.0, 0.0, 1.0, 1.5, 0.0], trim_f=trim,
                              bound_negotiation=True)
        agent.reset(rng)
        for _ in range(100):
            nbs = [(rng.uniform(-1, 1, size=2),
                    rng.choice([-1.0, 1.0], size=5) * 10.0 ** rng.uniform(0, 300, 5)) for _ in range(5)]
            res = agent.tick(rng.uniform(-2, 2, 2), [0.0, 0.0], [5.0, 8.0, -1.0, 0.0], nbs, 0.1, rng)
            for value in res:
                assert np.all(np.isfinite(value))
            assert np.all(np.abs(res.theta_dot) <= a_max * (1 + NEGOTIATION_BOUND_FACTOR) + 1e-9)
            assert np.hypot(*res.v_cmd) <= V_DES_FACTOR * cfg.defender.v_max + 1e-9


def test_the_json_hook_signs_and_verifies_any_kind() -> None:
    """The hook an e-stop codec uses: a code for one kind never verifies as another."""
    pytest.importorskip("std_msgs")
    from formpursuit.security.keys import KeyRing
    from formpursuit_msgs_py.json_payloads import sign_json_payload, verify_json_payload

    signer = Signer("ref", KEY)
    v = Verifier(KeyRing({"ref": KEY}), Freshness(1.0, 0.2))
    msg = sign_json_payload("estop", {"stop": True, "stamp": 3.0}, "ref", 3.0, signer)
    assert verify_json_payload("status", msg, 3.0, v, 3.1) is Drop.BAD_MAC
    assert verify_json_payload("estop", {**msg, "stop": False}, 3.0, v, 3.1) is Drop.BAD_MAC
    assert verify_json_payload("estop", msg, 3.0, v, 3.1) is None
    assert verify_json_payload("estop", msg, 3.0, v, 3.1) is Drop.REPLAY
