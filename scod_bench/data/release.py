"""The pinned release of a dataset version (``splits/<version>/release.json``) and row digests.

File format (JSON)::

    {"version": "v1", "official_train": ["train", ...], "splits": {SPLIT: {SIZE_NAME: {
        "size": N, "outcome_counts": {...}, "software": {...}, "renderer": {...},
        "files": [{"path": "data/<shard>.parquet", "bytes": B, "sha256": HEX, "num_rows": R,
                   "rows": ["<id> <labels> <experiment> <pixels> <diagnostics> <summary>", ...]}]}}}}

``official_train`` names the release's official training splits (the leaderboard's standard track,
docs/evaluation.md "Tracks").

``rows`` holds one line per shard row: its id and a 16-hex digest (first 64 bits of sha256) of
each content group (``DIGEST_GROUPS``, in that order), so that a split whose container bytes differ can still be compared with the
release row by row: which rows have other labels (never allowed), other pixels (a different
renderer), or only other container bytes (another Parquet writer or software record). ``summary``
(``<outcome>/<mask1 pixels>/<mask2 pixels>``, e.g. ``moved/2625/1612``) says what a row's labels are,
so that a report can tell whether scores would change; pins written before it was added lack it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.core.png import decode_mask, decode_rgb
from scod_bench.core.spec_paths import release_path

from .manifest import safe_member, verify_file
from .split_format import MANIFEST, read_shard

DIGEST_GROUPS: dict[str, tuple[str, ...]] = {
    "labels": ("outcome", "ambiguous", "mask1", "mask2"),
    "experiment": ("kind", "scene_family", "scene_seed", "palette", "object_set", "object_ids", "fov_deg",
                   "resolution", "seed", "attempt", "dofs", "actions", "permutation", "start_pose",
                   "generator_version"),
    "pixels": ("obs1", "obs2"),
    "diagnostics": ("diagnostics",),
}
"""Row columns hashed together. ``labels`` and ``experiment`` must never differ from the release;
``pixels`` and ``diagnostics`` (pixel counts) follow the renderer. ``software`` is reported, not hashed."""

MUST_MATCH = ("id", "labels", "experiment")
"""Digest groups whose difference means the split is not the release's tuples."""


def _digest(parts: list[bytes]) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(len(p).to_bytes(8, "little"))
        h.update(p)
    return h.hexdigest()[:16]


def _value_bytes(column: str, value: Any) -> bytes:
    """Canonical bytes of one cell: decoded pixels for images (shape + uint8/bool data), JSON otherwise."""
    if column in ("obs1", "obs2"):
        a = decode_rgb(value["bytes"])
        return np.asarray(a.shape, np.int64).tobytes() + np.ascontiguousarray(a, np.uint8).tobytes()
    if column in ("mask1", "mask2"):
        m = decode_mask(value["bytes"])
        return np.asarray(m.shape, np.int64).tobytes() + np.packbits(m).tobytes()
    return json.dumps(value, sort_keys=True, separators=(",", ":")).encode()


OUTCOME_NAMES = ("identical", "different", "moved")
"""The ``outcome`` column's class names, in label order."""

ROW_KEYS = ("id", *DIGEST_GROUPS, "summary")
"""The fields of a release row line, in order."""


def row_summary(row: dict[str, Any]) -> str:
    """``<outcome>/<mask1 pixels>/<mask2 pixels>`` of one Parquet row (e.g. ``moved/2625/1612``)."""
    o = row["outcome"]
    name = OUTCOME_NAMES[o] if isinstance(o, int) and 0 <= o < len(OUTCOME_NAMES) else str(o)
    return "/".join([name, *(str(int(decode_mask(row[c]["bytes"]).sum())) for c in ("mask1", "mask2"))])


def row_digests(row: dict[str, Any]) -> dict[str, str]:
    """``{"id": ROW_ID, GROUP: 16-hex digest for each of DIGEST_GROUPS, "summary": row_summary}``."""
    out = {"id": row["id"]}
    for group, cols in DIGEST_GROUPS.items():
        out[group] = _digest([_value_bytes(c, row[c]) for c in cols])
    out["summary"] = row_summary(row)
    return out


