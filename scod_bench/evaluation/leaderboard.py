"""Leaderboard JSON (schema ``schemas/leaderboard.schema.json``): submit, validate, render (no simulator).

``submit`` runs the evaluator itself (numbers in a submission are never trusted),
refuses a dataset/version mismatch and an exact duplicate, records the entry's track, training data and
the release revision of the scored split, and rewrites the file atomically under a lock file
(``<path>.lock``), so concurrent submits all land. ``retire`` flags the entries of a checkpoint that leaves
the tree as ablations and records in their notes its sha256 and the commit that restores it.
"""

from __future__ import annotations

import base64
import datetime as _dt
import hashlib
import html
import json
import re
import stat
import urllib.parse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.core.split_roles import MAIN_TEST_SPLITS, TEST_SPLITS
from scod_bench.data.manifest import sha256_of
from scod_bench.data.release import load_release, matching_revision, official_train

from .evaluate import HEADLINE, EvalConfig, evaluate_with_scores
from .tuple_scores import TupleScores, read_scores

SCHEMA_PATH = Path(__file__).parent / "schemas" / "leaderboard.schema.json"
SCHEMA_VERSION = 2
"""2 added track, training_data, release, ablation and method.short_name (1 had trained_on_official_train)."""
DEFAULT_PATH = Path("leaderboard/leaderboard.json")
SHORT_NAME_MAX = 40
"""Longest ``method.short_name``: the name in tables and charts."""
TRACKS = ("standard", "open")
MIGRATED_TRAINING_DATA = "not stated (entry of leaderboard schema 1)"
"""The training data of an evaluated entry migrated from schema 1, which did not record it."""
REPORTED_NOTE = "reported in the paper, different data (iGibson), not reproduced here"
PAPER = "Caselles-Dupre, Garcia-Ortiz, Filliat: SCOD, CoRL 2021, Table 1"
METRIC_TITLES = {"movable_iou": "movable IoU", "immovable_accuracy": "immovable acc.",
                 "free_space_accuracy": "free-space acc.", "balanced_accuracy": "balanced acc."}
REFERENCE_DATE = "2026-12-15T00:00:00+00:00"
"""When the reference rows were entered."""
# The paper's Table 1 (Caselles-Dupre et al., CoRL 2021): (method, comparable split, IoU, immovable, free space)
PAPER_TABLE1 = (
    ("FlowNet (paper)", "test-id", 0.86, 0.619, 0.958),
    ("RAFT (paper)", "test-id", 0.97, 0.904, 0.961),
    ("FlowNet (paper)", "test-gen", 0.61, 0.750, 0.993),
    ("RAFT (paper)", "test-gen", 0.84, 0.909, 0.986),
)


class LeaderboardError(ScodError):
    """An invalid leaderboard file or a refused submission."""


@dataclass(frozen=True)
class Method:
    """Who is submitted: ``short_name`` (at most 40 characters; default ``name`` when that is short enough)
    is shown in tables and charts, the rest in the method's details."""

    name: str
    description: str = ""
    url: str | None = None
    parameters: int | None = None
    short_name: str | None = None


@dataclass(frozen=True)
class Submission:
    """A submit request: the evaluator scores ``predictions`` against ``data`` itself.

    ``training_data``: the split names (or free-text items) the method was trained on, ``()`` for none;
    ``track``: "standard" or "open", None to derive it (standard when every item is an official training
    split of the release); ``ablation``: a variant or training stage, kept out of the main table."""

    predictions: Path
    data: Path
    method: Method
    submitter: str = ""
    notes: str = ""
    training_data: tuple[str, ...] | list[str] | None = None
    track: str | None = None
    ablation: bool = False


def load_schema() -> dict[str, Any]:
    return json.loads(SCHEMA_PATH.read_text())


def validate(doc: Any, name: str = "leaderboard") -> None:
    """Raise ``LeaderboardError`` naming ``name`` and the first schema violation (formats checked too)."""
    import jsonschema

    cls = jsonschema.Draft202012Validator
    errors = sorted(cls(load_schema(), format_checker=cls.FORMAT_CHECKER).iter_errors(doc), key=lambda e: e.path)
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.absolute_path) or "(top level)"
        raise LeaderboardError(f"{name} does not match its schema at {where[:120]}: {e.message[:200]}")


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def _metric(value: float) -> dict[str, Any]:
    return {"value": value, "ci": None, "n": None}


def reference_entries() -> list[dict[str, Any]]:
    """The paper's Table 1 rows, marked as reported, not reproduced."""
    return [{
        "kind": "reported",
        "method": {"name": name, "short_name": name, "description": f"{name.split()[0]} mask predictor; {PAPER}",
                   "url": None, "parameters": None},
        "dataset": {"name": "scod-paper-igibson", "version": "corl2021", "split": split, "size": None,
                    "size_name": None, "manifest_sha256": None},
        "metrics": {"movable_iou": _metric(i), "immovable_accuracy": _metric(a), "free_space_accuracy": _metric(f)},
        "evaluator": None, "predictions_sha256": None, "date": REFERENCE_DATE,
        "submitter": "scod-bench maintainers", "notes": REPORTED_NOTE,
        "track": None, "training_data": None, "release": None, "ablation": False,
    } for name, split, i, a, f in PAPER_TABLE1]


def new_leaderboard(dataset: str = "scod-bench", version: str = "v1") -> dict[str, Any]:
    return {"schema_version": SCHEMA_VERSION, "dataset": dataset, "version": version, "entries": reference_entries()}


def migrate(doc: dict[str, Any]) -> dict[str, Any]:
    """A schema-1 document as schema 2 (in place): ``trained_on_official_train`` (never checked) is dropped;
    evaluated entries become open-track with training data "not stated" (resubmit or edit them to state it),
    release null, not ablations; short names are the names (cut to 40 characters with "…")."""
    for e in doc.get("entries", []):
        e.pop("trained_on_official_train", None)
        m = e.get("method", {})
        name = str(m.get("name", ""))
        short = name if len(name) <= SHORT_NAME_MAX else name[:SHORT_NAME_MAX - 1].rstrip() + "…"
        e["method"] = {"name": name, "short_name": short, **{k: v for k, v in m.items() if k != "name"}}
        evaluated = e.get("kind") == "evaluated"
        e.setdefault("track", "open" if evaluated else None)
        e.setdefault("training_data", [MIGRATED_TRAINING_DATA] if evaluated else None)
        e.setdefault("release", None)
        e.setdefault("ablation", False)
    doc["schema_version"] = SCHEMA_VERSION
    return doc


def load(path: str | Path) -> dict[str, Any]:
    """The leaderboard at ``path``, validated; a schema-1 document is migrated (``migrate``) in memory."""
    p = Path(path)
    try:
        doc = json.loads(p.read_bytes())
    except FileNotFoundError:
        raise LeaderboardError(f"leaderboard {p} does not exist; submit once to create it or pass --leaderboard")
    except IsADirectoryError:
        raise LeaderboardError(f"leaderboard {p} is a directory; pass the leaderboard JSON file") from None
    except OSError as exc:
        raise LeaderboardError(f"leaderboard {p} cannot be read ({exc.strerror})") from None
    except RecursionError:
        raise LeaderboardError(f"leaderboard {p} is nested too deeply to be a leaderboard") from None
    except ValueError as exc:  # invalid JSON, invalid UTF-8, an integer past the digit limit
        raise LeaderboardError(f"leaderboard {p} is not valid JSON ({str(exc)[:160]})") from None
    version = doc.get("schema_version") if isinstance(doc, dict) else None
    if version == 1:
        if not isinstance(doc.get("entries", []), list) or not all(isinstance(e, dict) for e in doc.get("entries", [])):
            raise LeaderboardError(f"leaderboard {p}: schema 1 'entries' must be an array of objects")
        doc = migrate(doc)
    elif isinstance(version, int) and version > SCHEMA_VERSION:
        raise LeaderboardError(f"leaderboard {p} has schema_version {version}; this scod-bench reads "
                               f"{SCHEMA_VERSION}: upgrade scod-bench")
    validate(doc, f"leaderboard {p}")
    return doc


def short_name_of(method: Method) -> str:
    """``method.short_name``, else its name when at most 40 characters; a LeaderboardError otherwise."""
    if method.short_name is None:
        if len(method.name) > SHORT_NAME_MAX:
            raise LeaderboardError(f"the method name is {len(method.name)} characters; give --short-name "
                                   f"(at most {SHORT_NAME_MAX}) for the tables and charts")
        return method.name
    short = method.short_name
    if not short.strip():
        raise LeaderboardError("--short-name must not be empty")
    if len(short) > SHORT_NAME_MAX:
        raise LeaderboardError(f"--short-name {short!r} is {len(short)} characters; at most {SHORT_NAME_MAX}")
    return short


