"""Shared fixtures (the paper configuration, loaded once per test session) and the test tiers.

Tiers: ``./run.sh test`` runs every test not marked ``slow`` (the fast tier: every module, the oracles, one
full launcher episode); ``./run.sh test --all`` adds the ``slow`` ones (long statistical runs and the
other multi-process ROS 2 episodes); CI runs both. Under pytest-xdist (``-n``) the tests that start ROS 2
processes go to one worker, one at a time (``--dist loadgroup``): two launcher episodes side by side on a
2-core machine would only make each other late, while the core's tests fill the other worker.
"""

from __future__ import annotations

import pytest

from formpursuit.settings.config import Config, load_config


@pytest.fixture(scope="session")
def cfg() -> Config:
    return load_config()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("ros") is not None:
            item.add_marker(pytest.mark.xdist_group("ros"))
