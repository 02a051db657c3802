"""PyTorch ``Dataset`` over a split directory (needs the ``[train]`` extra; no simulator).

Rows are read by index from memory-mapped Parquet shards and only the four PNGs
of the requested row are decoded, so random access costs one row, not a column.

Each item is a dict:
  ``obs1``, ``obs2``: float32 tensors 3 x H x W, RGB scaled to [0, 1];
  ``masks``: float32 tensor 2 x H x W (mask1, mask2), values 0 or 1;
  ``outcome``: int64 tensor () (0 identical, 1 different, 2 moved);
  ``id``: str.
"""

from __future__ import annotations

from bisect import bisect_right
from pathlib import Path

import numpy as np

from scod_bench.core.errors import ScodError
from scod_bench.core.png import decode_mask, decode_rgb

from .manifest import read_manifest, split_files
from .split_format import DATA_DIR, MANIFEST, read_shard

COLUMNS = ["id", "obs1", "obs2", "mask1", "mask2", "outcome"]


class SCODDataset:
    """``torch.utils.data.Dataset``-compatible view of ``DIR/data/*.parquet``."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        if not (self.directory / MANIFEST).is_file() and not any((self.directory / DATA_DIR).glob("*.parquet")):
            raise ScodError(f"{self.directory} has no data/*.parquet; generate or download the split first")
        files = sorted(split_files(self.directory, read_manifest(self.directory)))  # inside the split, all listed
        tables = [read_shard(f, COLUMNS, memory_map=True) for f in files]
        # one contiguous array per column and file: row access is then a scalar lookup
        self._columns = [{c: t.column(c).combine_chunks() for c in COLUMNS} for t in tables]
        self._starts = np.cumsum([0] + [t.num_rows for t in tables]).tolist()

    def __len__(self) -> int:
        return self._starts[-1]

    @property
    def outcomes(self):
        """int64 array (len,) of every row's outcome, read from the column (no image decoded)."""
        return np.concatenate([c["outcome"].to_numpy() for c in self._columns]).astype(np.int64)

    def __getitem__(self, index: int) -> dict:
        import torch

        if index < 0:
            index += len(self)
        if not 0 <= index < len(self):
            raise IndexError(index)
        k = bisect_right(self._starts, index) - 1
        cols, r = self._columns[k], index - self._starts[k]

        def png(c: str) -> bytes:
            return cols[c].field("bytes")[r].as_py()

        obs = [torch.from_numpy(decode_rgb(png(c))).permute(2, 0, 1).float().div_(255.0) for c in ("obs1", "obs2")]
        masks = np.stack([decode_mask(png("mask1")), decode_mask(png("mask2"))])
        return {"obs1": obs[0], "obs2": obs[1], "masks": torch.from_numpy(masks.astype(np.float32)),
                "outcome": torch.tensor(cols["outcome"][r].as_py(), dtype=torch.int64), "id": cols["id"][r].as_py()}
