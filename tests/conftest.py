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


# --- the emulated-CPU run of tests/test_portability.py -----------------------------------------
# Minutes of emulation on one core: started as soon as the suite is collected, in a thread of its
# own (a qemu-x86_64 subprocess), so the rest of the suite runs beside it; the test waits for it.
NEHALEM_TEST = "test_portability.py::test_an_emulated_nehalem_cpu_makes_the_rows_of_the_release"
NEHALEM_ROWS = [2, 5]
"""test-id rows the emulated CPU makes (moved: the arm pushes objects)."""


def pytest_collection_finish(session):
    import shutil
    from concurrent.futures import ThreadPoolExecutor

    if not any(item.nodeid.endswith(NEHALEM_TEST) for item in session.items) or shutil.which("qemu-x86_64") is None:
        session.config._scod_nehalem = None
        return
    from bench_scripts import load_bench

    portability = load_bench("cpu_portability")
    work = tempfile.mkdtemp(prefix="scod-nehalem-")
    pool = ThreadPoolExecutor(max_workers=1)
    from pathlib import Path

    rows = NEHALEM_ROWS
    session.config._scod_nehalem = (pool.submit(portability.run_config, "nehalem", "test-id", rows, Path(work)), rows)
    pool.shutdown(wait=False)


@pytest.fixture(scope="session")
def nehalem_run(request):
    """(Future of the emulated-CPU run's result, its rows), or None where qemu-x86_64 is missing."""
    return getattr(request.config, "_scod_nehalem", None)
