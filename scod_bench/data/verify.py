"""``scod-bench verify``: is a split directory the pinned release, byte for byte, and if not, how not.

Shards whose bytes match the release are identical. Every other shard is decoded and its rows'
digests (``release.DIGEST_GROUPS``) are compared with the pinned ones, so the report separates
what must never differ (ids, labels and masks, the experiment: seeds, actions, poses) from what a
renderer changes (pixels, pixel-count diagnostics) and from container bytes alone (another
Parquet writer or software record). With a reference copy of the split (``reference``), the
rows whose pixels differ are compared pixel by pixel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scod_bench.core.errors import ScodError

from .manifest import DownloadError, SplitError, read_manifest, safe_member, sha256_of, unlisted_shards
from .release import (DIGEST_GROUPS, MUST_MATCH, entry_revision, load_release, prefix_entry, release_entry,
                      shard_digests, shard_software, shard_softwares, unpack_rows)
from .split_format import read_shard

PROVENANCE = ("machine",)
"""Keys of a row's ``software`` record that say where it was made, not how: they may differ from the
release's (another CPU model) while every row's content is the release's."""

EXIT = {"match": 0, "labels": 1, "layout": 1, "pixels": 3, "content": 3}
"""Exit status per verdict: 0 byte-identical; 1 not the release's tuples (ids, labels, masks or the
experiment differ, or shards are missing or unreadable) or a directory that its readers would read
otherwise (``layout``: unlisted shards, a manifest that disagrees with its files or the release); 3 the
same tuples and labels, other pixels or other container bytes."""


@dataclass
class ShardCheck:
    """One pinned shard compared: ``status`` identical | same rows (a prefix split's shard cut unlike the
    release's, every row the release's) | differs | missing | unreadable."""

    path: str
    status: str
    bytes: int | None = None
    expected_bytes: int | None = None
    differing: dict[str, list[str]] = field(default_factory=dict)  # digest group -> ids of differing rows
    error: str | None = None
    changes: list[str] = field(default_factory=list)  # per row with other labels: what differs, readably
    software: list[dict[str, Any]] = field(default_factory=list)  # distinct software records of a differing shard