URL_MAX = 2000
"""Longest ``method.url`` accepted."""


def url_of(method: Method) -> str | None:
    """``method.url`` when it is an http(s) address (the only kind the pages link); a LeaderboardError
    otherwise (``javascript:``, ``data:``, relative paths, spaces or quotes)."""
    if method.url is None:
        return None
    if link_target(method.url) is None:
        raise LeaderboardError(f"--url must be an http:// or https:// address of at most {URL_MAX} characters "
                               f"without spaces or quotes, got {method.url[:80]!r}")
    return method.url


def link_target(url: Any) -> str | None:
    """``url`` if a page may link it: a string, http or https with a host, no whitespace, control
    characters, quotes or angle brackets; else None (the pages then show it as text)."""
    if not isinstance(url, str) or len(url) > URL_MAX or re.search(r"[\s\x00-\x1f\x7f<>\"'`\\]", url):
        return None
    parts = urllib.parse.urlsplit(url)
    return url if parts.scheme in ("http", "https") and parts.netloc else None


def track_of(training_data: list[str], track: str | None, version: str) -> str:
    """The entry's track: ``track`` checked against ``training_data`` (standard allows only the official
    training splits of ``version``'s release), or derived from it when None."""
    official = official_train(version)
    outside = [t for t in training_data if t not in official]
    if track is None:
        return "open" if outside else "standard"
    if track not in TRACKS:
        raise LeaderboardError(f"--track must be standard or open, got {track!r}")
    if track == "standard" and outside:
        raise LeaderboardError(f"--track standard allows training only on {version}'s official training split(s) "
                               f"({', '.join(official)}); {', '.join(outside)} is not one: use --track open")
    return track


def release_of(data: Path, version: str) -> str | None:
    """``"<version> r<revision>"`` of the pinned release entry ``data`` is: its shards byte for byte, or else
    row for row (``verify``'s "matches": the same split made on another CPU records another machine in its
    shards). None when the data match no pinned entry (or ``version`` is a variant, which is not pinned)."""
    if "+" in version:
        return None
    release = load_release(version)
    revision = matching_revision(data, release)
    if revision is None:
        from scod_bench.data.verify import verify_split

        try:
            report = verify_split(data)
        except ScodError:  # a split (or size) the release does not pin
            return None
        revision = report.revision if report.verdict == "match" else None
    return None if revision is None else f"{version} r{revision}"


def content_of(entry: dict[str, Any]) -> str | None:
    """What an entry was scored on, for pairing entries tuple by tuple: its release revision, split and size
    when the data were the release (bytes or rows), else the manifest's sha256."""
    d = entry["dataset"]
    if entry.get("release"):
        return f"{entry['release']} {d.get('split')} {d.get('size_name')} {d.get('size')}"
    return d.get("manifest_sha256")


def make_entry(sub: Submission, report: dict[str, Any], track: str, release: str | None) -> dict[str, Any]:
    d, ev = report["dataset"], report["evaluator"]
    return {
        "kind": "evaluated",
        "method": {"name": sub.method.name, "short_name": short_name_of(sub.method),
                   "description": sub.method.description, "url": url_of(sub.method),
                   "parameters": sub.method.parameters},
        "dataset": {k: d[k] for k in ("name", "version", "split", "size", "size_name", "manifest_sha256")},
        "metrics": report["metrics"],
        "evaluator": {"name": ev["name"], "version": ev["version"], "protocol": ev["protocol"]},
        "predictions_sha256": report["predictions"]["sha256"],
        "date": _now(), "submitter": sub.submitter, "notes": sub.notes,
        "track": track, "training_data": list(sub.training_data or []), "release": release,
        "ablation": bool(sub.ablation),
    }


def submit(sub: Submission, path: str | Path = DEFAULT_PATH, cfg: EvalConfig = EvalConfig(),
           lock_timeout_s: float = 120.0) -> dict[str, Any]:
    """Evaluate and append one entry; returns the entry. Creates the file (with the paper rows) if missing."""
    from filelock import FileLock, Timeout

    if not sub.method.name.strip():
        raise LeaderboardError("--name must not be empty")
    short = short_name_of(sub.method)
    if sub.training_data is None:
        raise LeaderboardError("state what the method was trained on: --training-data SPLIT[,SPLIT...] (split "
                               "names or free text; 'none' for a method without training)")
    if sub.track is not None and sub.track not in TRACKS:
        raise LeaderboardError(f"--track must be standard or open, got {sub.track!r}")
    p = Path(path)
    if p.is_file() and not p.stat().st_mode & stat.S_IWUSR:
        raise LeaderboardError(f"leaderboard {p} is read-only (mode {stat.S_IMODE(p.stat().st_mode):o}); make it "
                               "writable (chmod u+w) to submit to it, or pass another --leaderboard")
    report, scores = evaluate_with_scores(sub.predictions, sub.data, cfg)
    version = report["dataset"]["version"]
    track = track_of(list(sub.training_data), sub.track, version)
    entry = make_entry(sub, report, track, release_of(sub.data, version))
    validate({"schema_version": SCHEMA_VERSION, "dataset": "-", "version": "-", "entries": [entry]})
    p.parent.mkdir(parents=True, exist_ok=True)
    try:
        with FileLock(str(p) + ".lock", timeout=lock_timeout_s):
            doc = load(p) if p.exists() else new_leaderboard(entry["dataset"]["name"], entry["dataset"]["version"])
            ds = entry["dataset"]
            if (ds["name"], ds["version"]) != (doc["dataset"], doc["version"]):
                raise LeaderboardError(f"{p} ranks {doc['dataset']} {doc['version']} but --data holds "
                                       f"{ds['name']} {ds['version']}; use a leaderboard for that version")
            for old in doc["entries"]:
                if (old.get("predictions_sha256") == entry["predictions_sha256"]
                        and old["dataset"].get("manifest_sha256") == ds["manifest_sha256"]):
                    raise LeaderboardError(f"these predictions for {ds['version']}/{ds['split']} are already on {p} "
                                           f"(method {old['method']['name']!r}, {old['date']})")
                if old["method"]["short_name"] == short and old["method"]["name"] != sub.method.name:
                    raise LeaderboardError(f"short name {short!r} is already used by {old['method']['name']!r} on "
                                           f"{p}; choose another --short-name")
            rel = f"scores/{scores_file_name(entry)}"
            try:
                scores.write_parquet(p.parent / rel, dict(entry["dataset"], method=entry["method"]["name"],
                                                          predictions_sha256=entry["predictions_sha256"]))
                entry["scores"] = {"path": rel, "sha256": sha256_of(p.parent / rel)}
                doc["entries"].append(entry)
                validate(doc)
                write_atomic(p, json.dumps(doc, indent=1) + "\n", fsync=True)
            except OSError as exc:  # no orphan scores file beside an unchanged leaderboard
                (p.parent / rel).unlink(missing_ok=True)
                raise LeaderboardError(f"cannot write {exc.filename or p} ({exc.strerror}); nothing was "
                                       "submitted") from None
    except Timeout:
        raise LeaderboardError(f"could not lock {p}.lock within {lock_timeout_s:.0f} s; is another submit stuck?")
    return entry


def backfill_scores(predictions: Path, data: Path, path: str | Path = DEFAULT_PATH, cfg: EvalConfig = EvalConfig(),
                    lock_timeout_s: float = 120.0) -> list[dict[str, Any]]:
    """Attach per-tuple scores to the entries that were submitted without them, from their predictions
    regenerated: every evaluated entry on the same (version, split, size) whose predictions sha256 equals
    this file's and whose recorded metrics this evaluation reproduces exactly (values and CIs; so the
    tuples and labels are the same even if the split directory was regenerated). Returns those entries."""
    from filelock import FileLock, Timeout

    report, scores = evaluate_with_scores(predictions, data, cfg)
    d, sha = report["dataset"], report["predictions"]["sha256"]
    p = Path(path)
    try:
        with FileLock(str(p) + ".lock", timeout=lock_timeout_s):
            doc = load(p)
            same = [e for e in doc["entries"] if e["kind"] == "evaluated" and e.get("predictions_sha256") == sha
                    and (e["dataset"]["version"], e["dataset"]["split"], e["dataset"]["size"])
                    == (d["version"], d["split"], d["size"])]
            if not same:
                raise LeaderboardError(f"no entry on {d['version']}/{d['split']} ({d['size']} tuples) in {p} has these "
                                       f"predictions (sha256 {sha[:12]}...); submit them instead")
            for e in same:
                if any(e["metrics"].get(k) != v for k, v in report["metrics"].items() if k in e["metrics"]):
                    raise LeaderboardError(f"{predictions} re-scores {e['method']['name']!r} differently from its entry "
                                           "(other tuples or labels in --data?); nothing attached")
            for e in same:
                rel = f"scores/{scores_file_name(e)}"
                scores.write_parquet(p.parent / rel, dict(e["dataset"], method=e["method"]["name"],
                                                          predictions_sha256=sha))
                e["scores"] = {"path": rel, "sha256": sha256_of(p.parent / rel)}
            validate(doc)
            write_atomic(p, json.dumps(doc, indent=1) + "\n", fsync=True)
    except Timeout:
        raise LeaderboardError(f"could not lock {p}.lock within {lock_timeout_s:.0f} s; is another submit stuck?")
    return same


