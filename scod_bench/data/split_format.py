"""The on-disk format of a split directory, stated once: its layout, its file names and how a shard is read
(no simulator, no torch; pyarrow is imported where a shard is read)::

    DIR/manifest.json                          MANIFEST: files with bytes, sha256 and rows; counts; versions
    DIR/README.md                              CARD: the dataset card, YAML ``configs`` for ``datasets``
    DIR/data/<split>-NNNNN-of-NNNNN.parquet    DATA_DIR + shard_name(): the rows (columns: ``COLUMNS_DOC`` in
                                               ``generation/dataset_writer.py``, features embedded)

The writer is ``generation/dataset_writer.py`` (rows through ``datasets``, every file written to a temporary
name and renamed); the manifest's reader, which keeps every path inside ``DIR/data/`` and reads listed shards
only, is ``data/manifest.py``. Every module that reads a shard reads it through ``read_shard``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from scod_bench.core.errors import ScodError

MANIFEST = "manifest.json"
CARD = "README.md"
DATA_DIR = "data"
VERSION_NAME = re.compile(r"v[0-9]{1,4}(\+[a-z0-9][a-z0-9-]{0,31})?")
"""A dataset version as ``generate`` writes it: ``v1``, or a variant such as ``v1+res256``."""
SPLIT_NAME = re.compile(r"[a-z0-9][a-z0-9-]{0,63}")
"""A split's name (``test-id``): the stem of its spec file, its shards and its predictions file."""


def is_split_name(name: object) -> bool:
    """Whether ``name`` is a string of the form ``SPLIT_NAME`` (so safe as a file name stem)."""
    return isinstance(name, str) and SPLIT_NAME.fullmatch(name) is not None


class ShardError(ScodError):
    """A file that is not a readable shard of a split (cut short, damaged, foreign)."""


def shard_name(split: str, j: int, n: int) -> str:
    """File name of shard ``j`` of ``n`` of ``split`` (under ``DIR/data/``)."""
    return f"{split}-{j:05d}-of-{n:05d}.parquet"


def _unreadable(path: Path, exc: BaseException) -> ShardError:
    why = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
    return ShardError(f"{path} is not a readable split shard ({why}); download or generate the split again")


def read_shard(path: str | Path, columns: list[str] | None = None, memory_map: bool = False) -> Any:
    """``columns`` (None: all) of one shard as a ``pyarrow.Table``; ShardError if Parquet cannot read them."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(str(path), columns=columns, memory_map=memory_map)
    except (pa.ArrowException, OSError, KeyError) as exc:
        raise _unreadable(Path(path), exc) from None


def shard_rows(path: str | Path) -> int:
    """Number of rows of one shard, from its footer; ShardError if Parquet cannot open it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.ParquetFile(str(path)).metadata.num_rows
    except (pa.ArrowException, OSError) as exc:
        raise _unreadable(Path(path), exc) from None
