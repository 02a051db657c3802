"""``generate --engine ray``: the tuples of a split's pending shards as Ray tasks.

One Ray task makes one tuple (``rows.make_row``) in a Ray worker process; a worker keeps its
simulator session across the tasks it runs, as a local pool worker does (Ray reuses
worker processes). The driver collects rows in index order and writes each shard, its
row cache and the manifest exactly as the local engine does, so the bytes are the same;
only the manifest's ``engine`` and ``created`` fields differ.

Faults: a worker process that dies mid-tuple is replaced and its task run again by Ray
(``MAX_RETRIES``); tuples are pure functions of (version, split, index), so the retried
row is the same. A killed driver resumes from the finished shards and cached rows.

Cluster: ``address=None`` starts a local Ray instance with ``workers`` CPUs; otherwise the
driver joins an existing cluster (``ray start --head`` + ``ray start --address``), whose
nodes must have scod-bench with the ``sim`` extra installed and shared nothing else: rows
travel back to the driver through Ray's object store, MCAP logs as bytes with them.
"""

from __future__ import annotations

import collections
import os
import socket
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from scod_bench.core.errors import ScodError
from scod_bench.core.numerics import PINS, is_pinned, pinned_environ

from .splits import SplitSpec

MAX_RETRIES = 3
"""Times Ray runs a tuple's task again after its worker process died."""

IN_FLIGHT_PER_WORKER = 2
"""Tasks submitted ahead per worker, so no worker waits while the driver writes."""


@dataclass(frozen=True)
class RayEngine:
    """Where and how wide: ``address`` of an existing cluster (None: start a local one) and
    ``workers``, the tuples made at once (None with an address: the cluster's CPUs)."""

    address: str | None = None
    workers: int | None = None


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ScodError("--engine ray needs Ray: pip install 'scod-bench[cluster]' "
                        "(or use --engine local)") from None
    return ray


def _check_reachable(address: str | None, timeout_s: float = 10.0) -> None:
    """Fail fast on a HOST:PORT that nothing answers (Ray itself retries for minutes)."""
    if address is None or address == "auto" or address.startswith("ray://"):
        return
    host, _, port = address.rpartition(":")
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout_s).close()
    except ValueError:
        raise ScodError(f"--address {address}: expected HOST:PORT of a Ray head node, e.g. 10.0.0.5:6379") from None
    except OSError as e:
        raise ScodError(f"cannot join the Ray cluster at {address}: {e.strerror or e} (start one with "
                        "`ray start --head`, or leave out --address for a local one)") from None


def _pins() -> dict[str, str]:
    env = pinned_environ()
    return {k: env[k] for k in PINS}


def _row_task(spec: SplitSpec, index: int, record_mcap: bool) -> tuple[dict, bytes | None]:
    """Row ``index`` of ``spec`` and, with ``record_mcap``, its MCAP log's bytes (made on the worker)."""
    from .rows import make_row

    if not is_pinned():
        raise ScodError(f"Ray worker on {socket.gethostname()} did not start in the pinned numeric environment; "
                        "check that the cluster passes runtime_env env_vars to workers")

    if not record_mcap:
        return make_row(spec, index), None
    with tempfile.TemporaryDirectory(prefix="scod-mcap-") as tmp:
        row = make_row(spec, index, Path(tmp))
        log = Path(tmp) / f"{index:06d}.mcap"
        return row, (log.read_bytes() if log.is_file() else None)


def ray_rows(spec: SplitSpec, indices: list[int], engine: RayEngine, mcap_dir: Path | None,
             recycle_after: int | None) -> tuple[Iterator[dict], Callable[[], None]]:
    """(rows of ``indices`` in order, made by Ray tasks, a function that cancels what is left and
    shuts Ray down if this call started it). Joins or starts the cluster at once; MCAP logs are
    written into ``mcap_dir`` if given. ``recycle_after``: tuples a worker process makes before
    Ray replaces it (None: never)."""
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        _check_reachable(engine.address)
        try:
            ray.init(address=engine.address, num_cpus=engine.workers if engine.address is None else None,
                     include_dashboard=False, log_to_driver=False, configure_logging=False)
        except (ConnectionError, ValueError, RuntimeError) as e:
            raise ScodError(f"cannot join the Ray cluster at {engine.address}: {e} "
                            "(start one with `ray start --head`, or leave out --address)") from None
    width = engine.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, max_calls=recycle_after or 0)(_row_task)
    # Workers start in the pinned numeric environment (scod_bench.core.numerics): Ray execs a worker
    # process per runtime env with these variables set, so even start-up settings (glibc) hold.
    task = task.options(name="scod_bench_tuple", runtime_env={"env_vars": _pins()})
    flight: collections.deque = collections.deque()  # (index, ObjectRef), oldest first

    def rows() -> Iterator[dict]:
        todo = collections.deque(indices)
        record = mcap_dir is not None
        while todo or flight:
            while todo and len(flight) < width * IN_FLIGHT_PER_WORKER:
                k = todo.popleft()
                flight.append((k, task.remote(spec, k, record)))
            k, ref = flight.popleft()
            try:
                row, log = ray.get(ref)
            except ray.exceptions.RayTaskError as e:
                raise e.as_instanceof_cause() from None
            if log is not None:
                mcap_dir.mkdir(parents=True, exist_ok=True)
                tmp = mcap_dir / f".{k:06d}.mcap.tmp"
                tmp.write_bytes(log)
                os.replace(tmp, mcap_dir / f"{k:06d}.mcap")
            yield row

    def close() -> None:
        for _, ref in flight:
            ray.cancel(ref, force=True)
        flight.clear()
        if started:
            ray.shutdown()

    return rows(), close