def pack_rows(digests: dict[str, list[str]]) -> list[str]:
    """Column-wise digests -> the release file's one line per row."""
    return [" ".join(vals) for vals in zip(*(digests[k] for k in ROW_KEYS))]


def unpack_rows(lines: list[str]) -> dict[str, list[str]]:
    """The release file's row lines -> column-wise fields ``{"id": [...], "labels": [...], ...}``
    (``summary`` is absent from pins written before it was added)."""
    split = [ln.split(" ") for ln in lines]
    width = min((len(f) for f in split), default=len(ROW_KEYS))
    cols = list(zip(*split)) if lines else [()] * len(ROW_KEYS)
    return {k: list(c) for k, c in zip(ROW_KEYS[:width], cols)}


def shard_digests(path: Path) -> dict[str, list[str]]:
    """Column-wise digests of every row of one shard: ``{"id": [...], "labels": [...], ...}``.

    Raises ScodError if the file cannot be read as this dataset's Parquet shard."""
    cols = ["id", *(c for cs in DIGEST_GROUPS.values() for c in cs)]
    try:
        rows = read_shard(path, cols).to_pylist()
        digests = [row_digests(r) for r in rows]
    except Exception as e:  # noqa: BLE001 - any decoding failure means the shard is unreadable
        raise ScodError(f"{path}: not a readable scod-bench shard ({type(e).__name__}: {e})") from None
    return {k: [d[k] for d in digests] for k in ROW_KEYS}


def shard_software(path: Path) -> dict[str, Any] | None:
    """The ``software`` record of a shard's first row (package versions and renderer), None if unreadable."""
    records = shard_softwares(path)
    return records[0] if records else None


def shard_softwares(path: Path) -> list[dict[str, Any]]:
    """The distinct ``software`` records of a shard's rows, in order of first appearance ([] if unreadable)."""
    try:
        texts = read_shard(path, ["software"]).column("software").to_pylist()
    except Exception:  # noqa: BLE001
        return []
    return [json.loads(t) for t in dict.fromkeys(texts)]


RELEASE_REVISION = 2
"""The release revision ``pin`` writes. Revision 1 (entries without ``revision``) was generated by
generator 1.0.0, whose rows depended on the CPU (DATASHEET section 3a); revision 2 by 1.2.0 (the same
CPU-independent scene as 1.1.0, whose minis it replaced on 2026-12-17, plus a base that holds its place)."""


def entry_revision(entry: dict[str, Any]) -> int:
    """The release revision of a pinned (split, size) entry (1 where it predates revisions)."""
    return int(entry.get("revision", 1))


