"""The pinned numeric environment every generating process runs in (profile ``PROFILE``).

A generated row must not depend on the CPU. Every library on the simulation path that picks
code by CPU at run time is pinned to one level that every x86-64-v2 CPU runs, by environment
variables read when the process (or the library) starts, so they are set before it starts:

========================== ==================== ===========================================
variable                   value                what it pins
========================== ==================== ===========================================
GALLIUM_OVERRIDE_CPU_CAPS  sse4.1               llvmpipe/lavapipe's JIT (rendering): SSE4.1
                                                code, 128-bit vectors, on any host CPU
GLIBC_TUNABLES             glibc.cpu.hwcaps=    glibc's libm: the SSE2 variants of sin, cos,
                           -AVX2,-FMA,-FMA4     exp, log, pow, atan... (its FMA variants give
                                                other last bits; Python's ``math`` and PhysX
                                                call them)
NPY_DISABLE_CPU_FEATURES   X86_V3 X86_V4 ...    numpy's SIMD loops: its X86_V2 baseline
OPENBLAS_CORETYPE          Nehalem              numpy's / SciPy's OpenBLAS kernels
ATEN_CPU_CAPABILITY        default              torch's ATen kernels (ManiSkill's controllers)
MKL_CBWR                   COMPATIBLE           MKL's code path
*_NUM_THREADS              1                    OpenMP / MKL / OpenBLAS thread counts
========================== ==================== ===========================================

PhysX (inside ``libsapien.so``) has no run-time dispatch (SSE2 code, no ``cpuid`` on the CPU
path), runs on the calling thread (``cpu_workers`` 0), and its only vendor-dependent
instructions (``rcpps``/``rsqrtps``, whose results differ between Intel and AMD) sit in
box-box and convex-vs-triangle-mesh contact generation and in mesh ray/sweep queries; the
scene builder never creates those shapes (``scod_bench.sim.assets``), so they never run.
"""

from __future__ import annotations

import contextlib
import os
import platform
from collections.abc import Iterator, Mapping
from functools import lru_cache
from typing import Any

PROFILE = "portable-x86-64-v2/1"
"""Name of the pinned configuration; recorded with every row (``software.numerics.profile``)."""

UNPINNED = "native"
"""The profile recorded by a process that was not started in the pinned environment."""

GLIBC_HWCAPS = "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4"

PINS: dict[str, str] = {
    "GALLIUM_OVERRIDE_CPU_CAPS": "sse4.1",
    "GLIBC_TUNABLES": GLIBC_HWCAPS,
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Nehalem",
    "ATEN_CPU_CAPABILITY": "default",
    "MKL_CBWR": "COMPATIBLE",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
"""Environment of a pinned process (``GLIBC_TUNABLES`` may carry other tunables too)."""


def pinned_environ(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """``base`` (default: this process's environment) with the pins set; other tunables kept."""
    env = dict(os.environ if base is None else base)
    tunables = [t for t in env.get("GLIBC_TUNABLES", "").split(":") if t and not t.startswith("glibc.cpu.hwcaps=")]
    env.update(PINS)
    env["GLIBC_TUNABLES"] = ":".join([*tunables, GLIBC_HWCAPS])
    return env


def _holds(env: Mapping[str, str]) -> bool:
    for key, value in PINS.items():
        if key == "GLIBC_TUNABLES":
            if GLIBC_HWCAPS not in env.get(key, "").split(":"):
                return False
        elif env.get(key) != value:
            return False
    return True


@lru_cache(maxsize=1)
def startup_environ() -> dict[str, str]:
    """The environment this process was started with (``/proc/self/environ``; ``os.environ`` elsewhere).

    Pins read at start-up (glibc's tunables, numpy's dispatch) hold only if they were there then;
    setting ``os.environ`` later changes nothing for this process."""
    try:
        raw = open("/proc/self/environ", "rb").read()
    except OSError:
        return dict(os.environ)
    pairs = (item.split(b"=", 1) for item in raw.split(b"\0") if b"=" in item)
    return {k.decode(errors="replace"): v.decode(errors="replace") for k, v in pairs}


def is_pinned() -> bool:
    """True if this process started with every pin (``PINS``) in its environment."""
    return _holds(startup_environ())


@contextlib.contextmanager
def pinned_children() -> Iterator[None]:
    """Within the block, processes this process starts (``spawn`` pools, subprocesses) inherit the pins.

    The parent's own numerics do not change (its libraries read their settings at start-up)."""
    saved = {k: os.environ.get(k) for k in PINS}
    os.environ.update(pinned_environ())
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _cpuinfo() -> dict[str, str]:
    try:
        text = open("/proc/cpuinfo").read()
    except OSError:
        return {}
    info: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            break  # the first CPU is enough
        key, _, value = line.partition(":")
        info.setdefault(key.strip(), value.strip())
    return info


_LEVELS = (("x86-64-v4", {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}),
           ("x86-64-v3", {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "movbe"}),
           ("x86-64-v2", {"sse4_1", "sse4_2", "ssse3", "popcnt", "cx16"}))


@lru_cache(maxsize=1)
def machine() -> dict[str, str]:
    """The CPU this process runs on: model name, vendor and x86-64 ISA level (provenance, not pinned)."""
    info = _cpuinfo()
    flags = set(info.get("flags", "").split())
    level = next((name for name, need in _LEVELS if need <= flags), "x86-64" if flags else platform.machine())
    return {"cpu": info.get("model name", platform.processor() or "unknown"),
            "vendor": info.get("vendor_id", "unknown"), "isa": level}


def numerics_record() -> dict[str, Any]:
    """What a row records of the numeric configuration that made it (``software.numerics``)."""
    pinned = is_pinned()
    return {"profile": PROFILE if pinned else UNPINNED,
            **({k: PINS[k] for k in ("GALLIUM_OVERRIDE_CPU_CAPS", "NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE",
                                     "ATEN_CPU_CAPABILITY")} if pinned else {}),
            **({"glibc_hwcaps": GLIBC_HWCAPS.split("=", 1)[1]} if pinned else {}),
            "glibc": "-".join(platform.libc_ver()) or "unknown"}


__all__ = ["PINS", "PROFILE", "UNPINNED", "is_pinned", "machine", "numerics_record", "pinned_children",
           "pinned_environ", "startup_environ"]
