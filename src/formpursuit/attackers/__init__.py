"""Attacker strategies beyond the paper's eq. 1: the suite (:mod:`.suite`), names and the loader of a user's
own (:mod:`.registry`).  The interface is :mod:`formpursuit.world.strategy` (docs/attackers.md)."""
