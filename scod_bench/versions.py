"""Software versions recorded with every tuple."""

from __future__ import annotations

import platform
from functools import lru_cache
from importlib import metadata


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


@lru_cache(maxsize=1)
def software_versions() -> dict[str, str | None]:
    """Versions of Python and the packages that shape the data."""
    from . import __version__

    return {
        "scod_bench": __version__, "python": platform.python_version(),
        "sapien": _version("sapien"), "mani_skill": _version("mani_skill"),
        "numpy": _version("numpy"), "opencv": _version("opencv-python-headless"),
    }
