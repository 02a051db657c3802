"""Are generated rows the same on another CPU? The same tuples under several numeric configurations.

Usage: python bench/cpu_portability.py [--split test-id] [--rows 2 5 8] [--configs native trap nehalem]
                                       [--json OUT]

Each configuration makes the rows in a fresh process started in the pinned numeric environment
(``scod_bench.core.numerics.PINS``) and prints every row's digests (labels, experiment, pixels,
diagnostics; ``scod_bench.data.release``) and its seconds per tuple next to ``native``'s:

- ``native``  this machine's CPU;
- ``trap``    this CPU with a copy of SAPIEN's ``libsapien.so`` in which every ``rcpps``/``rsqrtps``
  (SSE approximations whose results differ between CPU vendors; PhysX's only CPU-dependent
  instructions) is ``ud2``: a process that executes one dies with SIGILL (exit 132), so a clean
  run shows that no vendor-dependent instruction took part in the rows;
- ``nehalem`` the whole process under ``qemu-x86_64 -cpu Nehalem`` (Debian's ``qemu-user``): another
  CPU model (SSE4.2, no AVX, no FMA; exact software ``rcpps``), every library's own dispatch
  included. Slow (minutes: shader compilation under emulation).

Rows must be identical in every digest group; the exit status is 1 if any differs.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

APPROXIMATE = ("rcpps", "rsqrtps", "rcpss", "rsqrtss")
"""x86 instructions whose results are implementation-defined (they differ between Intel and AMD)."""

_LOADER = '''\
"""Loads a trapped copy of libsapien.so before sapien does (bench/cpu_portability.py)."""
import ctypes, glob, importlib.util, os
lib = os.environ.get("SCOD_TRAPPED_LIBSAPIEN")
if lib:
    pkg = os.path.dirname(importlib.util.find_spec("sapien").origin)
    for pat in ("libOpenImageDenoise_core.so.*", "libOpenImageDenoise.so.*"):
        for p in sorted(glob.glob(os.path.join(pkg, "oidn_library", pat))):
            ctypes.CDLL(p, mode=ctypes.RTLD_GLOBAL)
    ctypes.CDLL(os.path.join(os.path.dirname(pkg), "sapien.libs", "libsvulkan2.so"), mode=ctypes.RTLD_GLOBAL)
    ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)  # soname libsapien.so: pysapien links to this copy
'''


def libsapien() -> Path:
    """The ``libsapien.so`` (PhysX + SAPIEN's core) of the installed sapien wheel."""
    import importlib.util

    spec = importlib.util.find_spec("sapien")
    if spec is None or spec.origin is None:
        raise SystemExit("sapien is not installed: pip install 'scod-bench[sim]'")
    path = Path(spec.origin).parent.parent / "sapien.libs" / "libsapien.so"
    if not path.is_file():
        raise SystemExit(f"no {path}: this check knows the layout of the sapien 3.0.x Linux wheel")
    return path


def approximate_sites(lib: Path) -> list[tuple[int, int, str]]:
    """(file offset, length, mnemonic) of every approximate instruction in ``lib``'s ``.text``."""
    if shutil.which("objdump") is None:
        raise SystemExit("objdump not found: apt-get install binutils")
    heads = subprocess.run(["objdump", "-h", str(lib)], capture_output=True, text=True, check=True).stdout
    m = re.search(r"^\s*\d+\s+\.text\s+[0-9a-f]+\s+([0-9a-f]+)\s+[0-9a-f]+\s+([0-9a-f]+)", heads, re.M)
    if m is None:
        raise SystemExit(f"{lib}: no .text section")
    delta = int(m.group(2), 16) - int(m.group(1), 16)  # file offset - virtual address
    dis = subprocess.run(["objdump", "-d", "-j", ".text", str(lib)], capture_output=True, text=True,
                         check=True).stdout
    return [(int(m.group(1), 16) + delta, len(m.group(2).split()), m.group(3))
            for m in re.finditer(r"^\s*([0-9a-f]+):\t((?:[0-9a-f]{2} )+)\s*\t(\w+)", dis, re.M)
            if m.group(3) in APPROXIMATE]


def trapped_copy(out: Path) -> dict[str, str]:
    """A copy of libsapien.so with every approximate instruction replaced by ``ud2`` (+ NOPs) and
    the environment that makes a Python process load it instead of the installed one."""
    lib = libsapien()
    sites = approximate_sites(lib)
    data = bytearray(lib.read_bytes())
    for off, n, _ in sites:
        data[off:off + n] = b"\x0f\x0b" + b"\x90" * (n - 2)
    (out / "lib").mkdir(parents=True, exist_ok=True)
    (out / "site").mkdir(parents=True, exist_ok=True)
    copy = out / "lib" / "libsapien.so"
    copy.write_bytes(bytes(data))
    (out / "site" / "sitecustomize.py").write_text(_LOADER)
    return {"SCOD_TRAPPED_LIBSAPIEN": str(copy), "SCOD_TRAPPED_SITES": str(len(sites)),
            "PYTHONPATH": os.pathsep.join([str(out / "site"), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}


def worker(split: str, rows: list[int]) -> None:
    """In the child: make the rows and print one JSON line each (digests, seconds, whether pinned)."""
    import tempfile

    from scod_bench.core.numerics import is_pinned
    from scod_bench.data.release import shard_digests
    from scod_bench.generation.dataset_writer import write_shard
    from scod_bench.generation.rows import make_row
    from scod_bench.generation.splits import load_spec

    spec = load_spec(split)
    loaded = [ln.split()[-1] for ln in open("/proc/self/maps") if "libsapien.so" in ln]
    for i in rows:
        t = time.perf_counter()
        row = make_row(spec, i)
        seconds = time.perf_counter() - t
        with tempfile.TemporaryDirectory() as tmp:  # digests of the row as a shard stores it
            write_shard([row], Path(tmp) / "row.parquet")
            d = {k: v[0] for k, v in shard_digests(Path(tmp) / "row.parquet").items()}
        print(json.dumps(dict(d, seconds=round(seconds, 3), pinned=is_pinned(),
                              libsapien=sorted(set(loaded))[:1])), flush=True)


def run_config(name: str, split: str, rows: list[int], work: Path, timeout: float = 1800) -> dict:
    """Run ``worker`` in a fresh pinned process of configuration ``name``; returns its rows and timing."""
    from scod_bench.core.numerics import pinned_environ

    env = pinned_environ()
    env.setdefault("XDG_RUNTIME_DIR", f"/tmp/scod-bench-runtime-{os.getuid()}")
    os.makedirs(env["XDG_RUNTIME_DIR"], mode=0o700, exist_ok=True)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", split, *map(str, rows)]
    if name == "trap":
        env.update(trapped_copy(work / "trap"))
    elif name == "nehalem":
        qemu = shutil.which("qemu-x86_64")
        if qemu is None:
            raise SystemExit("qemu-x86_64 not found: apt-get install qemu-user")
        cmd = [qemu, "-cpu", "Nehalem", *cmd]  # the venv's python path, so its site-packages load
    elif name != "native":
        raise SystemExit(f"unknown configuration {name!r}: use native, trap or nehalem")
    t = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t
    got = [json.loads(ln) for ln in p.stdout.splitlines() if ln.startswith("{")]
    return {"config": name, "returncode": p.returncode, "wall_s": round(wall, 1), "rows": got,
            "stderr_tail": p.stderr[-2000:] if p.returncode else "", "sites": env.get("SCOD_TRAPPED_SITES")}


DIGESTS = ("id", "labels", "experiment", "pixels", "diagnostics")


def compare(results: list[dict]) -> list[str]:
    """Lines naming every row and digest group that differs from the first configuration's."""
    ref = {r["id"]: r for r in results[0]["rows"]}
    problems = []
    for res in results:
        if res["returncode"] != 0:
            problems.append(f"{res['config']}: exit {res['returncode']}"
                            + (" (SIGILL: an approximate instruction ran)" if res["returncode"] in (132, -4) else ""))
        for r in res["rows"]:
            bad = [g for g in DIGESTS if ref.get(r["id"], {}).get(g) != r[g]]
            if bad:
                problems.append(f"{res['config']}: {r['id']} differs in {', '.join(bad)}")
        if len(res["rows"]) != len(ref):
            problems.append(f"{res['config']}: {len(res['rows'])} rows, {results[0]['config']} {len(ref)}")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--split", default="test-id")
    ap.add_argument("--rows", type=int, nargs="+", default=[2, 5, 8])
    ap.add_argument("--configs", nargs="+", default=["native", "trap", "nehalem"])
    ap.add_argument("--work", type=Path, default=None, help="scratch directory (default: a temporary one)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker[0], [int(x) for x in args.worker[1:]])
        return 0
    import tempfile

    with tempfile.TemporaryDirectory(prefix="scod-portability-") as tmp:
        work = args.work or Path(tmp)
        results = [run_config(c, args.split, args.rows, work) for c in args.configs]
    per = {r["config"]: (sum(x["seconds"] for x in r["rows"]) / max(len(r["rows"]), 1)) for r in results}
    for r in results:
        print(f"{r['config']:8s} exit {r['returncode']:4d}  {len(r['rows'])} rows  {per[r['config']]:7.2f} s/tuple "
              f"(native {per.get('native', float('nan')):.2f})  process {r['wall_s']:.1f} s"
              + (f"  {r['sites']} trapped instructions" if r["sites"] else ""))
    problems = compare(results)
    print("identical rows in every configuration" if not problems else "\n".join(problems))
    if args.json:
        args.json.write_text(json.dumps({"results": results, "problems": problems}, indent=1))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