RETIRED_NOTE = ("Checkpoint {path} (sha256 {sha256}), retired from the tree on {date}: "
                "git show {commit}:{path} > {file}")
"""Appended to the notes of an entry whose checkpoint has left the tree: how to get the exact file back."""


@dataclass(frozen=True)
class Retirement:
    """A checkpoint that leaves the tree: ``path`` (repo-relative, e.g. ``baselines/checkpoints/x.pt``), its
    ``sha256`` (64 hex) and a ``commit`` (7-40 hex) that still holds it; the entries of the methods named
    ``short_names`` were scored with it. ``rename``: new short name for them (one short name only)."""

    path: str
    sha256: str
    commit: str
    short_names: tuple[str, ...]
    rename: str | None = None
    date: str | None = None
    """YYYY-MM-DD; default today (UTC)."""


def retire(ret: Retirement, path: str | Path = DEFAULT_PATH, lock_timeout_s: float = 120.0) -> list[dict[str, Any]]:
    """Flag every evaluated entry of ``ret.short_names`` as an ablation, rename it if asked, and append
    ``RETIRED_NOTE`` to its notes (once: entries already noted for this file are left as they are), under
    the leaderboard's lock. Returns the entries changed. Refuses unknown short names and a rename onto a
    short name another method uses."""
    from filelock import FileLock, Timeout

    if not re.fullmatch(r"[0-9a-f]{64}", ret.sha256):
        raise LeaderboardError(f"sha256 must be 64 lowercase hex digits, got {ret.sha256!r}")
    if not re.fullmatch(r"[0-9a-f]{7,40}", ret.commit):
        raise LeaderboardError(f"--commit must be a commit hash (7-40 hex digits), got {ret.commit!r}")
    if ret.rename is not None and len(ret.short_names) != 1:
        raise LeaderboardError("--rename needs exactly one --short-name: the entries it renames")
    note = RETIRED_NOTE.format(path=ret.path, sha256=ret.sha256, date=ret.date or _now()[:10], commit=ret.commit,
                               file=Path(ret.path).name)
    p = Path(path)
    try:
        with FileLock(str(p) + ".lock", timeout=lock_timeout_s):
            doc = load(p)
            evaluated = [e for e in doc["entries"] if e["kind"] == "evaluated"]
            for short in ret.short_names:
                if not any(e["method"]["short_name"] == short for e in evaluated):
                    known = ", ".join(sorted({repr(e["method"]["short_name"]) for e in evaluated}))
                    raise LeaderboardError(f"no entry has the short name {short!r} in {p}; short names there: {known}")
            mine = [e for e in evaluated if e["method"]["short_name"] in ret.short_names]
            if ret.rename is not None:
                names = {e["method"]["name"] for e in mine}
                taken = [e for e in doc["entries"] if e["method"].get("short_name") == ret.rename
                         and e["method"]["name"] not in names]
                if taken:
                    raise LeaderboardError(f"short name {ret.rename!r} is already used by "
                                           f"{taken[0]['method']['name']!r} on {p}; choose another --rename")
            changed = []
            for e in mine:
                before = (e["ablation"], e["method"]["short_name"], e["notes"])
                e["ablation"] = True
                if ret.rename is not None:
                    e["method"]["short_name"] = ret.rename
                if f"git show {ret.commit}:{ret.path} " not in (e["notes"] or ""):
                    head = (e["notes"] or "").rstrip()
                    e["notes"] = f"{head}{'' if not head or head.endswith('.') else '.'} {note}".strip()
                if (e["ablation"], e["method"]["short_name"], e["notes"]) != before:
                    changed.append(e)
            if changed:
                validate(doc)
                write_atomic(p, json.dumps(doc, indent=1) + "\n", fsync=True)
    except Timeout:
        raise LeaderboardError(f"could not lock {p}.lock within {lock_timeout_s:.0f} s; is another submit stuck?")
    return changed


def scores_file_name(entry: dict[str, Any]) -> str:
    """``<split>-<size name>-<method slug>-<predictions sha256, 12 hex>.parquet``: unique per entry."""
    d = entry["dataset"]
    slug = re.sub(r"[^a-z0-9]+", "-", entry["method"]["name"].lower()).strip("-")[:60] or "method"
    return f"{d['split']}-{d['size_name'] or d['size']}-{slug}-{entry['predictions_sha256'][:12]}.parquet"


def entry_scores(entry: dict[str, Any], base: Path) -> TupleScores | None:
    """The per-tuple scores of ``entry`` (files under ``base``, the leaderboard's folder), checked against
    the sha256 the entry records; None if the entry has none. Raises if the file is missing or altered."""
    ref = entry.get("scores")
    if not ref:
        return None
    path = base / ref["path"]
    if not path.is_file():
        raise LeaderboardError(f"{path}: the per-tuple scores of {entry['method']['name']!r} are missing")
    if sha256_of(path) != ref["sha256"]:
        raise LeaderboardError(f"{path}: does not match the sha256 its entry records (altered or replaced)")
    return read_scores(path)[0]


def find_entry(doc: dict[str, Any], split: str, size_name: str, name: str) -> dict[str, Any]:
    """The latest evaluated entry named ``name`` (its method's name or the short name the tables show) on
    (split, size name)."""
    here = [e for e in doc["entries"] if e["kind"] == "evaluated" and e["dataset"]["split"] == split
            and str(e["dataset"]["size_name"] or e["dataset"]["size"]) == size_name]
    named = [e for e in here if e["method"]["name"] == name] or [e for e in here if e["method"]["short_name"] == name]
    if not named:
        known = ", ".join(sorted({repr(e["method"]["name"]) for e in here})) or "none"
        raise LeaderboardError(f"no entry named {name!r} on {split} ({size_name}); entries there: {known}")
    return max(named, key=lambda e: e["date"])


def compare_entries(path: str | Path, split: str, size_name: str, names: list[str], cfg=None) -> dict[str, Any]:
    """``compare`` on stored entries: methods 2..k against the first, from their per-tuple scores."""
    from .compare import CompareConfig, compare_scores

    p = Path(path)
    doc = load(p)
    scored, dataset, first = [], None, None
    for name in names:
        e = find_entry(doc, split, size_name, name)
        first = first or e
        if content_of(e) != content_of(first):
            raise LeaderboardError(
                f"entries {first['method']['name']!r} ({first.get('release') or 'unpinned'}) and {name!r} "
                f"({e.get('release') or 'unpinned'}) were scored on different content of {split} ({size_name}): "
                f"manifest sha256 {str(first['dataset'].get('manifest_sha256'))[:12]}… vs "
                f"{str(e['dataset'].get('manifest_sha256'))[:12]}…; compare entries of the same release "
                "(resubmit the older predictions on the current split)")
        sc = entry_scores(e, p.parent)
        if sc is None:
            raise LeaderboardError(f"entry {name!r} on {split} ({size_name}) has no per-tuple scores (submitted "
                                   "before they were kept); submit its predictions again to add them")
        scored.append((f"{p}#{e['scores']['path']}", e["predictions_sha256"], sc))
        dataset = dataset or {k: e["dataset"][k] for k in ("name", "version", "split", "size", "manifest_sha256")}
    return compare_scores(list(names), scored, dataset, cfg or CompareConfig())


