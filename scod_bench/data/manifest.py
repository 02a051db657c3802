"""Manifest helpers shared by generation, download, publish and the evaluator (no simulator, no torch).

A split's ``manifest.json`` (``split_format.MANIFEST``: ``{"files": [{"path", "bytes", "sha256"}, ...], ...}``)
lists every file with its ``bytes`` and ``sha256``; these functions read it as the one reader of a split
directory (every listed path inside ``DIR/data/``, listed shards only), hash a file, check it against its entry
and resolve a listed path safely.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path, PurePosixPath

from scod_bench.core.errors import ScodError

from .split_format import DATA_DIR, MANIFEST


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




MANIFEST_CAP = 16 << 20
"""The largest manifest.json read (the full train-mix's is about 200 KB)."""


class SplitError(ScodError):
    """A split directory that cannot be read as its manifest describes it."""


def read_manifest(split_dir: Path) -> dict:
    """``split_dir/manifest.json`` checked for shape: an object whose ``files`` list holds objects with a
    string ``path``, an integer ``bytes`` and a string ``sha256``; SplitError naming the problem otherwise."""
    path = Path(split_dir) / MANIFEST
    fix = "generate or download the split again"
    if not path.is_file():
        raise SplitError(f"{split_dir} has no {MANIFEST}; point at a split directory made by scod-bench generate "
                         "or scod-bench download")
    if path.stat().st_size > MANIFEST_CAP:
        raise SplitError(f"{path} is {path.stat().st_size:,} bytes, more than a manifest's {MANIFEST_CAP:,}; {fix}")
    try:
        doc = json.loads(path.read_bytes())
    except (OSError, ValueError, RecursionError) as exc:
        raise SplitError(f"{path} is not readable JSON ({type(exc).__name__}); {fix}") from None
    return check_manifest_doc(doc, str(path), fix)


def check_manifest_doc(doc: object, where: str, fix: str = "generate or download the split again") -> dict:
    """``doc`` if it is a manifest's shape (an object whose ``files`` list holds objects with a string
    ``path``, an integer ``bytes`` and a string ``sha256``); SplitError naming ``where`` otherwise."""
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, list) or not files:
        raise SplitError(f"{where} lists no files (no non-empty 'files' array); {fix}")
    for i, e in enumerate(files):
        if not (isinstance(e, dict) and isinstance(e.get("path"), str) and isinstance(e.get("sha256"), str)
                and isinstance(e.get("bytes"), int) and not isinstance(e.get("bytes"), bool)):
            raise SplitError(f"{where}: files[{i}] is not an object with a string path, an integer bytes and a "
                             f"string sha256; {fix}")
    return doc


def split_files(split_dir: Path, manifest: dict) -> list[Path]:
    """The Parquet shards ``manifest`` lists, resolved inside ``split_dir/data/`` (a path that leaves it
    is refused), each present, and no other ``data/*.parquet`` beside them (a reader globbing
    ``data/*.parquet``, as ``datasets.load_dataset`` does, would read it too)."""
    split_dir = Path(split_dir)
    data = (split_dir / DATA_DIR).resolve()
    out = []
    for e in manifest["files"]:
        try:
            p = safe_member(split_dir, e["path"])
        except DownloadError:
            raise SplitError(f"{split_dir}/{MANIFEST} lists '{e['path'][:200]}', outside the split directory; "
                             "refusing this manifest (generate or download the split again)") from None
        if p.parent != data or p.suffix != ".parquet":
            raise SplitError(f"{split_dir}/{MANIFEST} lists '{e['path'][:200]}', not a data/*.parquet shard; "
                             "refusing this manifest (generate or download the split again)")
        if not p.is_file():
            raise SplitError(f"{p} is listed in {MANIFEST} but missing; download or generate the split again")
        out.append(p)
    extra = sorted(set(unlisted_shards(split_dir, manifest)))
    if extra:
        raise SplitError(f"{split_dir}/data holds {len(extra)} shard(s) {MANIFEST} does not list "
                         f"({', '.join(extra[:3])}); readers of data/*.parquet would read them too: remove them "
                         "or generate the split again")
    return out


def unlisted_shards(split_dir: Path, manifest: dict) -> list[str]:
    """``data/*.parquet`` paths (relative, POSIX) in ``split_dir`` that ``manifest`` does not list."""
    listed = {PurePosixPath(e["path"]).as_posix() for e in manifest["files"]}
    return [f"data/{p.name}" for p in sorted((Path(split_dir) / DATA_DIR).glob("*.parquet"))
            if f"data/{p.name}" not in listed]
