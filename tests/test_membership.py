"""Live membership (formpursuit.robot.membership): who is in the team, the slots, agreement."""

from __future__ import annotations

import numpy as np

from formpursuit.robot.membership import Membership


def test_everyone_counts_until_the_grace_period_then_only_those_heard() -> None:
    m = Membership(range(4), own=1, timeout=1.0, rejoin_s=0.5)
    assert m.view(0.0).n == 4  # not started: the configured team
    m.start(0.0)
    for t in np.arange(0.0, 2.0, 0.1):
        m.heard(0, t)
        m.heard(2, t)  # 3 never speaks
    v = m.view(2.0)
    assert v.members == (0, 1, 2) and v.n == 3 and v.slot == 1
    assert m.changes == [(2.0, (0, 1, 2))]


def test_a_silent_member_leaves_and_rejoins_after_the_hold() -> None:
    m = Membership(range(3), own=0, timeout=1.0, rejoin_s=0.5)
    m.start(0.0)
    for k in range(30):  # 2 is last heard at 1.4 s
        m.heard(1, k / 10)
        if k <= 14:
            m.heard(2, k / 10)
        assert m.view(k / 10).n == (3 if k <= 24 else 2), k
    for k in range(30, 40):  # 2 comes back at 3.0 s: re-admitted only after 0.5 s of being heard
        m.heard(1, k / 10)
        m.heard(2, k / 10)
        assert m.view(k / 10).n == (2 if k < 35 else 3), k


def test_members_that_hear_the_same_team_take_distinct_slots_under_loss() -> None:
    """Seeded 40 % independent loss on every link, 15 Hz broadcasts, defender 3 dies at 2 s: at every
    instant after each view settled, the survivors agree on the team and take distinct slots."""
    rng = np.random.default_rng(1)
    ids = range(6)
    views = {i: Membership(ids, own=i, timeout=1.0, rejoin_s=0.5) for i in ids}
    for m in views.values():
        m.start(0.0)
    disagreements = []
    for k in range(150):
        t = k / 15
        for sender in ids:
            if sender == 3 and t >= 2.0:
                continue
            for receiver in ids:
                if receiver != sender and rng.uniform() >= 0.4:
                    views[receiver].heard(sender, t)
        alive = [i for i in ids if not (i == 3 and t >= 2.0)]
        seen = {i: views[i].view(t) for i in alive}
        if len({v.members for v in seen.values()}) > 1:
            disagreements.append(t)
            continue
        slots = [v.slot for v in seen.values()]
        assert len(set(slots)) == len(slots)
        if t >= 3.1:
            assert next(iter(seen.values())).members == (0, 1, 2, 4, 5)
    # views differ only while the last receipt from 3 (which loss spreads by a few ticks) ages out
    assert all(2.0 + 1.0 - 0.5 <= t <= 2.0 + 1.0 + 0.1 for t in disagreements), disagreements
