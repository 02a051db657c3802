"""Data-loading throughput of the PyTorch adapter next to a raw Parquet read of the same files.

Usage: python bench/bench_data.py SPLIT_DIR [--repeats N] [--shards K]

raw read   : pyarrow reads the four image columns of every row (bytes only, no decoding)
raw decode : the same plus OpenCV decoding of the four PNGs per row (the adapter's floor)
adapter    : scod_bench.data.torch_dataset.SCODDataset, item by item (decoded tensors)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq

from scod_bench.data.torch_dataset import SCODDataset

IMAGES = ["obs1", "obs2", "mask1", "mask2"]


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("split", type=Path, help="split directory holding data/*.parquet")
    p.add_argument("--repeats", type=int, default=3, help="passes over the rows per method (default 3)")
    p.add_argument("--shards", type=int, default=0,
                   help="time only the first K shards (0 = all; the adapter still indexes the whole split)")
    return p.parse_args()


def main() -> None:
    args = parse_args()
    split, repeats = args.split, args.repeats
    files = sorted((split / "data").glob("*.parquet"))
    if not files:
        raise SystemExit(f"{split} has no data/*.parquet; generate or download the split first")
    if args.shards:
        files = files[: args.shards]
    n = sum(pq.ParquetFile(str(f)).metadata.num_rows for f in files)

    for f in files:  # warm-up: page cache
        pq.read_table(str(f), columns=IMAGES)
    t0 = time.perf_counter()
    for _ in range(repeats):
        tables = [pq.read_table(str(f), columns=IMAGES) for f in files]
        total = sum(len(v["bytes"]) for t in tables for c in IMAGES for v in t.column(c).to_pylist())
    raw = time.perf_counter() - t0

    t0 = time.perf_counter()
    for _ in range(repeats):
        for t in (pq.read_table(str(f), columns=IMAGES) for f in files):
            for c in IMAGES:
                for v in t.column(c).to_pylist():
                    cv2.imdecode(np.frombuffer(v["bytes"], np.uint8), cv2.IMREAD_UNCHANGED)
    raw_decode = time.perf_counter() - t0

    t0 = time.perf_counter()
    ds = SCODDataset(split)
    opened = time.perf_counter() - t0
    ds[0]  # warm-up: imports torch
    t0 = time.perf_counter()
    for _ in range(repeats):
        for i in range(n):
            ds[i]
    adapter = time.perf_counter() - t0

    rows = n * repeats
    print(f"{split}: {n} rows, {len(files)} file(s), {total / 1e6:.2f} MB of PNG per pass, {repeats} passes")
    print(f"raw read:    {rows / raw:9.1f} rows/s")
    print(f"raw decode:  {rows / raw_decode:9.1f} rows/s (4 PNG decodes per row)")
    print(f"adapter:     {rows / adapter:9.1f} decoded pairs/s ({adapter / raw_decode:.2f}x the raw decode time)")
    print(f"adapter opened the whole split ({len(ds)} rows) in {opened:.1f} s")


if __name__ == "__main__":
    main()
