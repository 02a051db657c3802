"""Atomic file writes: write to a temporary name in the same directory, then rename."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import ScodError


def check_output_file(path: str | Path) -> Path:
    """``path`` as a file to write: ScodError if it is a directory or its parent is not one (call it before
    the work whose result goes there)."""
    p = Path(path)
    if p.is_dir():
        raise ScodError(f"{p} is a directory; give the path of a file to write")
    parent = next((a for a in p.parents if a.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ScodError(f"{p}: {parent} is a file, not a directory; give another output path")
    return p


def write_atomic(path: str | Path, data: bytes | str, fsync: bool = False) -> Path:
    """Write ``data`` to ``path`` so that readers see the old file or the complete new one, never a part;
    a file replaced keeps its permission bits."""
    p = check_output_file(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            if fsync:
                f.flush()
                os.fsync(f.fileno())
        if p.exists():
            os.chmod(tmp, stat.S_IMODE(p.stat().st_mode))
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)
    return p
