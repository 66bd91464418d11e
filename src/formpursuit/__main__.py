"""``python -m formpursuit``: the same command as the ``formpursuit`` console script."""

from __future__ import annotations

import sys

from formpursuit.cli import main

if __name__ == "__main__":
    sys.exit(main())