@dataclass
class VerifyReport:
    """The comparison of one split directory with the release entry of its (split, size)."""

    version: str
    split: str
    size_name: str
    verdict: str  # match | content | pixels | labels | layout
    shards: list[ShardCheck]
    here: dict[str, Any]  # software + renderer recorded by the split's rows
    release: dict[str, Any]  # software + renderer the release was generated with
    revision: int = 1  # the release revision of the pinned entry
    generators: tuple[str | None, str | None] = (None, None)  # generator version: pinned entry, this split
    pixel_diff: dict[str, Any] | None = None  # with a reference: rows, differing pixels, max and mean |diff|
    prefix_of: tuple[str, int] | None = None  # a --size N split: (pinned size name, N), its first N rows
    layout: list[str] = field(default_factory=list)  # how the directory reads otherwise than the release

    @property
    def exit_code(self) -> int:
        return EXIT[self.verdict]

    def rows_differing(self, group: str) -> list[str]:
        return [i for s in self.shards for i in s.differing.get(group, [])]

    def lines(self) -> list[str]:
        """A readable report: the verdict first, then what differs and the software on each side."""
        n = len(self.shards)
        name = f"{self.version} {self.size_name} {self.split}"
        if self.prefix_of is not None:
            name = f"the first {self.prefix_of[1]:,} tuples of {self.version} {self.prefix_of[0]} {self.split}"
        same = sum(s.status == "identical" for s in self.shards)
        cut = sum(s.status == "same rows" for s in self.shards)
        if self.verdict == "match" and same == n:
            return [f"matches {self.version} release: {name}, {n} shard(s) byte-identical"]
        if self.verdict == "match" and same + cut == n:
            return [f"matches {self.version} release: {name}, every row identical ({same} of {n} shard(s) "
                    f"byte-identical, {cut} cut unlike the release's shards)"]
        if self.verdict == "match":
            return [f"matches {self.version} release: {name}, every row identical ({same} of {n} shard(s) "
                    f"byte-identical; the others differ only in where they were made)",
                    f"  generated on another CPU: {_machines(self.shards)}; the release's: "
                    f"{_machine_text(self.release.get('machine'))}"]
        head = {"layout": f"NOT a copy of the {self.version} release as its readers read it: {name}",
                "labels": f"NOT the {self.version} release: {name} holds other tuples or labels",
                "pixels": f"same tuples and labels as the {self.version} release, other pixels: {name}",
                "content": f"same tuples, labels and pixels as the {self.version} release, other container "
                           f"bytes: {name}"}[self.verdict]
        out = [head, f"  shards byte-identical: {same} of {n}", *(f"  {p}" for p in self.layout)]
        for s in self.shards:
            if s.status in ("missing", "unreadable"):
                out.append(f"  {s.path}: {s.status}" + (f" ({s.error})" if s.error else ""))
        for group in ("id", *DIGEST_GROUPS):
            ids = self.rows_differing(group)
            if ids:
                kind = "must not differ" if group in MUST_MATCH else "renderer-dependent"
                show = ", ".join(ids[:5]) + (f", ... (+{len(ids) - 5})" if len(ids) > 5 else "")
                out.append(f"  {group} differ ({kind}) in {len(ids)} row(s): {show}")
        pinned_gen, here_gen = self.generators
        pinned_gen = pinned_gen or ("1.0.0" if self.revision == 1 else None)
        if here_gen and pinned_gen != here_gen:
            out.append(f"  the pinned entry is release revision {self.revision} (generator {pinned_gen}); "
                       f"this split was made by generator {here_gen}: compare with a copy of the published "
                       f"revision-{self.revision} files (--reference), or pin this revision")
        changes = [c for s in self.shards for c in s.changes]
        for c in changes[:20]:
            out.append(f"    {c}")
        if len(changes) > 20:
            out.append(f"    ... (+{len(changes) - 20} more rows that differ in labels or experiment)")
        if self.pixel_diff is not None:
            d = self.pixel_diff
            out.append(f"  pixels vs the reference: {d['pixels']} channel value(s) in {d['rows']} row(s) differ, "
                       f"max |diff| {d['max']}, mean |diff| {d['mean']:.3f} (over differing values)")
        elif self.rows_differing("pixels"):
            out.append("  (pass --reference DIR, a copy of the release, to measure the pixel differences)")
        mine = self.here.get("numerics", {}).get("profile")
        if mine != self.release.get("numerics", {}).get("profile"):
            out.append(f"  numeric configuration: {mine or 'unrecorded'} here, "
                       f"{self.release.get('numerics', {}).get('profile') or 'unrecorded'} in the release "
                       "(generate runs its workers in scod_bench.core.numerics.PINS)")
        keys = sorted(set(self.here) | set(self.release))
        diffs = [f"{k} {self.release.get(k)} -> {self.here.get(k)}" for k in keys
                 if self.here.get(k) != self.release.get(k)]
        out.append("  software/renderer: " + ("; ".join(diffs) if diffs else "the same as the release's"))
        return out

    def to_json(self) -> dict[str, Any]:
        return {"version": self.version, "split": self.split, "size_name": self.size_name,
                "prefix_of": list(self.prefix_of) if self.prefix_of else None,
                "verdict": self.verdict, "exit_code": self.exit_code, "here": self.here, "release": self.release,
                "pixel_diff": self.pixel_diff, "layout": self.layout,
                "shards": [vars(s) for s in self.shards]}


def _machine_text(m: dict[str, Any] | None) -> str:
    return f"{m.get('cpu')} ({m.get('vendor')}, {m.get('isa')})" if m else "unrecorded"


def _machines(shards: list[ShardCheck]) -> str:
    seen = {_machine_text(r.get("machine")) for s in shards for r in s.software}
    return "; ".join(sorted(seen)) or "unrecorded"


def _manifest(split_dir: Path) -> dict[str, Any]:
    """The split's ``manifest.json`` (version, split, size_name and files checked present)."""
    try:
        m = read_manifest(split_dir)
    except SplitError as e:
        raise ScodError(f"{e}; give a complete split directory (scod-bench generate or download writes one)") from None
    missing = next((k for k in ("version", "split", "size_name") if not isinstance(m.get(k), str)), None)
    if missing is not None:
        raise ScodError(f"{split_dir}: manifest.json has no '{missing}'; give a complete split directory "
                        "(scod-bench generate or download writes one)")
    return m


