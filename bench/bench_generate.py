"""Split generation throughput per engine and worker count, side by side in one run.

Usage: python bench/bench_generate.py [--split train] [--version v1] [--tuples N] [--runs local:1 local:2 ray:2]

Generates the first N tuples (default 40) of a v1 split into temporary
directories with each ENGINE:WORKERS run (``--engine local`` process pool, or
``--engine ray`` on a local Ray instance started for the run), checks the shards
are byte-identical across runs, and prints tuples/s and core-seconds per tuple
(wall clock x workers, including process or Ray start, scene rebuilds and the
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


def run(split: str, version: str, n: int, engine: str, workers: int, out: Path) -> float:
    req = GenerateRequest(load_spec(split, version), str(n), n, out, workers=workers, engine=engine)
    t = time.perf_counter()
    generate_split(req, progress=False)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="train")
    ap.add_argument("--version", default="v1", help="dataset version, e.g. v1+res256 (default: v1)")
    ap.add_argument("--tuples", type=int, default=40)
    ap.add_argument("--runs", nargs="+", default=["local:1", "local:2", "ray:2"],
                    help="ENGINE:WORKERS, ENGINE local or ray (default: local:1 local:2 ray:2)")
    args = ap.parse_args()
    shards = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in args.runs:
            engine, w = r.split(":")[0], int(r.split(":")[1])
            out = Path(tmp) / f"{engine}-{w}"
            dt = run(args.split, args.version, args.tuples, engine, w, out)
            shards[r] = [p.read_bytes() for p in sorted((out / "data").glob("*.parquet"))]
            print(f"{args.version} {args.split}: {args.tuples} tuples, --engine {engine} --workers {w}: {dt:.1f} s, "
                  f"{args.tuples / dt:.2f} tuples/s, {dt * w / args.tuples:.2f} core-s/tuple", flush=True)
    same = len({tuple(v) for v in shards.values()}) == 1
    print(f"shards byte-identical across runs: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
