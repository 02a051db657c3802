"""Manifest helpers shared by generation, download, publish and the evaluator (no simulator, no torch).

A split's ``manifest.json`` lists every file with its ``bytes`` and ``sha256``; these
functions hash a file, check it against its entry and resolve a listed path safely.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path, PurePosixPath

from scod_bench.core.errors import ScodError


class DownloadError(ScodError):
    """A download or verification failure; the message names the file and the fix."""


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def verify_file(path: Path, entry: dict) -> str | None:
    """None if ``path`` matches the manifest entry, else what is wrong."""
    size = path.stat().st_size
    if size != entry["bytes"]:
        return f"{size} bytes instead of {entry['bytes']} (truncated or corrupt)"
    if sha256_of(path) != entry["sha256"]:
        return "sha256 mismatch (corrupt)"
    return None


def safe_member(out: Path, rel: str) -> Path:
    """``out / rel`` if ``rel`` is a plain relative path inside ``out``; else DownloadError."""
    p = PurePosixPath(rel)
    if p.is_absolute() or ".." in p.parts or "\\" in rel or not rel:
        raise DownloadError(f"manifest path '{rel}' escapes the output directory; refusing this manifest")
    target = (out / Path(*p.parts)).resolve()
    if not str(target).startswith(str(out.resolve()) + os.sep):
        raise DownloadError(f"manifest path '{rel}' escapes the output directory; refusing this manifest")
    return target
