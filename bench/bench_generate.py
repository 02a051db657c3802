"""Split generation throughput at 1 and 2 workers, next to the single-session SC-experiment rate.

Usage: python bench/bench_generate.py [--split train] [--tuples N] [--workers 1 2]

Generates the first N tuples (default 40) of a v1 split into temporary
directories with each worker count, checks the shards are byte-identical, and
prints tuples/s (wall clock, including process start, scene rebuilds and the
rejection attempts of stratification).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scod_bench.generation.generate import GenerateRequest, generate_split  # noqa: E402
from scod_bench.generation.splits import load_spec  # noqa: E402


def run(split: str, n: int, workers: int, out: Path) -> float:
    req = GenerateRequest(load_spec(split), str(n), n, out, workers=workers)
    t = time.perf_counter()
    generate_split(req, progress=False)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="train")
    ap.add_argument("--tuples", type=int, default=40)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    shards = {}
    with tempfile.TemporaryDirectory() as tmp:
        for w in args.workers:
            out = Path(tmp) / f"w{w}"
            dt = run(args.split, args.tuples, w, out)
            shards[w] = [p.read_bytes() for p in sorted((out / "data").glob("*.parquet"))]
            print(f"{args.split}: {args.tuples} tuples with {w} worker(s): {dt:.1f} s, "
                  f"{args.tuples / dt:.2f} tuples/s", flush=True)
    same = len({tuple(v) for v in shards.values()}) == 1
    print(f"shards byte-identical across worker counts: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
