"""Deterministic, sharded, resumable split generation (``scod-bench generate``).

Tuple *i* of a split is a pure function of (version, split, i) (``splits.plan_tuple``):
its scene, its target outcome and the seeds of its attempts; ``rows.make_row`` makes it.
Shard *j* holds indices [j*S, (j+1)*S); a shard file exists only once complete.
Until then every finished row is kept in ``DIR/.rows/<index>.json`` (``RowCache``),
so a killed run resumes with the tuples it had not finished yet, and writes the
same bytes as an uninterrupted run.
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import json
import math
import multiprocessing as mp
import multiprocessing.pool
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from scod_bench.core.errors import ScodError
from scod_bench.core.numerics import is_pinned, pinned_children
from scod_bench.core.versions import mesa_version
from scod_bench.data.manifest import safe_member, verify_file
from scod_bench.data.split_format import DATA_DIR, MANIFEST, ShardError, read_shard, shard_name, shard_rows

from .rows import make_row
from .splits import SplitSpec


@dataclass(frozen=True)
class GenerateRequest:
    spec: SplitSpec
    size_name: str
    n_tuples: int
    out: Path
    workers: int = 1  # processes (local) or tuples at once (ray; 0: every CPU of the cluster)
    shard: tuple[int, int] = (0, 1)  # (I, N): this run makes shards j with j % N == I
    shard_size: int | None = None  # overrides the spec (changes the file layout)
    record_mcap: bool = False  # write DIR/mcap/<index>.mcap per SC-experiment
    engine: str = "local"  # local (a process pool on this machine) | ray (ray_engine.RayEngine)
    address: str | None = None  # --engine ray: an existing cluster's address (None: a local Ray instance)

    @property
    def rows_per_shard(self) -> int:
        return self.shard_size or self.spec.shard_size

    @property
    def n_shards(self) -> int:
        return math.ceil(self.n_tuples / self.rows_per_shard)


# --- workers -------------------------------------------------------------------------

RECYCLE_TUPLES = 400
"""Tuples a worker makes for a randomized split before it is replaced by a fresh process."""


def _make_row_task(args) -> dict:
    """A pool worker's row; refuses to make one outside the pinned numeric environment."""
    if not is_pinned():
        raise ScodError("a generation worker started without the pinned numeric environment "
                        "(scod_bench.core.numerics.PINS); start workers through generate_split")
    return make_row(*args)


class RowCache:
    """Finished rows of incomplete shards: ``DIR/.rows/<index, 6 digits>.json`` (bytes as base64),
    each written to a temporary name and renamed; dropped once their shard is written."""

    def __init__(self, out: Path):
        self.dir = out / ".rows"

    def _path(self, index: int) -> Path:
        return self.dir / f"{index:06d}.json"

    def has(self, index: int) -> bool:
        return self._path(index).is_file()

    def save(self, index: int, row: dict) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / f".{index:06d}.{os.getpid()}.tmp"
        tmp.write_text(json.dumps(row, default=_encode_bytes))
        os.replace(tmp, self._path(index))

    def load(self, index: int) -> dict:
        return json.loads(self._path(index).read_text(), object_hook=_decode_bytes)

    def drop(self, indices: range) -> None:
        for k in indices:
            self._path(k).unlink(missing_ok=True)
        if self.dir.is_dir() and not any(self.dir.iterdir()):
            self.dir.rmdir()


def _encode_bytes(obj):
    if isinstance(obj, bytes):
        return {"__b64__": base64.b64encode(obj).decode("ascii")}
    raise TypeError(f"row value of type {type(obj).__name__} is not JSON-serialisable")


def _decode_bytes(d: dict):
    return base64.b64decode(d["__b64__"]) if set(d) == {"__b64__"} else d


def pending_shards(req: GenerateRequest) -> list[int]:
    i, n = req.shard
    mine = [j for j in range(req.n_shards) if j % n == i]
    return [j for j in mine if not (req.out / DATA_DIR / shard_name(req.spec.name, j, req.n_shards)).exists()]


def unreadable_shards(req: GenerateRequest) -> list[Path]:
    """Shards under their final names that Parquet cannot open (a copy cut short, a damaged footer): with
    no manifest to check them against, these are the ones to make again."""
    bad = []
    for j in range(req.n_shards):
        path = req.out / DATA_DIR / shard_name(req.spec.name, j, req.n_shards)
        if path.is_file():
            try:
                shard_rows(path)
            except ShardError:
                bad.append(path)
    return bad