def layout_problems(split_dir: Path, m: dict[str, Any], pinned: list[dict[str, Any]] | None,
                    hashed: dict[str, str] | None = None) -> list[str]:
    """How ``split_dir`` reads otherwise than its manifest says: listed paths outside ``data/``, shards
    whose bytes or sha256 differ from the manifest's (the evaluator refuses them), ``data/*.parquet``
    the manifest does not list (globbing readers read them), and, given the release's ``pinned``
    files, a manifest that lists other shard paths. ``hashed``: path -> sha256 of shards already hashed."""
    out, hashed = [], hashed or {}
    for e in m["files"]:
        try:
            p = safe_member(split_dir, e["path"])
        except DownloadError:
            out.append(f"manifest.json lists '{e['path'][:200]}', outside the split directory")
            continue
        if p.is_file() and (p.stat().st_size != e["bytes"]
                            or (hashed.get(e["path"]) or sha256_of(p)) != e["sha256"]):
            out.append(f"{e['path']}: manifest.json records {e['bytes']} bytes, sha256 {e['sha256'][:12]}…, the "
                       "file is another (the evaluator refuses it)")
    extra = unlisted_shards(split_dir, m)
    if extra:
        out.append(f"{len(extra)} shard(s) in data/ that manifest.json does not list ({', '.join(extra[:3])}); "
                   "readers of data/*.parquet read them too: remove them")
    if pinned is not None and sorted(e["path"] for e in m["files"]) != sorted(f["path"] for f in pinned):
        out.append(f"manifest.json lists {len(m['files'])} shard path(s), not the release's {len(pinned)}")
    return out


def _check_shard(split_dir: Path, pinned: dict[str, Any]) -> ShardCheck:
    p = safe_member(split_dir, pinned["path"])
    check = ShardCheck(pinned["path"], "identical", expected_bytes=pinned["bytes"])
    if not p.is_file():
        check.status = "missing"
        return check
    check.bytes = p.stat().st_size
    if check.bytes == pinned["bytes"] and sha256_of(p) == pinned["sha256"]:
        return check
    check.status = "differs"
    try:
        here = shard_digests(p)
    except ScodError as e:
        check.status, check.error = "unreadable", str(e).split(": ", 1)[-1]
        return check
    want = unpack_rows(pinned["rows"])
    check.software = shard_softwares(p)
    if len(here["id"]) != len(want["id"]):
        check.differing["id"] = sorted(set(here["id"]) ^ set(want["id"])) or [f"{len(here['id'])} rows, "
                                                                              f"pinned {len(want['id'])}"]
        return check
    for group in ("id", *DIGEST_GROUPS):
        ids = [want["id"][k] for k, (a, b) in enumerate(zip(here[group], want[group])) if a != b]
        if ids:
            check.differing[group] = ids
    check.changes = _row_changes(here, want)
    if pinned["sha256"] is None and not check.differing:
        check.status, check.software = "same rows", []
    return check


def _row_changes(here: dict[str, list[str]], want: dict[str, list[str]]) -> list[str]:
    """One line per row whose labels or experiment differ: outcome and mask pixel counts, release -> here."""
    out = []
    for k, rid in enumerate(want["id"]):
        groups = [g for g in MUST_MATCH[1:] if here[g][k] != want[g][k]]
        if not groups:
            continue
        parts = []
        if "summary" in want:
            (o1, *m1), (o2, *m2) = want["summary"][k].split("/"), here["summary"][k].split("/")
            parts.append(f"outcome {o1}" + (f" -> {o2}" if o2 != o1 else " (same)"))
            parts.append(f"mask pixels {'/'.join(m1)}" + (f" -> {'/'.join(m2)}" if m2 != m1 else " (same)"))
        if "experiment" in groups:
            parts.append("experiment differs (seed, attempt, actions or start)")
        out.append(f"{rid}: " + ", ".join(parts or ["labels differ"]))
    return out


