"""Shared fixtures: one real SAPIEN session per test module (CPU rendering)."""

from __future__ import annotations

import os
import tempfile

import pytest

# `datasets.load_dataset(DIR)` caches by directory and file names and can serve rows of an
# earlier directory with the same layout; every test session gets an empty cache.
os.environ["HF_DATASETS_CACHE"] = tempfile.mkdtemp(prefix="scod-hf-cache-")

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


@pytest.fixture(scope="session")
def generated_root(tmp_path_factory):
    """A source tree <root>/v1/mini/test-id/ with a freshly generated 4-tuple split (2 shards)."""
    from scod_bench.generation.generate import GenerateRequest, generate_split
    from scod_bench.generation.splits import load_spec

    root = tmp_path_factory.mktemp("generated")
    generate_split(GenerateRequest(load_spec("test-id"), "mini", 4, root / "v1" / "mini" / "test-id", shard_size=2),
                   progress=False)
    return root


@pytest.fixture(scope="session")
def generated_split(generated_root):
    return generated_root / "v1" / "mini" / "test-id"
