"""Shared fixtures: the paper configuration, loaded once per test session."""

from __future__ import annotations

import pytest

from formpursuit.settings.config import Config, load_config


@pytest.fixture(scope="session")
def cfg() -> Config:
    return load_config()
