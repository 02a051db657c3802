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
# Minutes of emulation on one core (a qemu-x86_64 subprocess). In one process (plain `pytest`) it is
# started in a thread of its own as soon as the suite is collected, so the rest of the suite runs
# beside it, and the test waits for it. Under pytest-xdist (`make test` runs `-n 2`) every worker
# collects the suite, so none starts it early: the test moves to the front of the collection, the
# worker that draws it runs the emulation, and the other worker runs the rest meanwhile.
NEHALEM_TEST = "test_portability.py::test_an_emulated_nehalem_cpu_makes_the_rows_of_the_release"
NEHALEM_ROWS = [2, 5]
"""test-id rows the emulated CPU makes (moved: the arm pushes objects)."""


def _xdist_worker() -> bool:
    return bool(os.environ.get("PYTEST_XDIST_WORKER"))


def _start_nehalem_run():
    """(Future of the emulated-CPU run's result, its rows), the run started in a thread of its own."""
    from concurrent.futures import ThreadPoolExecutor
    from pathlib import Path

    from bench_scripts import load_bench

    portability = load_bench("cpu_portability")
    work = tempfile.mkdtemp(prefix="scod-nehalem-")
    pool = ThreadPoolExecutor(max_workers=1)
    future = pool.submit(portability.run_config, "nehalem", "test-id", NEHALEM_ROWS, Path(work))
    pool.shutdown(wait=False)
    return future, NEHALEM_ROWS


def pytest_collection_modifyitems(session, config, items):
    if _xdist_worker():  # the same order in every worker: the longest test is drawn first
        items.sort(key=lambda item: not item.nodeid.endswith(NEHALEM_TEST))


def pytest_collection_finish(session):
    import shutil

    if not any(item.nodeid.endswith(NEHALEM_TEST) for item in session.items) or shutil.which("qemu-x86_64") is None:
        session.config._scod_nehalem = None
    elif _xdist_worker():
        session.config._scod_nehalem = _start_nehalem_run  # started by the worker that runs the test
    else:
        session.config._scod_nehalem = _start_nehalem_run()


@pytest.fixture(scope="session")
def nehalem_run(request):
    """(Future of the emulated-CPU run's result, its rows), or None where qemu-x86_64 is missing."""
    run = getattr(request.config, "_scod_nehalem", None)
    return run() if callable(run) else run
