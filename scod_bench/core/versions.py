"""Software versions recorded with every tuple."""

from __future__ import annotations

import platform
import subprocess
from functools import lru_cache
from importlib import metadata

from scod_bench import __version__

from .numerics import machine, numerics_record


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


@lru_cache(maxsize=1)
def software_versions() -> dict[str, str | None]:
    """Versions of Python and the packages that shape the data, the numeric configuration
    (``numerics``, pinned or not) and the CPU (``machine``: provenance, allowed to differ)."""
    return {"numerics": numerics_record(), "machine": machine(),
        "scod_bench": __version__, "python": platform.python_version(),
        "sapien": _version("sapien"), "mani_skill": _version("mani_skill"),
        "numpy": _version("numpy"), "opencv": _version("opencv-python-headless"),
    }


def mesa_version() -> str | None:
    """The installed Debian ``mesa-vulkan-drivers`` version (the CPU renderer), or None."""
    try:
        out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "mesa-vulkan-drivers"],
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None
