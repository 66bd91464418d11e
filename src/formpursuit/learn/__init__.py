"""Imitation learning (needs torch): the structured model and actor networks (``nets``), replay buffers, and
the training loop.  Depends on everything below it; nothing below depends on it."""
