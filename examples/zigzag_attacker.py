"""A user's own attacker strategy, loaded without changing formpursuit (docs/attackers.md):

    formpursuit evaluate --policy actor --attacker examples/zigzag_attacker.py:Zigzag \
        --set attacker.params.amplitude=50 --episodes 200

It runs for the protected disk weaving left and right of the straight line: its heading swings by
``amplitude`` degrees around the bearing to the disk with a period of ``period`` seconds, starting at a
random phase drawn from the episode's own generator (so it is the same episode in every batch and worker).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from formpursuit.world.strategy import AttackerStrategy, AttackerView


class Zigzag(AttackerStrategy):
    name = "zigzag"
    defaults: ClassVar[dict[str, float]] = {"amplitude": 35.0, "period": 3.0}

    def check(self) -> None:
        if self.params["period"] <= 0:
            raise ValueError("period must be > 0 s")

    def begin(self, batch: int, n: int) -> None:
        super().begin(batch, n)
        self.phase = np.zeros(batch)  # per-episode memory: one row per episode of the batch

    def on_restart(self, rows: np.ndarray) -> None:
        self.phase[rows] = self.draw(rows, lambda g: g.uniform(0.0, 2.0 * np.pi))

    def act(self, view: AttackerView) -> np.ndarray:
        to_disk = np.arctan2(-view.position[:, 1], -view.position[:, 0])
        swing = np.radians(self.params["amplitude"]) * np.sin(
            2.0 * np.pi * view.time_s / self.params["period"] + self.phase[view.episode])
        heading = to_disk + swing
        return self.toward(np.stack([np.cos(heading), np.sin(heading)], axis=-1))
