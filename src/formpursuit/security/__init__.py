"""Message authentication for the team's messages, the key files it reads, and the counters of what a
receiver accepted and dropped (docs/security.md).  Standard library only, so every layer can use it."""