def size_breakdown(rows: list[dict[str, Any]], path: Path | None) -> tuple[list[str], list[dict[str, Any]]]:
    """Movable IoU by moved-object size (the evaluator's ``SIZE_BINS``) of each main-table row on each of
    ``MAIN_SPLITS``, from the entries' per-tuple scores under ``path``'s folder: (bin names, one
    ``{"row", "splits": {split: [(iou or None, n), ...]}}`` per row that has scores). Empty without ``path``."""
    from .evaluate import SIZE_BIN_NAMES, size_bins

    names = list(SIZE_BIN_NAMES)
    if path is None:
        return names, []
    out = []
    for row in rows:
        splits = {}
        for split in MAIN_SPLITS:
            e = row["entries"].get(split)
            try:
                sc = entry_scores(e, Path(path).parent) if e is not None and e["kind"] == "evaluated" else None
            except ScodError:
                sc = None
            if sc is not None:
                splits[split] = [(float(sc.pair_iou[m].mean()) if m.any() else None, int(m.sum()))
                                 for _, m in size_bins(sc.moved_size, sc.truth)]
        if splits:
            out.append({"row": row, "splits": splits})
    return names, out


SIZE_NOTE = ("Movable IoU of the moved tuples whose true masks cover that share of the image (mean of the two "
             "masks), tuples in parentheses; from the entries' per-tuple scores.")


MARK_RESAMPLES = 2000
"""Paired-bootstrap resamples behind the rendered significance marks (fixed seed: the marks are reproducible)."""


def significance_marks(doc: dict[str, Any], path: Path | None, alpha: float = 0.05) -> dict[int, dict[str, Any]]:
    """Per table, each evaluated entry with per-tuple scores is compared (movable IoU, paired bootstrap)
    with the best entry before it by date scored on the same split content (manifest sha256); Holm's correction over that table's comparisons. ``path``: the
    leaderboard file (its scores lie under its folder; the reproducing ``command`` names it as given).
    Returns ``{id(entry): {"vs": name, "vs_short", "delta", "ci", "p", "p_holm", "significant", "command"}}``."""
    if path is None:
        return {}
    base = Path(path).parent
    from .compare import CompareConfig, holm, paired_movable_iou
    from .metrics import BootstrapConfig

    cfg = CompareConfig(BootstrapConfig(resamples=MARK_RESAMPLES))
    marks: dict[int, dict[str, Any]] = {}
    for entries in _tables(doc).values():
        rows = []
        for e in sorted((e for e in entries if e["kind"] == "evaluated" and e.get("scores")), key=lambda e: e["date"]):
            try:
                rows.append((e, entry_scores(e, base)))
            except ScodError:  # missing or altered scores file: no mark
                continue
        bests, made = {}, []  # the best entry so far per split content (tuples of one release revision)
        for e, sc in rows:
            content = content_of(e)
            best = bests.get(content)
            if best is not None and sc.ids == best[1].ids and e["method"]["name"] != best[0]["method"]["name"]:
                m = paired_movable_iou(best[1], sc, cfg)
                if m is not None:
                    d = e["dataset"]
                    made.append((e, {"vs": best[0]["method"]["name"], "vs_short": best[0]["method"]["short_name"],
                                     "delta": m["delta"], "ci": m["ci"], "p": m["p"],
                                     "command": f"scod-bench compare --leaderboard {path} --split {d['split']} "
                                                f"--size {d['size_name'] or d['size']} "
                                                f"\"{best[0]['method']['name']}\" \"{e['method']['name']}\""}))
            v = e["metrics"]["movable_iou"]["value"]
            if v is not None and (best is None or v > best[0]["metrics"]["movable_iou"]["value"]):
                bests[content] = (e, sc)
        for (e, mark), adj in zip(made, holm([m["p"] for _, m in made])):
            marks[id(e)] = dict(mark, p_holm=adj, significant=bool(adj < alpha and mark["delta"] > 0),
                                comparisons=len(made))
    return marks


# ---------------------------------------------------------------- rendering


SPLIT_ORDER = TEST_SPLITS
"""Tables are shown in this order (other splits after them, by name); within a split, full before
numbered prefixes (largest first) before mini."""
MAIN_SPLITS = MAIN_TEST_SPLITS
"""The main table's splits (movable IoU and balanced accuracy side by side); the other three follow it."""
PAGES = ("main", "ablations")
ABLATIONS_PAGE = "ablations.md"
"""The Markdown page of the entries outside the main table, beside the main page (README.md)."""


def _table_order(title: str, size: int | None, size_name: str | None) -> tuple:
    split = title.split(" ")[0]
    rank = SPLIT_ORDER.index(split) if split in SPLIT_ORDER else len(SPLIT_ORDER)
    return (rank, split, {"full": 0, "mini": 2}.get(size_name or "", 1), -(size or 0))


def _revision(release: str | None) -> int:
    """2 for "v1 r2"; 0 for an unpinned entry (its table after the release's)."""
    tail = (release or "").rsplit(" r", 1)
    return int(tail[1]) if len(tail) == 2 and tail[1].isdigit() else 0


