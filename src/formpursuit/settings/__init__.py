"""Configuration and units: the typed configuration, its files and scenarios, and the characteristic units
in which worlds of different sizes are compared (``docs/scaling.md``).  Imports nothing else of the core."""
