"""Tuples per second against their simulator floor, per split kind, for two code trees in one run.

Usage: python bench/bench_tuple_floor.py [--old REV] [--splits train-mix test-id] [--tuples 24] [--first 0]

For each tree (``--old REV`` checked out with ``git worktree`` in a temporary folder, and this working
tree) and each split, one fresh process (``python bench/bench_tuple_floor.py --worker``, that tree's
``scod_bench`` first on ``sys.path``) makes rows ``--first`` .. ``--first + --tuples - 1`` with
``generation.rows.make_row`` after one warm-up row, counting every control step (0.1 s, 10 physics
steps) and every camera capture each row makes, and which of them belong to the accepted attempt.

The floor is what that accepted attempt needs from the simulator and nothing else: its control steps at
the mean time PhysX's ``step`` took per control step over the same rows, and its captures at the mean time
of SAPIEN's ``take_picture`` and ``get_picture`` per capture, both measured by cProfile (the built-ins' own
time) in a second pass over the same rows, which do the same work. Scene building, Python, the attempts
that are rejected and conversions are not in the floor: they are the gap the ratio shows.

Printed per tree and split: tuples/s, attempts per tuple (SC-experiments: experiments run per accepted
one), the floor's tuples/s, and the ratio; where a row's time goes under the profiler (scene rebuild,
start and settling, playing the two orders, captures, labelling, PNG encoding, and PhysX's share: what
stands between a tuple and its floor); then whether both trees made the same rows byte for byte.
Run it while nothing else loads the CPU.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


# --- the worker: one tree, one split ------------------------------------------------------------

class _Counter:
    """Control steps and captures per attempt record; an SC-experiment attempt starts at ``set_start``,
    a procedural row is counted whole (accepted only where it took one attempt)."""

    def __init__(self) -> None:
        self.records: list[list[int]] = []  # [control steps, captures] since each set_start
        self.steps = self.captures = 0

    def start(self) -> None:
        self.records.append([0, 0])

    def step(self, n: int = 1) -> None:
        self.steps += n
        if self.records:
            self.records[-1][0] += n

    def capture(self) -> None:
        self.captures += 1
        if self.records:
            self.records[-1][1] += 1


def _instrument(counter: _Counter) -> None:
    """Count through the session methods both trees have: ``set_start``, ``command``, ``settle``, ``capture``."""
    from scod_bench.sim.session import SimSession

    set_start, command, settle, capture = SimSession.set_start, SimSession.command, SimSession.settle, SimSession.capture

    def counted_set_start(self, *a, **k):
        counter.start()
        return set_start(self, *a, **k)

    def counted_command(self, *a, **k):
        counter.step()
        return command(self, *a, **k)

    def counted_settle(self, *a, **k):
        n = settle(self, *a, **k)
        counter.step(n)
        return n

    def counted_capture(self, *a, **k):
        counter.capture()
        return capture(self, *a, **k)

    SimSession.set_start, SimSession.command = counted_set_start, counted_command
    SimSession.settle, SimSession.capture = counted_settle, counted_capture


PHYSICS = ("sapien.pysapien.step",)
RENDER = ("sapien.pysapien.render.take_picture", "sapien.pysapien.render.get_picture")


PARTS = {  # where a row's time goes: (file suffix, function) of code both trees have
    "scene rebuild": ("scod_bench/sim/env.py", "load_layout"),
    "start + settle": ("scod_bench/sim/session.py", "set_start"),
    "playing the orders": ("scod_bench/generation/experiment.py", "play"),
    "captures": ("scod_bench/sim/session.py", "capture"),
    "labelling": ("scod_bench/generation/label.py", "label_outcome"),
    "PNG encoding": ("scod_bench/generation/dataset_writer.py", "row_from_tuple"),
}


def _simulator_seconds(make_rows) -> tuple[float, float, dict[str, float]]:
    """Seconds inside PhysX's step and inside SAPIEN's render calls while ``make_rows()`` runs (cProfile's
    own time of those built-ins; the Python around them is what the profiler slows, not they), and the
    cumulative seconds of each of ``PARTS`` (under the profiler: Python-heavy parts read high)."""
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.runcall(make_rows)
    physics = render = 0.0
    parts = dict.fromkeys(PARTS, 0.0)
    for (file, _, name), (_, _, own, cum, _) in pstats.Stats(prof).stats.items():  # type: ignore[attr-defined]
        if file == "~" and any(k in name for k in PHYSICS) and "render" not in name:
            physics += own
        elif file == "~" and any(k in name for k in RENDER):
            render += own
        for part, (suffix, func) in PARTS.items():
            if name == func and file.endswith(suffix):
                parts[part] += cum
    return physics, render, parts


def worker(split: str, first: int, n: int) -> dict:
    from scod_bench.generation import rows
    from scod_bench.generation.splits import load_spec

    spec = load_spec(split, "v1")
    counter = _Counter()
    _instrument(counter)
    metas: list[dict] = []
    made = rows.generate_tuple

    def kept_generate_tuple(*a, **k):  # make_row looks it up by name: keep each tuple's metadata
        t = made(*a, **k)
        metas.append(t.meta)
        return t

    rows.generate_tuple = kept_generate_tuple
    rows.make_row(spec, first + n)  # warm-up: session start, shader compilation
    digest = hashlib.sha256()
    accepted_steps = accepted_captures = accepted_rows = attempts = 0
    t0 = time.perf_counter()
    for i in range(first, first + n):
        counter.records.clear()
        steps0, captures0 = counter.steps, counter.captures
        row = rows.make_row(spec, i)
        meta = metas[-1]
        digest.update(repr(sorted((k, v) for k, v in row.items())).encode())
        if spec.kind == "sc-experiment":
            attempts += sum(1 for r in counter.records if r[1] > 0)  # experiments played (each captures)
            accepted_steps += counter.records[-1][0]
            accepted_captures += counter.records[-1][1]
            accepted_rows += 1
        else:
            one = int(meta.get("attempt", 0)) == 0 and int(meta.get("attempts", 1)) == 1
            attempts += int(meta.get("attempt", 0)) + int(meta.get("attempts", 1))
            if one:
                accepted_steps += counter.steps - steps0
                accepted_captures += counter.captures - captures0
                accepted_rows += 1
    wall = time.perf_counter() - t0
    steps, captures = counter.steps, counter.captures
    physics_s, render_s, parts = _simulator_seconds(lambda: [rows.make_row(spec, i) for i in range(first, first + n)])
    step_s, render_s = physics_s / max(1, steps), render_s / max(1, captures)  # the same rows: the same work
    floor = (accepted_steps * step_s + accepted_captures * render_s) / max(1, accepted_rows)
    return {"split": split, "kind": spec.kind, "tuples": n, "wall_s": wall, "attempts": attempts / n,
            "parts_s": {k: v / n for k, v in parts.items()}, "physics_s": physics_s / n,
            "floor_s": floor, "step_ms": step_s * 1e3, "render_ms": render_s * 1e3,
            "accepted_steps": accepted_steps / max(1, accepted_rows),
            "accepted_captures": accepted_captures / max(1, accepted_rows), "rows_sha256": digest.hexdigest()}


# --- the driver -----------------------------------------------------------------------------------

def _run_worker(tree: Path, split: str, first: int, n: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    env.setdefault("XDG_RUNTIME_DIR", f"/tmp/scod-bench-runtime-{os.getuid()}")
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", split, str(first), str(n)],
                         cwd=tree, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"worker for {split} in {tree} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _line(name: str, r: dict) -> str:
    per = r["wall_s"] / r["tuples"]
    return (f"{name:>8} {r['split']:<10} {1 / per:6.2f} tuples/s ({per:.3f} s)  attempts {r['attempts']:.2f}  "
            f"floor {1 / r['floor_s']:6.2f} tuples/s ({r['floor_s']:.3f} s: {r['accepted_steps']:.0f} control steps "
            f"x {r['step_ms']:.2f} ms + {r['accepted_captures']:.1f} renders x {r['render_ms']:.1f} ms)  "
            f"ratio {per / r['floor_s']:.2f}x")


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        print(json.dumps(worker(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", default="a72acd8", help="git revision to compare against (default: a72acd8)")
    ap.add_argument("--splits", nargs="+", default=["train-mix", "test-id"])
    ap.add_argument("--tuples", type=int, default=24, help="rows per split and tree (default 24)")
    ap.add_argument("--first", type=int, default=0, help="first row index (default 0)")
    args = ap.parse_args()
    results: dict[str, dict[str, dict]] = {"old": {}, "new": {}}
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(old), args.old], check=True)
        try:
            for split in args.splits:
                for name, tree in (("old", old), ("new", ROOT)):
                    results[name][split] = r = _run_worker(tree, split, args.first, args.tuples)
                    label = args.old if name == "old" else "new"
                    print(_line(label, r), flush=True)
                    print(f"{'':>8} {'':<10} per row under the profiler: " + ", ".join(
                        f"{k} {v:.3f} s" for k, v in r["parts_s"].items() if v) +
                        f"; of which PhysX steps {r['physics_s']:.3f} s", flush=True)
                same = results["old"][split]["rows_sha256"] == results["new"][split]["rows_sha256"]
                speedup = results["old"][split]["wall_s"] / results["new"][split]["wall_s"]
                print(f"{'':>8} {split:<10} speed-up {speedup:.2f}x; rows byte-identical old vs new: {same}", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=False)
    same = all(results["old"][s]["rows_sha256"] == results["new"][s]["rows_sha256"] for s in args.splits)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
