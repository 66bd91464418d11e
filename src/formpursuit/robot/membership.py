"""Live membership of the team, decided by each defender alone (no central node).

Each defender keeps, for every teammate id, when it last accepted an authenticated, in-bounds estimate
from it.  The team at time ``t`` is its own id plus every teammate heard within ``timeout`` [s]; before
the episode has run for ``timeout`` every configured id counts (nobody has had the time to be heard).
The formation then has ``n = len(team)`` slots and a defender's slot is the rank of its id among the
team's sorted ids, so two members that see the same team take different slots.

Why members agree: every defender hears every teammate's broadcast (the shape topics are not limited to
``r_com``; only negotiation is), so their views differ only (a) for up to ``timeout`` after a teammate
falls silent or returns, and (b) when one of them lost every message of a teammate for ``timeout``.  At 15
Hz and a 1 s timeout, (b) needs 15 losses in a row: 0.4^15 ~ 1e-6 per window at 40 % independent loss.
A returning teammate is re-admitted only after it was heard continuously (no gap above ``timeout``) for
``rejoin_s``, so a flickering link does not make the formation jump back and forth.  During a
disagreement two members may aim at one slot for at most about ``timeout``: the formation then re-forms.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class TeamView:
    """One defender's view: the member ids (sorted), its slot and the formation's size."""

    members: tuple[int, ...]
    slot: int

    @property
    def n(self) -> int:
        return len(self.members)


class Membership:
    """The live team as defender ``own`` sees it (module doc)."""

    def __init__(self, ids: Iterable[int], own: int, timeout: float = 1.0, rejoin_s: float = 0.5) -> None:
        self.ids = tuple(sorted(set(ids)))
        if own not in self.ids:
            raise ValueError(f"own id {own} is not one of the team's ids {self.ids}")
        if not (math.isfinite(timeout) and timeout > 0 and math.isfinite(rejoin_s) and rejoin_s >= 0):
            raise ValueError("timeout must be > 0 and rejoin_s >= 0")
        self.own, self.timeout, self.rejoin_s = own, float(timeout), float(rejoin_s)
        self.t_start: float | None = None
        self.last_heard: dict[int, float] = {}
        self.heard_since: dict[int, float] = {}
        self.members: set[int] = set(self.ids)
        self.changes: list[tuple[float, tuple[int, ...]]] = []
        """Every change of the team: ``(time, members)``."""

    def start(self, t: float) -> None:
        """The episode started at ``t`` (the grace period of ``timeout`` runs from here)."""
        if self.t_start is None:
            self.t_start = t

    def heard(self, sender: int, t: float) -> None:
        """An accepted estimate of ``sender`` at ``t`` (the receiver's clock)."""
        if sender not in self.ids or sender == self.own:
            return
        last = self.last_heard.get(sender)
        if last is None or t - last > self.timeout:
            self.heard_since[sender] = t
        self.last_heard[sender] = max(t, last or t)

    def view(self, now: float) -> TeamView:
        """The team at ``now`` (recording a change in :attr:`changes`)."""
        if self.t_start is not None and now - self.t_start >= self.timeout:
            members = {self.own}
            for j in self.ids:
                last = self.last_heard.get(j)
                if j == self.own or last is None or now - last > self.timeout:
                    continue
                if j in self.members or now - self.heard_since[j] >= self.rejoin_s:
                    members.add(j)
            if members != self.members:
                self.members = members
                self.changes.append((now, tuple(sorted(members))))
        ordered = tuple(sorted(self.members))
        return TeamView(ordered, ordered.index(self.own))


__all__ = ["Membership", "TeamView"]
