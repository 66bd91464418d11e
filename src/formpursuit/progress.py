"""Progress bars for long runs: tqdm on stderr, counting finished episodes, off when stderr is no TTY.

Library code reports progress through a plain callback ``on_done(k)`` ("k more episodes finished"), so a
caller can share one bar across many evaluations (the ``table`` command) or pass none at all.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from tqdm import tqdm

ProgressCallback = Callable[[int], None]
"""Told how many more episodes have finished."""


def progress_wanted(progress: bool) -> bool:
    """Show a bar only if asked for and stderr is an interactive terminal (not a pipe, a file or CI)."""
    if not progress:
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # stderr replaced by an object without a usable isatty
        return False


def episode_bar(total: int, desc: str, progress: bool = True) -> tqdm:
    """A bar of ``total`` episodes on stderr; disabled unless :func:`progress_wanted`."""
    return tqdm(
        total=total,
        desc=desc,
        unit="ep",
        file=sys.stderr,
        disable=not progress_wanted(progress),
        leave=False,
    )