def _without(record: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    return {k: v for k, v in record.items() if k not in keys}


def _verdict(shards: list[ShardCheck], release: dict[str, Any]) -> str:
    if any(s.status in ("missing", "unreadable") or any(g in s.differing for g in MUST_MATCH) for s in shards):
        return "labels"
    if any("pixels" in s.differing for s in shards):
        return "pixels"
    others = [s for s in shards if s.status not in ("identical", "same rows")]
    # Every row's content is the release's; only made elsewhere (another CPU) is still the release.
    # (Other container bytes with the release's own software record stay "content".)
    same = all(s.software and all(_without(r, PROVENANCE) == _without(release, PROVENANCE) for r in s.software)
               and any(r.get("machine") != release.get("machine") for r in s.software) for s in others)
    return "match" if others and same else ("content" if others else "match")


def _pixel_diff(split_dir: Path, reference: Path, shards: list[ShardCheck]) -> dict[str, Any]:
    """Value-level differences of obs1/obs2 between ``split_dir`` and ``reference`` on the rows whose
    pixel digests differ from the release."""
    from scod_bench.core.png import decode_rgb

    rows = values = 0
    biggest, total = 0, 0.0
    for s in shards:
        ids = set(s.differing.get("pixels", []))
        if not ids:
            continue
        ref = safe_member(reference, s.path)
        if not ref.is_file():
            raise ScodError(f"--reference {reference}: no {s.path} there; give a copy of the same split")
        cols = ["id", "obs1", "obs2"]
        mine = {r["id"]: r for r in read_shard(safe_member(split_dir, s.path), cols).to_pylist() if r["id"] in ids}
        theirs = {r["id"]: r for r in read_shard(ref, cols).to_pylist() if r["id"] in ids}
        for i in sorted(ids):
            if i not in theirs:
                raise ScodError(f"--reference {reference}: row {i} is not in {s.path}; give a copy of the same split")
            d = np.concatenate([np.abs(decode_rgb(mine[i][c]["bytes"]).astype(np.int16)
                                       - decode_rgb(theirs[i][c]["bytes"]).astype(np.int16)).ravel()
                                for c in ("obs1", "obs2")])
            nz = d[d > 0]
            rows += bool(nz.size)
            values += int(nz.size)
            biggest = max(biggest, int(nz.max(initial=0)))
            total += float(nz.sum())
    return {"rows": rows, "pixels": values, "max": biggest, "mean": total / values if values else 0.0}


def verify_split(split_dir: Path, release_file: Path | None = None, reference: Path | None = None) -> VerifyReport:
    """Compare ``split_dir`` (a complete split directory) with its pinned release entry."""
    split_dir = Path(split_dir)
    m = _manifest(split_dir)
    version, split, size_name = m["version"], m["split"], m["size_name"]
    rel = load_release(version.split("+")[0], release_file)
    prefix_of = None
    if size_name == "custom" and size_name not in rel.get("splits", {}).get(split, {}):
        pinned_size, entry = prefix_entry(rel, split, m["files"])  # generate --size N: the first N rows
        prefix_of = (pinned_size, entry["size"])
    else:
        entry = release_entry(rel, split, size_name)
    shards = [_check_shard(split_dir, f) for f in entry["files"]]
    first = next((safe_member(split_dir, f["path"]) for f in entry["files"]
                  if safe_member(split_dir, f["path"]).is_file()), None)
    here = (shard_software(first) if first is not None else None) or {}
    release = dict(entry.get("software", {}), renderer=entry.get("renderer", {}).get("device"))
    identical = {f["path"]: f["sha256"] for f, c in zip(entry["files"], shards) if c.status == "identical"}
    layout = layout_problems(split_dir, m, entry["files"] if prefix_of is None else None, identical)
    verdict = _verdict(shards, release)
    report = VerifyReport(version, split, size_name, "layout" if layout and verdict == "match" else verdict,
                          shards, here, release, entry_revision(entry),
                          (entry.get("generator_version"), m.get("generator_version")), prefix_of=prefix_of,
                          layout=layout)
    if reference is not None and report.verdict == "pixels":
        report.pixel_diff = _pixel_diff(split_dir, Path(reference), shards)
    return report