def pin_split(split_dir: Path) -> tuple[str, str, str, dict[str, Any]]:
    """(version, split, size name, release entry) of a complete, self-consistent split directory."""
    split_dir = Path(split_dir)
    try:
        m = json.loads((split_dir / MANIFEST).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ScodError(f"{split_dir}: no readable manifest.json ({e}); generate the split first") from None
    files = []
    for e in m["files"]:
        p = safe_member(split_dir, e["path"])
        problem = verify_file(p, e)
        if problem:
            raise ScodError(f"{p}: {problem}; regenerate it before pinning")
        files.append(dict(e, rows=pack_rows(shard_digests(p))))
    entry = {"size": m["size"], "outcome_counts": m["outcome_counts"], "software": m.get("software", {}),
             "renderer": m.get("renderer", {}), "files": files, "revision": RELEASE_REVISION,
             "generator_version": m.get("generator_version")}
    return m["version"], m["split"], m["size_name"], entry


def load_release(version: str = "v1", path: Path | None = None) -> dict[str, Any]:
    """The release pin of ``version`` (``{"version": ..., "splits": {}}`` if none has been written)."""
    p = Path(path) if path is not None else release_path(version)
    if not p.is_file():
        return {"version": version, "splits": {}}
    try:
        rel = json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise ScodError(f"{p}: not valid JSON ({e})") from None
    if rel.get("version") != version:
        raise ScodError(f"{p} pins version {rel.get('version')!r}, not {version!r}")
    return rel


def official_train(version: str = "v1", path: Path | None = None) -> list[str]:
    """The official training splits of ``version`` (its base version's ``official_train``); a ScodError if
    the release names none."""
    base = version.split("+")[0]
    rel = load_release(base, path)
    names = rel.get("official_train")
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
        where = path if path is not None else release_path(base)
        raise ScodError(f"{where} names no official training splits (a list of split names under "
                        "'official_train'); add it to the release file")
    return list(names)


def matching_revision(split_dir: Path, release: dict[str, Any]) -> int | None:
    """The release revision of the pinned entry of ``split_dir``'s split whose shard sha256s are exactly those
    its ``manifest.json`` lists (any size); None when no entry matches (unpinned or regenerated data)."""
    try:
        m = json.loads((Path(split_dir) / MANIFEST).read_text())
        shas = sorted(f["sha256"] for f in m["files"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise ScodError(f"{split_dir}: no readable manifest.json ({e})") from None
    for entry in release.get("splits", {}).get(m.get("split"), {}).values():
        if sorted(f["sha256"] for f in entry["files"]) == shas:
            return entry_revision(entry)
    return None


def release_entry(release: dict[str, Any], split: str, size_name: str) -> dict[str, Any]:
    """The pinned entry of (split, size), or a ScodError naming what is pinned."""
    try:
        return release["splits"][split][size_name]
    except KeyError:
        pinned = ", ".join(f"{s}/{z}" for s, d in sorted(release["splits"].items()) for z in sorted(d)) or "none"
        raise ScodError(f"the {release['version']} release pins no {size_name} {split} split (pinned: {pinned})") \
            from None


def prefix_entry(release: dict[str, Any], split: str, files: list[dict[str, Any]]) -> tuple[str, dict[str, Any]]:
    """(size name, entry) of the pinned split whose first rows a ``--size N`` split with manifest ``files``
    (``path``, ``num_rows``, in order) should hold: tuple *i* does not depend on the size, so its shards
    are the pinned rows taken in order. The smallest pinned size with at least N rows is used. A shard
    whose rows are exactly one pinned shard's keeps that shard's bytes and sha256; the others (a last,
    shorter shard, or another ``--shard-size``) get ``sha256`` None and are compared row by row.

    A ScodError if no pinned size of ``split`` is that large."""
    n = sum(int(f["num_rows"]) for f in files)
    entries = release.get("splits", {}).get(split, {})
    sizes = sorted((int(e["size"]), name) for name, e in entries.items() if int(e["size"]) >= n)
    if not sizes:
        pinned = ", ".join(f"{name} ({int(e['size']):,})" for name, e in entries.items())
        raise ScodError(f"the {release['version']} release pins no {split} split of {n:,} or more tuples "
                        f"(pinned: {pinned or 'none'})")
    size_name = sizes[0][1]
    pinned = release["splits"][split][size_name]
    starts, rows, at = {}, [], 0
    for f in pinned["files"]:
        starts[(at, len(f["rows"]))] = f
        rows.extend(f["rows"])
        at += len(f["rows"])
    out, at = [], 0
    for f in files:
        k = int(f["num_rows"])
        same = starts.get((at, k))
        out.append({"path": f["path"], "num_rows": k, "rows": rows[at:at + k],
                    "bytes": same["bytes"] if same else None, "sha256": same["sha256"] if same else None})
        at += k
    return size_name, dict(pinned, size=n, files=out)


def pin_splits(split_dirs: list[Path], path: Path | None = None) -> Path:
    """Add (or replace) the entries of ``split_dirs`` in the release pin; written atomically."""
    pins = [pin_split(d) for d in split_dirs]
    versions = {v for v, *_ in pins}
    if len(versions) != 1:
        raise ScodError(f"the directories hold several versions ({', '.join(sorted(versions))}); pin one at a time")
    version = versions.pop()
    if "+" in version:
        raise ScodError(f"{version} is a variant of a version; the release pins base versions only")
    p = Path(path) if path is not None else release_path(version)
    rel = load_release(version, p)
    for _, split, size_name, entry in pins:
        rel["splits"].setdefault(split, {})[size_name] = entry
    rel["splits"] = {s: dict(sorted(d.items())) for s, d in sorted(rel["splits"].items())}
    write_atomic(p, json.dumps(rel, indent=1, sort_keys=True) + "\n")
    return p