def _check_layout(req: GenerateRequest) -> None:
    """Refuse to mix shard layouts (another size or shard size) in one directory."""
    data = req.out / DATA_DIR
    if not data.is_dir():
        return
    expected = {shard_name(req.spec.name, j, req.n_shards) for j in range(req.n_shards)}
    foreign = [p.name for p in data.glob("*.parquet") if p.name not in expected]
    if foreign:
        raise ScodError(f"{req.out} holds shards of another size or split ({foreign[0]}); use another --out")


def _shard_range(req: GenerateRequest, j: int) -> range:
    return range(j * req.rows_per_shard, min((j + 1) * req.rows_per_shard, req.n_tuples))


def previous_manifest(req: GenerateRequest) -> dict | None:
    """The manifest already in ``req.out`` if it describes this request's split and layout, else None."""
    try:
        m = json.loads((req.out / MANIFEST).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    paths = [f"data/{shard_name(req.spec.name, j, req.n_shards)}" for j in range(req.n_shards)]
    same = (m.get("version"), m.get("split"), m.get("size")) == (req.spec.data_version, req.spec.name, req.n_tuples)
    return m if same and [e.get("path") for e in m.get("files", [])] == paths else None


def stale_files(out: Path, manifest: dict) -> list[Path]:
    """Files ``manifest`` lists in ``out`` that exist but no longer match it (bytes or sha256)."""
    listed = [(safe_member(out, e["path"]), e) for e in manifest.get("files", [])]
    return [p for p, e in listed if p.is_file() and verify_file(p, e) is not None]


def manifest_holds(out: Path, manifest: dict) -> bool:
    """Every file ``manifest`` lists is in ``out`` and matches it."""
    listed = [(safe_member(out, e["path"]), e) for e in manifest.get("files", [])]
    return bool(listed) and all(p.is_file() and verify_file(p, e) is None for p, e in listed)


def generate_split(req: GenerateRequest, progress: bool = True) -> dict:
    """Generate the missing shards of ``req``; write manifest and card once all exist.

    Tuples are independent (fresh scene each), so workers take indices in order and the
    main process writes each shard as soon as its rows are in. When ``req.out`` already
    has this split's manifest, every shard it lists is re-hashed first and one that no
    longer matches is deleted and generated again (``"repaired"`` in the result); without one, so is a
    shard that Parquet cannot open.
    """
    i, n = req.shard
    if not (0 <= i < n):
        raise ScodError(f"--shard {i}/{n}: need 0 <= I < N")
    if req.workers < (0 if req.engine == "ray" else 1):  # ray: 0 = every CPU of the cluster
        raise ScodError("--workers must be >= 1")
    _check_layout(req)
    previous = previous_manifest(req)
    repaired = stale_files(req.out, previous) if previous else unreadable_shards(req)
    for p in repaired:
        p.unlink()
    todo = pending_shards(req)
    cache = RowCache(req.out)
    cached = {k for j in todo for k in _shard_range(req, j) if cache.has(k)}
    indices = [k for j in todo for k in _shard_range(req, j) if k not in cached]
    mcap_dir = req.out / "mcap" if req.record_mcap else None
    with _pinned_workers(req):
        return _write_shards(req, previous, repaired, todo, cache, cached, indices, mcap_dir, progress)


@contextlib.contextmanager
def _pinned_workers(req: GenerateRequest):
    """Worker processes started in the block (local pools; Ray reads ``numerics.pinned_environ``
    itself) get the pinned numeric environment; a pinned process needs nothing."""
    if req.engine != "local" or is_pinned():
        yield
        return
    with pinned_children():
        yield


def _write_shards(req: GenerateRequest, previous: dict | None, repaired: list[Path], todo: list[int],
                  cache: RowCache, cached: set[int], indices: list[int], mcap_dir: Path | None,
                  progress: bool) -> dict:
    from tqdm import tqdm

    from .dataset_writer import write_shard

    rows_iter, close = _row_source(req, indices, mcap_dir)
    bar = tqdm(total=len(indices) + len(cached), initial=len(cached), unit="tuple", desc=req.spec.dataset_id,
               disable=not progress, file=sys.stderr)
    ok = False
    try:
        for j in todo:
            rows = []
            for k in _shard_range(req, j):
                if k in cached:
                    rows.append(cache.load(k))
                    continue
                row = next(rows_iter)
                cache.save(k, row)
                rows.append(row)
                bar.update(1)
            write_shard(rows, req.out / DATA_DIR / shard_name(req.spec.name, j, req.n_shards))
            cache.drop(_shard_range(req, j))
        ok = True
    finally:
        close(ok)
        bar.close()
    untouched = previous is not None and not (repaired or indices or cached)  # every shard re-hashed above
    return dict(finalize(req, previous, verified=untouched), generated=len(indices), reused_rows=len(cached),
                repaired=[str(p) for p in repaired])


def _row_source(req: GenerateRequest, indices: list[int], mcap_dir: Path | None):
    """(rows of ``indices`` in order, a function that stops their workers) for the request's engine."""
    if not indices:
        return iter(()), lambda ok: None
    randomized = req.spec.randomization is not None
    # A randomized scene leaves ~3 MB behind in SAPIEN/ManiSkill per rebuild (measured on train-dr: 1.24 GB
    # resident after 12 tuples, 1.97 GB after 250), so its workers are replaced every RECYCLE_TUPLES tuples.
    recycle = RECYCLE_TUPLES if randomized else None
    if req.engine == "ray":
        from .ray_engine import RayEngine, ray_rows

        rows, stop = ray_rows(req.spec, indices, RayEngine(req.address, req.workers or None), mcap_dir, recycle)
        return rows, lambda ok: stop()
    if req.engine != "local":
        raise ScodError(f"unknown engine '{req.engine}': use local or ray")

    if req.workers > 1 or randomized or not is_pinned():
        pool, reuse = _worker_pool(min(req.workers, len(indices)), recycle)

        def close(ok: bool) -> None:
            if ok and reuse:
                return
            if reuse:
                _POOLS.pop(min(req.workers, len(indices)), None)
            pool.terminate()

        return pool.imap(_make_row_task, [(req.spec, k, mcap_dir) for k in indices]), close
    return (make_row(req.spec, k, mcap_dir) for k in indices), lambda ok: None


_POOLS: dict[int, mp.pool.Pool] = {}
"""Pools of pinned worker processes kept for the next call (keyed by width), so that a process
that generates many small splits (tests, the demo) starts its simulator sessions once."""


def _worker_pool(n: int, recycle: int | None) -> tuple[mp.pool.Pool, bool]:
    """(a spawn pool of ``n`` workers, whether it is kept for reuse). Call inside ``_pinned_workers``.
    Pools whose workers are recycled are not kept: their replacements must start pinned too."""
    if recycle is None and n in _POOLS:
        return _POOLS[n], True
    pool = mp.get_context("spawn").Pool(n, maxtasksperchild=recycle)
    if recycle is None:
        _POOLS[n] = pool
    return pool, recycle is None


@atexit.register
def _close_pools() -> None:
    for pool in _POOLS.values():
        pool.terminate()
    _POOLS.clear()


def finalize(req: GenerateRequest, previous: dict | None = None, verified: bool = False) -> dict:
    """Manifest + card if every shard of the split exists; else report what is missing.

    A ``previous`` manifest that still matches every file is kept as it is (creation date
    and sha256 unchanged, so results that name it stay valid); ``verified`` says the files
    were just checked against it, so they are not hashed again.
    """
    from .dataset_writer import outcome_counts, write_card, write_manifest

    files = [req.out / DATA_DIR / shard_name(req.spec.name, j, req.n_shards) for j in range(req.n_shards)]
    missing = [p.name for p in files if not p.exists()]
    if missing:
        return {"complete": False, "missing": missing}
    if previous is not None and (verified or manifest_holds(req.out, previous)):
        if not (req.out / "README.md").is_file():
            write_card(req.out, req.spec, req.n_tuples, previous["outcome_counts"])
        return {"complete": True, "files": [str(p) for p in files], "manifest_kept": True}
    info = _info_from_shard(files[0])

    renderer = {"device": info.get("renderer"), "mesa": mesa_version()}
    counts = outcome_counts(files)
    write_manifest(req.out, req.spec, req.size_name, req.n_tuples, files, counts, renderer, info.get("software", {}),
                   engine={"name": req.engine, "workers": req.workers})
    write_card(req.out, req.spec, req.n_tuples, counts)
    return {"complete": True, "files": [str(p) for p in files], "manifest_kept": False}


def _info_from_shard(path: Path) -> dict:
    sw = json.loads(read_shard(path, ["software"]).column("software")[0].as_py())
    return {"software": {k: v for k, v in sw.items() if k != "renderer"}, "renderer": sw.get("renderer")}
