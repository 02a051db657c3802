"""Shared fixtures: one real SAPIEN session per test module (CPU rendering)."""

from __future__ import annotations

import pytest

from scod_bench.sim.layout import SceneConfig, build_layout


@pytest.fixture(scope="session")
def default_layout():
    return build_layout(SceneConfig("apartment", 0))


@pytest.fixture(scope="session")
def session(default_layout):
    from scod_bench.sim.session import SimSession

    s = SimSession(default_layout)
    yield s
    s.close()
