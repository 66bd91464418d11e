"""Imitation learning (needs torch): the structured model and actor networks (``nets``), replay buffers
(``buffers``), and the training loop split by job: episode seed streams (``seeds``), groups and the samples
they collect (``collect``), validation and selection (``validate``), the loss log and Fig. 4 (``losses``),
and the loop with its checkpoints and export (``trainer``).  Depends on everything below it; nothing below
depends on it."""