def _tables(doc: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """Entries grouped by table: "<split> (<size_name>, <n> tuples[, <release>])" for evaluated rows, the newest
    release first; reported rows join every table of the split they compare with (and get one of their own if
    none exists). Ordered by ``SPLIT_ORDER``."""
    tables: dict[str, list[dict[str, Any]]] = {}
    order: dict[str, tuple] = {}
    evaluated = [e for e in doc["entries"] if e["kind"] == "evaluated"]
    for e in evaluated:  # one table per content: entries of two release revisions are never ranked together
        d = e["dataset"]
        release = f", {e['release']}" if e.get("release") else ""
        title = f"{d['split']} ({d['size_name'] or d['size']}, {d['size']} tuples{release})"
        tables.setdefault(title, []).append(e)
        order[title] = (*_table_order(title, d["size"], d["size_name"]), -_revision(e.get("release")))
    for e in doc["entries"]:
        if e["kind"] != "reported":
            continue
        keys = [k for k in tables if k.split(" ")[0] == e["dataset"]["split"]] or [e["dataset"]["split"]]
        for k in keys:
            tables.setdefault(k, []).append(e)
            order.setdefault(k, (*_table_order(k, None, "full"), 0))
    return dict(sorted(tables.items(), key=lambda kv: order[kv[0]]))


def _size_label(e: dict[str, Any]) -> str:
    return str(e["dataset"]["size_name"] or e["dataset"]["size"])


def release_rank(release: str | None) -> int:
    """The revision number of a release label ("v1 r2" -> 2); 0 for None."""
    m = re.search(r" r(\d+)$", release or "")
    return int(m.group(1)) if m else 0


def main_table(doc: dict[str, Any], main_size: str = "full") -> list[dict[str, Any]]:
    """The main table's methods: every non-ablation evaluated method with entries on the ``main_size`` test
    splits, as ``{"name", "entries": {split: entry}, "latest": the latest of those entries}`` where each split's
    entry is the one of the newest release (latest date among those); the others are superseded. In order of
    first submission."""
    rows: dict[str, dict[str, dict[str, Any]]] = {}
    for e in doc["entries"]:
        if (e["kind"] == "evaluated" and not e["ablation"] and _size_label(e) == main_size
                and e["dataset"]["split"] in SPLIT_ORDER):
            here = rows.setdefault(e["method"]["name"], {})
            old = here.get(e["dataset"]["split"])
            if old is None or (release_rank(e["release"]), e["date"]) >= (release_rank(old["release"]), old["date"]):
                here[e["dataset"]["split"]] = e
    return [{"name": name, "entries": entries, "latest": max(entries.values(), key=lambda e: e["date"])}
            for name, entries in rows.items()]


def entry_roles(doc: dict[str, Any], main_size: str = "full") -> dict[int, str]:
    """``{id(entry): role}``: "main table", "reference" (the paper's rows), "ablation", "superseded" (an entry
    of a newer release is in the main table), "<size> split" (not ``main_size``) or "other split"."""
    chosen = {id(e) for row in main_table(doc, main_size) for e in row["entries"].values()}
    roles = {}
    for e in doc["entries"]:
        if e["kind"] == "reported":
            roles[id(e)] = "reference"
        elif id(e) in chosen:
            roles[id(e)] = "main table"
        elif e["ablation"]:
            roles[id(e)] = "ablation"
        elif _size_label(e) != main_size:
            roles[id(e)] = f"{_size_label(e)} split"
        elif e["dataset"]["split"] in SPLIT_ORDER:
            roles[id(e)] = "superseded"
        else:
            roles[id(e)] = "other split"
    return roles


def _methods(doc: dict[str, Any], main_size: str) -> dict[str, dict[str, Any]]:
    """Per method name (order of first entry): its latest entry's method, track and training data, its entries,
    whether it is in the main table, and a unique anchor ("m-..." main table, "a-..." others)."""
    main = {row["name"] for row in main_table(doc, main_size)}
    out: dict[str, dict[str, Any]] = {}
    used: set[str] = set()
    for e in doc["entries"]:
        if e["kind"] != "evaluated":
            continue
        info = out.get(e["method"]["name"])
        if info is None:
            name = e["method"]["name"]
            slug = re.sub(r"[^a-z0-9]+", "-", e["method"]["short_name"].lower().replace("δ", " delta ")
                          .replace("+", " plus ")).strip("-") or "method"
            base = anchor = ("m-" if name in main else "a-") + slug
            k = 2
            while anchor in used:
                anchor, k = f"{base}-{k}", k + 1
            used.add(anchor)
            info = out[name] = {"entries": [], "anchor": anchor, "main": name in main}
        info["entries"].append(e)
        if e["date"] >= info.get("latest", {"date": ""})["date"]:
            info["latest"] = e
    return out


def _sort_key(metric: str):
    def key(e: dict[str, Any]):
        v = e["metrics"].get(metric, {}).get("value")
        return (e["kind"] != "evaluated", -(v if v is not None else -1.0))
    return key


def _row_order(rows: list[dict[str, Any]], metric: str) -> list[dict[str, Any]]:
    """Main-table rows by track (standard first), then ``metric`` on test-id (best first)."""
    def key(row):
        e = row["entries"].get(MAIN_SPLITS[0])
        v = (e["metrics"].get(metric) or {}).get("value") if e else None
        track = row["latest"]["track"]
        return (TRACKS.index(track) if track in TRACKS else len(TRACKS), -(v if v is not None else -1.0))
    return sorted(rows, key=key)


def _reference_rows(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """The paper's rows grouped by method: ``{"name", "entries": {split: entry}}``, best test-id IoU first."""
    rows: dict[str, dict[str, dict[str, Any]]] = {}
    for e in doc["entries"]:
        if e["kind"] == "reported":
            rows.setdefault(e["method"]["name"], {})[e["dataset"]["split"]] = e
    out = [{"name": n, "entries": r} for n, r in rows.items()]
    return sorted(out, key=lambda r: -((r["entries"].get(MAIN_SPLITS[0]) or {}).get("metrics", {})
                                       .get("movable_iou", {}).get("value") or 0.0))


def format_metric(m: dict[str, Any] | None, pct: bool) -> str:
    """A metric as "value [lo, hi]" (percent when ``pct``); "–" when undefined."""
    if not m or m.get("value") is None:
        return "–"
    v, ci = m["value"], m.get("ci")
    s = f"{100 * v:.1f} %" if pct else f"{v:.3f}"
    if ci:
        s += f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]" if pct else f" [{ci[0]:.3f}, {ci[1]:.3f}]"
    return s


def _value(m: dict[str, Any] | None, pct: bool) -> str:
    """A metric's value alone (no CI); "–" when undefined."""
    return format_metric({"value": m.get("value")} if m else None, pct)


def _md_text(s: Any) -> str:
    """Text from an entry as inert Markdown: HTML escaped, and the characters that open a link or an
    image (``[``, ``]``) or escape one (``\\``) backslash-escaped, so a name is never a live link."""
    s = html.escape(str(s), quote=False).replace("\\", "\\\\").replace("[", "\\[").replace("]", "\\]")
    return s.replace("|", "\\|").replace("\n", " ")


def _mark_text(mark: dict[str, Any]) -> str:
    return (f"Δ movable IoU {mark['delta']:+.3f} [{mark['ci'][0]:+.3f}, {mark['ci'][1]:+.3f}] vs "
            f"{mark['vs_short']} (the best before it), paired bootstrap p {mark['p']:.4f}, Holm over "
            f"{mark['comparisons']} comparison(s) {mark['p_holm']:.4f}")


def _training_text(e: dict[str, Any]) -> str:
    data = e.get("training_data")
    if data is None:
        return "–"
    return ", ".join(data) if data else "none (no training; parameters tuned on val)"


def _params(e: dict[str, Any]) -> str:
    p = e["method"].get("parameters")
    return f"{p:,}" if p is not None else "–"


def _releases(entries) -> str:
    rels = sorted({e["release"] for e in entries if e.get("release")}, key=release_rank, reverse=True)
    return ", ".join(rels) or "–"


def _check(sort: str, page: str) -> None:
    if sort not in HEADLINE:
        raise LeaderboardError(f"--sort must be one of {', '.join(HEADLINE)}, got {sort!r}")
    if page not in PAGES:
        raise LeaderboardError(f"--page must be one of {', '.join(PAGES)}, got {page!r}")


INTRO = ("**standard** track: trained only on the release's official training split(s) (`official_train` in "
         "`splits/<version>/release.json`), model selection on `val`; **open** track: any other training data, "
         "named in the method's details. Compare entries of the same track only (protocol: docs/evaluation.md, "
         "section Tracks).")


def _md_main(doc: dict[str, Any], sort: str, main_size: str, path: Path | None = None) -> str:
    methods = _methods(doc, main_size)
    rows = _row_order(main_table(doc, main_size), sort)
    refs = _reference_rows(doc)
    out = [f"# scod-bench leaderboard ({_md_text(doc['dataset'])} {_md_text(doc['version'])})", "",
           f"Written by `scod-bench leaderboard` from `leaderboard.json`; every evaluated row was scored by "
           f"`scod-bench submit`. One row per method on the {_md_text(main_size)} test splits, each split's entry "
           f"from the newest release it was scored on; sorted by track, then {METRIC_TITLES[sort]} on "
           f"{MAIN_SPLITS[0]} (`--sort` to change). {INTRO} *Italic rows: {REPORTED_NOTE}.* CIs, all metrics "
           f"and notes: [method details](#method-details). Ablations, superseded and reduced-size entries: "
           f"[{ABLATIONS_PAGE}]({ABLATIONS_PAGE}).", "",
           f"## {' and '.join(MAIN_SPLITS)} ({_md_text(main_size)})", "",
           "| method | track | params | release | "
           + " | ".join(f"{s} {METRIC_TITLES[m]}" for s in MAIN_SPLITS for m in ("movable_iou", "balanced_accuracy"))
           + " |", "|---|---|---|---|" + "---|" * 2 * len(MAIN_SPLITS)]

    def cells(row, splits):
        return [_value(row["entries"][s]["metrics"].get(m) if s in row["entries"] else None, m != "movable_iou")
                for s in splits for m in ("movable_iou", "balanced_accuracy")]

    for row in rows:
        info, latest = methods[row["name"]], row["latest"]
        out.append(f"| [{_md_text(latest['method']['short_name'])}](#{info['anchor']}) | {latest['track']} | "
                   f"{_params(latest)} | {_releases(row['entries'].values())} | " + " | ".join(cells(row, MAIN_SPLITS))
                   + " |")
    for row in refs:
        c = [f"*{x}*" if x != "–" else x for x in cells(row, MAIN_SPLITS)]
        out.append(f"| *[{_md_text(row['name'])}](#reference-rows)* | *reference* | – | *other data (iGibson)* | "
                   + " | ".join(c) + " |")
    others = SPLIT_ORDER[len(MAIN_SPLITS):]
    out += ["", f"## {', '.join(others)} ({_md_text(main_size)})", "",
            "| method | track | " + " | ".join(f"{s} {METRIC_TITLES[m]}" for s in others
                                              for m in ("movable_iou", "balanced_accuracy")) + " |",
            "|---|---|" + "---|" * 2 * len(others)]
    for row in rows:
        info, latest = methods[row["name"]], row["latest"]
        out.append(f"| [{_md_text(latest['method']['short_name'])}](#{info['anchor']}) | {latest['track']} | "
                   + " | ".join(cells(row, others)) + " |")
    bins, by_size = size_breakdown(rows, path)
    if by_size:
        out += ["", f"## Movable IoU by moved-object size ({_md_text(main_size)})", "", SIZE_NOTE, "",
                "| method | split | " + " | ".join(bins) + " |", "|---|---|" + "---|" * len(bins)]
        for r in by_size:
            latest = r["row"]["latest"]
            for split, cells in r["splits"].items():
                out.append(f"| {_md_text(latest['method']['short_name'])} | {split} | "
                           + " | ".join("–" if v is None else f"{v:.3f} ({n})" for v, n in cells) + " |")
    out += ["", "## Method details", ""]
    for row in rows:
        out += _md_details(methods[row["name"]], [row["entries"][s] for s in SPLIT_ORDER if s in row["entries"]])
    if refs:
        out += ['<a id="reference-rows"></a>', "", "### Reference rows (the paper)", "",
                f"{', '.join(_md_text(r['name']) for r in refs)}: {_md_text(PAPER)}; {REPORTED_NOTE}.", "",
                "| method | split | " + " | ".join(METRIC_TITLES[m] for m in HEADLINE) + " |",
                "|---|---|" + "---|" * len(HEADLINE)]
        out += [f"| *{_md_text(r['name'])}* | {s} | " + " | ".join(_value(e["metrics"].get(m), m != "movable_iou")
                                                                     for m in HEADLINE) + " |"
                for r in refs for s, e in r["entries"].items()]
    return "\n".join(out).rstrip("\n") + "\n"


def _md_details(info: dict[str, Any], entries: list[dict[str, Any]]) -> list[str]:
    """A method's details section: name, description, track, training data, its ``entries`` with CIs, notes."""
    latest = max(entries, key=lambda e: e["date"]) if entries else info["latest"]
    m = latest["method"]
    out = [f'<a id="{info["anchor"]}"></a>', "", f"### {_md_text(m['short_name'])}", ""]
    facts = [f"**{_md_text(m['name'])}**" + (f": {_md_text(m['description'])}" if m["description"] else ""),
             f"track: {latest['track']}; training data: {_md_text(_training_text(latest))}; parameters: "
             f"{_params(latest)}" + ("; ablation" if latest["ablation"] else "")]
    if link_target(m.get("url")):
        facts.append(f"code: <{m['url']}>")
    elif m.get("url"):
        facts.append(f"code (not linked): {_md_text(m['url'])}")
    facts.append(f"submitter: {_md_text(latest['submitter']) or '–'}")
    out += [f"- {f}" for f in facts] + [""]
    if entries:
        out += ["| split | release | " + " | ".join(METRIC_TITLES[k] for k in (*HEADLINE, "balanced_accuracy"))
                + " | tuples | date | predictions sha256 |", "|---|---|" + "---|" * (len(HEADLINE) + 4)]
        for e in entries:
            d = e["dataset"]
            out.append(f"| {d['split']} ({_md_text(_size_label(e))}) | {e['release'] or '–'} | "
                       + " | ".join(format_metric(e["metrics"].get(k), k != "movable_iou")
                                    for k in (*HEADLINE, "balanced_accuracy"))
                       + f" | {d['size']} | {e['date'][:10]} | `{e['predictions_sha256']}` |")
        out.append("")
    notes = list(dict.fromkeys(e["notes"] for e in (entries or info["entries"]) if e["notes"]))
    if notes:
        out += ["Notes:", ""] + [f"- {_md_text(n)}" for n in notes] + [""]
    return out


def _md_ablations(doc: dict[str, Any], sort: str, path: Path | None, main_size: str) -> str:
    marks = significance_marks(doc, path)
    roles = entry_roles(doc, main_size)
    methods = _methods(doc, main_size)
    out = [f"# scod-bench leaderboard: ablations and all entries ({_md_text(doc['dataset'])} "
           f"{_md_text(doc['version'])})", "",
           f"Written by `scod-bench leaderboard --page ablations`; the main table is [README.md](README.md). Every "
           f"entry of `leaderboard.json`, one table per split, size and release revision, sorted by "
           f"{METRIC_TITLES[sort]}; column *entry*: in the main table, an ablation (a variant or training stage of "
           f"a method), superseded (an entry of a newer release is in the main table), a reduced-size split, or a "
           f"reference row. {INTRO} *Italic "
           f"rows: {REPORTED_NOTE}.* ▲: significantly better movable IoU than the best entry before it (paired "
           "bootstrap on the same tuples, p < 0.05 after Holm's correction; comparisons listed under each table).",
           ""]
    for title, entries in _tables(doc).items():
        notes = []
        out += [f"## {_md_text(title)}", "",
                "| method | entry | track | release | " + " | ".join(METRIC_TITLES[m] for m in HEADLINE)
                + " | params | date |", "|---|---|---|---|" + "---|" * len(HEADLINE) + "---|---|"]
        for e in sorted(entries, key=_sort_key(sort)):
            if e["kind"] == "reported":
                row = [f"*[{_md_text(e['method']['short_name'])}](README.md#reference-rows)*", "*reference*", "–",
                       "*other data (iGibson)*", *(f"*{format_metric(e['metrics'].get(m), m != 'movable_iou')}*"
                                                   for m in HEADLINE), "–", f"*{e['date'][:10]}*"]
                out.append("| " + " | ".join(row) + " |")
                continue
            info = methods[e["method"]["name"]]
            target = f"README.md#{info['anchor']}" if info["main"] else f"#{info['anchor']}"
            name = f"[{_md_text(e['method']['short_name'])}]({target})"
            mark = marks.get(id(e))
            if mark and mark["significant"]:
                notes.append(f"- ▲ {_md_text(e['method']['short_name'])}: {_md_text(_mark_text(mark))}; "
                             f"`{mark['command']}`")
                name += " ▲"
            row = [name, roles[id(e)], e["track"], e["release"] or "–",
                   *(format_metric(e["metrics"].get(m), m != "movable_iou") for m in HEADLINE),
                   _params(e), e["date"][:10]]
            out.append("| " + " | ".join(row) + " |")
        out.append("")
        if notes:
            out += [*notes, ""]
    out += ["## Methods outside the main table", ""]
    for info in methods.values():
        if not info["main"]:
            out += _md_details(info, [])
    return "\n".join(out).rstrip("\n") + "\n"


def render_markdown(doc: dict[str, Any], sort: str = "movable_iou", path: Path | None = None, page: str = "main",
                    main_size: str = "full") -> str:
    """Markdown ``page``: "main" (README.md: one row per method on the ``main_size`` test splits, the other
    splits, method details) or "ablations" (ablations.md: every entry, one table per split, size and release revision; with
    ``path``, the leaderboard file with its ``scores/`` beside it, entries significantly better than the best
    before them are marked ▲ and their comparison is listed under the table)."""
    _check(sort, page)
    return _md_main(doc, sort, main_size, path) if page == "main" else _md_ablations(doc, sort, path, main_size)


_SORT_JS = """
document.querySelectorAll("th[data-col]").forEach(function (th) {
  th.addEventListener("click", function () {
    var table = th.closest("table"), body = table.tBodies[0], col = +th.dataset.col;
    var desc = th.dataset.desc !== "1"; th.dataset.desc = desc ? "1" : "0";
    Array.from(body.rows).sort(function (a, b) {
      var x = parseFloat(a.cells[col].dataset.v), y = parseFloat(b.cells[col].dataset.v);
      x = isNaN(x) ? -1 : x; y = isNaN(y) ? -1 : y; return desc ? y - x : x - y;
    }).forEach(function (r) { body.appendChild(r); });
  });
});
"""


_SELECT_JS = """
document.getElementById("split-select").addEventListener("change", function (ev) {
  location.hash = ev.target.value;
});
function openTarget() {
  var t = location.hash && document.getElementById(location.hash.slice(1));
  if (t && t.tagName === "DETAILS") { t.open = true; }
}
window.addEventListener("hashchange", openTarget); openTarget();
"""


def text_width(s: str, font_px: float) -> float:
    """A generous estimate of the width of ``s`` in a sans-serif font of ``font_px`` pixels (wider per character
    than DejaVu Sans and Verdana), so that a label area sized with it holds the whole label."""
    w = 0.0
    for ch in s:
        if ch == " ":
            w += 0.36
        elif ch in "iljtf.,:;|!'()[]·-/":
            w += 0.46
        elif ch in "mwMW@%+":
            w += 1.0
        elif ch.isupper():
            w += 0.84
        else:
            w += 0.68
    return 1.1 * w * font_px


def _chart_svg(bars: list[tuple[str, str, dict[str, Any]]], refs: list[tuple[str, float]], css: str = "chart",
               split: str = "") -> str:
    """Inline SVG: movable IoU with its 95 % CI per bar (``(method name, label, metric)``, best first) and each
    reference ``(label, value)`` as a dashed, labelled line; the label area fits the longest label."""
    esc = html.escape
    bars = sorted((b for b in bars if b[2].get("value") is not None), key=lambda b: -b[2]["value"])
    if not bars:
        return ""
    font, plot_w, row_h = 11, 360, 20
    label_w = max(80.0, max(text_width(label, font) for _, label, _ in bars) + 12)
    top = 24 + 13 * len(refs)
    h = top + row_h * len(bars) + 24
    width = label_w + plot_w + 60
    x = lambda v: label_w + plot_w * max(0.0, min(1.0, v))  # noqa: E731
    parts = [f'<svg class="{css}" data-split="{esc(split)}" width="{width:.0f}" height="{h}" role="img" '
             f'aria-label="movable IoU with 95 % CI per method">',
             f'<text x="{label_w:.1f}" y="14" font-size="12">movable IoU (95 % CI)</text>']
    for t in (0.0, 0.25, 0.5, 0.75, 1.0):
        parts.append(f'<line x1="{x(t):.1f}" x2="{x(t):.1f}" y1="{top - 4}" y2="{h - 20}" stroke="#ddd"/>'
                     f'<text x="{x(t):.1f}" y="{h - 6}" font-size="10" text-anchor="middle">{t:g}</text>')
    for k, (name, label, m) in enumerate(bars):
        y = top + k * row_h
        ci = m.get("ci") or [m["value"], m["value"]]
        parts.append(f'<g class="bar" data-method="{esc(name)}" data-v="{m["value"]:.6f}">'
                     f'<text class="label" x="{label_w - 6:.1f}" y="{y + 13}" font-size="{font}" text-anchor="end">'
                     f'{esc(label)}</text>'
                     f'<rect x="{label_w:.1f}" y="{y + 3}" width="{x(m["value"]) - label_w:.1f}" '
                     f'height="{row_h - 6}" fill="#6a8fc7"/>'
                     f'<line x1="{x(ci[0]):.1f}" x2="{x(ci[1]):.1f}" y1="{y + row_h / 2}" y2="{y + row_h / 2}" '
                     f'stroke="#222" stroke-width="1.5"/>'
                     f'<text x="{x(ci[1]) + 4:.1f}" y="{y + 13}" font-size="10">{m["value"]:.3f}</text></g>')
    for k, (label, v) in enumerate(sorted(refs, key=lambda r: -r[1])):  # highest on top: labels cross no line
        text, y = f"{label} {v:.3f}", 28 + 13 * k
        tw = text_width(text, 10)
        anchor, tx = ("end", x(v) - 4) if x(v) - 4 - tw >= 0 else ("start", x(v) + 4)
        parts.append(f'<g class="ref" data-method="{esc(label)}" data-v="{v:.6f}">'
                     f'<line x1="{x(v):.1f}" x2="{x(v):.1f}" y1="{y - 9}" y2="{h - 20}" stroke="#b0413e" '
                     f'stroke-width="1.5" stroke-dasharray="5 3"/>'
                     f'<text x="{tx:.1f}" y="{y}" font-size="10" fill="#b0413e" text-anchor="{anchor}">'
                     f'{esc(text)}</text></g>')
    parts.append("</svg>")
    return "".join(parts)


def _refs_of(entries: list[dict[str, Any]]) -> list[tuple[str, float]]:
    return [(e["method"]["short_name"], e["metrics"]["movable_iou"]["value"]) for e in entries
            if e["kind"] == "reported" and e["metrics"]["movable_iou"].get("value") is not None]


def _html_details(info: dict[str, Any], entries: list[dict[str, Any]]) -> str:
    """A method's ``<details>``: full name, description, track, training data, entries with CIs, notes."""
    esc = html.escape
    latest = max(entries, key=lambda e: e["date"]) if entries else info["latest"]
    m = latest["method"]
    facts = [f"track: {esc(latest['track'])}", f"training data: {esc(_training_text(latest))}",
             f"parameters: {esc(_params(latest))}", f"submitter: {esc(latest['submitter'] or '–')}"]
    if latest["ablation"]:
        facts.append("ablation")
    if link_target(m.get("url")):
        facts.append(f'code: <a href="{esc(m["url"])}" rel="nofollow noopener">{esc(m["url"])}</a>')
    elif m.get("url"):
        facts.append(f"code (not linked): {esc(str(m['url']))}")
    parts = [f'<details id="{info["anchor"]}"><summary><b>{esc(m["short_name"])}</b> — {esc(m["name"])}</summary>',
             f"<p>{esc(m['description'])}</p>" if m["description"] else "",
             "<ul>" + "".join(f"<li>{f}</li>" for f in facts) + "</ul>"]
    if entries:
        keys = (*HEADLINE, "balanced_accuracy")
        parts.append("<table><thead><tr><th>split</th><th>release</th>"
                     + "".join(f"<th>{esc(METRIC_TITLES[k])}</th>" for k in keys)
                     + "<th>tuples</th><th>date</th><th>predictions sha256</th></tr></thead><tbody>")
        for e in entries:
            d = e["dataset"]
            parts.append(f"<tr><td>{esc(d['split'])} ({esc(_size_label(e))})</td><td>{esc(e['release'] or '–')}</td>"
                         + "".join(f"<td>{esc(format_metric(e['metrics'].get(k), k != 'movable_iou'))}</td>"
                                   for k in keys)
                         + f"<td>{d['size']}</td><td>{esc(e['date'][:10])}</td>"
                         f"<td><code>{esc(e['predictions_sha256'])}</code></td></tr>")
        parts.append("</tbody></table>")
    notes = list(dict.fromkeys(e["notes"] for e in (entries or info["entries"]) if e["notes"]))
    if notes:
        parts.append("<p>Notes:</p><ul>" + "".join(f"<li>{esc(n)}</li>" for n in notes) + "</ul>")
    return "".join(parts) + "</details>"


def _csp_meta(script: str) -> str:
    """A Content-Security-Policy that lets the page's own inline ``script`` run (by its sha256) and nothing
    else: no other script, handler or ``javascript:`` URL, no external resource, no form, no base."""
    digest = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
    return ('<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; '
            f"script-src 'sha256-{digest}'; style-src 'unsafe-inline'; img-src data:; base-uri 'none'; "
            "form-action 'none'\">")


def render_html(doc: dict[str, Any], path: Path | None = None, main_size: str = "full",
                sort: str = "movable_iou") -> str:
    """Static page, no external resources; every text value escaped. First the main table (one row per method
    on the ``main_size`` test splits) with a chart per main split (the paper's numbers as dashed reference
    lines), the other splits and each method's details; then every entry: a selector jumps to a split's
    section, each with a chart and a table (click a metric header to sort); with ``path`` (the leaderboard
    file, its ``scores/`` beside it), significance marks link to their comparison."""
    _check(sort, "main")
    esc = html.escape
    marks = significance_marks(doc, path)
    roles = entry_roles(doc, main_size)
    methods = _methods(doc, main_size)
    rows = _row_order(main_table(doc, main_size), sort)
    refs = _reference_rows(doc)
    tables = _tables(doc)
    pairs = [(s, m) for s in MAIN_SPLITS for m in ("movable_iou", "balanced_accuracy")]
    others = [(s, m) for s in SPLIT_ORDER[len(MAIN_SPLITS):] for m in ("movable_iou", "balanced_accuracy")]

    def cell(row, s, m):
        metric = row["entries"][s]["metrics"].get(m) if s in row["entries"] else None
        v = (metric or {}).get("value")
        return f'<td data-v="{esc(str(v))}">{esc(_value(metric, m != "movable_iou"))}</td>'

    def name_cell(row):
        info, m = methods[row["name"]], row["latest"]["method"]
        return f'<td title="{esc(m["name"])}"><a href="#{info["anchor"]}">{esc(m["short_name"])}</a></td>'

    options = "".join(f'<option value="{_anchor(t)}">{esc(t)}</option>' for t in tables)
    script = _SORT_JS + _SELECT_JS
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', _csp_meta(script),
             f"<title>scod-bench leaderboard {esc(doc['version'])}</title>",
             "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin-bottom:1em}"
             "td,th{border:1px solid #ccc;padding:4px 8px}th[data-col]{cursor:pointer}"
             "tr.reported td{font-style:italic;color:#555}.mark{color:#0a7a2f;font-weight:bold;"
             "text-decoration:none}section{margin-bottom:2.5em}details{margin:0.6em 0}"
             "summary{cursor:pointer}svg.chart{display:block;margin:0.5em 0}</style></head><body>",
             f"<h1>scod-bench leaderboard ({esc(doc['dataset'])} {esc(doc['version'])})</h1>",
             f"<p>Evaluated rows were scored by <code>scod-bench submit</code>. The main table has one row per "
             f"method on the {esc(main_size)} test splits, each split's entry from the newest release it was scored "
             f"on, sorted by track, then {esc(METRIC_TITLES[sort])} on {MAIN_SPLITS[0]}; click a metric header to "
             f"sort. <b>standard</b> track: trained only on the release's official training split(s), model "
             f"selection on <code>val</code>; <b>open</b> track: any other training data, named in the method's "
             f"details. Compare entries of the same track only. Italic rows: {esc(REPORTED_NOTE)}; their numbers "
             f'are the dashed lines of the charts. <a href="#all-entries">Ablations and all entries</a>.</p>',
             f'<h2 id="main">{esc(" and ".join(MAIN_SPLITS))} ({esc(main_size)})</h2>']
    for s in MAIN_SPLITS:
        bars = [(r["name"], r["latest"]["method"]["short_name"], r["entries"][s]["metrics"]["movable_iou"])
                for r in rows if s in r["entries"]]
        ref_lines = [(r["name"], r["entries"][s]["metrics"]["movable_iou"]["value"]) for r in refs if s in r["entries"]]
        chart = _chart_svg(bars, ref_lines, "chart main-chart", s)
        if chart:
            parts.append(f"<h3>{esc(s)}</h3>{chart}")
    parts.append('<table id="main-table"><thead><tr><th>method</th><th>track</th><th>params</th><th>release</th>'
                 + "".join(f'<th data-col="{4 + k}">{esc(s)} {esc(METRIC_TITLES[m])}</th>'
                           for k, (s, m) in enumerate(pairs))
                 + "</tr></thead><tbody>")
    for row in rows:
        latest = row["latest"]
        parts.append(f'<tr class="evaluated" data-method="{esc(row["name"])}">{name_cell(row)}'
                     f"<td>{esc(latest['track'])}</td><td>{esc(_params(latest))}</td>"
                     f"<td>{esc(_releases(row['entries'].values()))}</td>"
                     + "".join(cell(row, s, m) for s, m in pairs) + "</tr>")
    for row in refs:
        parts.append(f'<tr class="reported" data-method="{esc(row["name"])}"><td><a href="#reference-rows">'
                     f"{esc(row['name'])}</a></td><td>reference</td><td>–</td><td>other data (iGibson)</td>"
                     + "".join(cell(row, s, m) for s, m in pairs) + "</tr>")
    parts.append("</tbody></table>")
    parts.append(f'<h2 id="other-splits">{esc(", ".join(s for s in SPLIT_ORDER[len(MAIN_SPLITS):]))} '
                 f'({esc(main_size)})</h2><table id="other-table"><thead><tr><th>method</th><th>track</th>'
                 + "".join(f'<th data-col="{2 + k}">{esc(s)} {esc(METRIC_TITLES[m])}</th>'
                           for k, (s, m) in enumerate(others))
                 + "</tr></thead><tbody>")
    for row in rows:
        parts.append(f'<tr class="evaluated" data-method="{esc(row["name"])}">{name_cell(row)}'
                     f"<td>{esc(row['latest']['track'])}</td>" + "".join(cell(row, s, m) for s, m in others) + "</tr>")
    parts.append("</tbody></table>")
    bins, by_size = size_breakdown(rows, path)
    if by_size:
        parts.append(f'<h2 id="by-size">Movable IoU by moved-object size ({esc(main_size)})</h2><p>{esc(SIZE_NOTE)}</p>'
                     '<table id="size-table"><thead><tr><th>method</th><th>split</th>'
                     + "".join(f"<th>{esc(b)}</th>" for b in bins) + "</tr></thead><tbody>")
        for r in by_size:
            for split, cells in r["splits"].items():
                parts.append(f"<tr><td>{esc(r['row']['latest']['method']['short_name'])}</td><td>{esc(split)}</td>"
                             + "".join("<td>–</td>" if v is None else f"<td>{v:.3f} ({n})</td>" for v, n in cells)
                             + "</tr>")
        parts.append("</tbody></table>")
    parts.append('<h2 id="details">Method details</h2>')
    for row in rows:
        shown = [row["entries"][s] for s in SPLIT_ORDER if s in row["entries"]]
        parts.append(_html_details(methods[row["name"]], shown))
    if refs:
        parts.append(f'<details id="reference-rows"><summary><b>Reference rows (the paper)</b></summary><p>'
                     f"{esc(', '.join(r['name'] for r in refs))}: {esc(PAPER)}; {esc(REPORTED_NOTE)}.</p></details>")

    parts += ['<h2 id="all-entries">Ablations and all entries</h2>',
              "<p>Every entry, one section per split and size: in the main table, an ablation (a variant or training "
              "stage of a method), superseded (an entry of a newer release is in the main table), a reduced-size "
              "split, or a reference row. ▲: significantly better movable IoU than the best entry before it (paired "
              "bootstrap on the same tuples, p &lt; 0.05 after Holm's correction); it links to the comparison.</p>",
              f'<p><label for="split-select">Split: </label><select id="split-select">{options}</select></p>']
    for title, entries in tables.items():
        anchor, notes = _anchor(title), []
        bars = [(e["method"]["name"], e["method"]["short_name"], e["metrics"]["movable_iou"]) for e in entries
                if e["kind"] == "evaluated"]
        parts.append(f'<section class="split" id="{anchor}"><h3>{esc(title)}</h3>{_chart_svg(bars, _refs_of(entries))}'
                     "<table><thead><tr><th>method</th><th>entry</th><th>track</th><th>release</th>"
                     + "".join(f'<th data-col="{k + 4}" data-metric="{m}">{esc(METRIC_TITLES[m])}</th>'
                               for k, m in enumerate(HEADLINE))
                     + "<th>params</th><th>date</th></tr></thead><tbody>")
        for e in sorted(entries, key=_sort_key("movable_iou")):
            metrics = "".join(f'<td data-v="{esc(str((e["metrics"].get(m) or {}).get("value")))}">'
                              f'{esc(format_metric(e["metrics"].get(m), m != "movable_iou"))}</td>' for m in HEADLINE)
            if e["kind"] == "reported":
                parts.append(f'<tr class="reported"><td><a href="#reference-rows">{esc(e["method"]["short_name"])}</a>'
                             f"</td><td>reference</td><td>–</td><td>other data (iGibson)</td>{metrics}<td>–</td>"
                             f"<td>{esc(e['date'][:10])}</td></tr>")
                continue
            info = methods[e["method"]["name"]]
            name = f'<a href="#{info["anchor"]}">{esc(e["method"]["short_name"])}</a>'
            mark = marks.get(id(e))
            if mark and mark["significant"]:
                cid = f"{anchor}-cmp-{len(notes)}"
                name += f' <a class="mark" href="#{cid}" title="{esc(_mark_text(mark))}">▲</a>'
                notes.append(f'<li id="{cid}">▲ {esc(e["method"]["short_name"])}: {esc(_mark_text(mark))}; '
                             f'<code>{esc(mark["command"])}</code></li>')
            parts.append(f'<tr class="evaluated{" ablation" if e["ablation"] else ""}" '
                         f'data-method="{esc(e["method"]["name"])}"><td title="{esc(e["method"]["name"])}">{name}</td>'
                         f"<td>{esc(roles[id(e)])}</td><td>{esc(e['track'])}</td><td>{esc(e['release'] or '–')}</td>"
                         f"{metrics}<td>{esc(_params(e))}</td><td>{esc(e['date'][:10])}</td></tr>")
        parts.append("</tbody></table>" + (f'<ul class="comparisons">{"".join(notes)}</ul>' if notes else "")
                     + "</section>")
    parts.append('<h2 id="other-methods">Methods outside the main table</h2>')
    parts += [_html_details(info, []) for info in methods.values() if not info["main"]]
    parts += [f"<script>{script}</script>", "</body></html>"]
    return "\n".join(parts) + "\n"


def _anchor(title: str) -> str:
    return "t-" + re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")


def render(doc: dict[str, Any], fmt: str, sort: str = "movable_iou", path: Path | None = None, page: str = "main",
           main_size: str = "full") -> str:
    """``doc`` as md (``page`` main or ablations), html (one page holding both) or json; ``path``: the
    leaderboard file (its ``scores/`` beside it) for the marks; ``main_size``: the size name the main table ranks."""
    if fmt == "md":
        return render_markdown(doc, sort, path, page, main_size)
    if fmt == "html":
        if page != "main":
            raise LeaderboardError("--page ablations is Markdown only; the HTML page holds the ablations too")
        return render_html(doc, path, main_size, sort)
    if fmt == "json":
        return json.dumps(doc, indent=1) + "\n"
    raise LeaderboardError(f"--format must be md, html or json, got {fmt!r}")
