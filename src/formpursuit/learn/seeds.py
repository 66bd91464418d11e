"""Episode seed streams of a training run: which episodes training, its groups and its validation meet.

Why a module of its own: the seeds are the promise training makes to evaluation (``train --seed S`` never
meets the episodes that ``evaluate --seed S`` measures, nor the ones validation scores), and that promise is
easiest to check when the streams stand side by side with nothing else around them.  Collection, validation
and the trainer each take the seed they need from here, so none of them can drift onto another's stream; the
module needs numpy only.
"""

from __future__ import annotations

import numpy as np

TRAIN_STREAM = 0x7261696E
VALIDATION_STREAM = 0x76616C69
"""Mixed into the seed of training episodes, so ``train --seed S`` never meets the episodes that
``evaluate --seed S`` measures on."""


def training_episode_seed(seed: int) -> int:
    """Episode seed of training run ``seed``: a stream disjoint from evaluation's ``episode_rngs(seed)``."""
    return int(np.random.SeedSequence([seed, TRAIN_STREAM]).generate_state(1)[0])


def validation_episode_seed(seed: int) -> int:
    """Episode seed of training run ``seed``'s validation episodes (neither training's nor evaluation's)."""
    return int(np.random.SeedSequence([seed, VALIDATION_STREAM]).generate_state(1)[0])


def group_episode_seed(seed: int, group: int) -> int:
    """Episode seed of training group ``group`` (group 0 is :func:`training_episode_seed`)."""
    if group == 0:
        return training_episode_seed(seed)
    return int(np.random.SeedSequence([seed, TRAIN_STREAM, group]).generate_state(1)[0])
