"""The leaderboard store: its JSON (schema ``schemas/leaderboard.schema.json``) loaded, validated and
migrated; submit, backfill and retire; the stored entries and their per-tuple scores (no simulator). The
pages are in ``tables``, ``markdown_page`` and ``html_page``.

``submit`` runs the evaluator itself (numbers in a submission are never trusted),
refuses a dataset/version mismatch and an exact duplicate, records the entry's track, training data and
the release revision of the scored split, and rewrites the file atomically under a lock file
(``<path>.lock``), so concurrent submits all land. ``retire`` flags the entries of a checkpoint that leaves
the tree as ablations and records in their notes its sha256 and the commit that restores it.
"""

from __future__ import annotations

import datetime as _dt
import json
import re
import stat
import urllib.parse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.data.manifest import sha256_of
from scod_bench.data.release import load_release, matching_revision, official_train

from ..evaluate import EvalConfig, evaluate_with_scores
from ..tuple_scores import TupleScores, read_scores

SCHEMA_PATH = Path(__file__).parents[1] / "schemas" / "leaderboard.schema.json"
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

    bad = _non_finite(doc)
    if bad is not None:
        raise LeaderboardError(f"{name} holds a non-finite number ({bad[1]}) at {bad[0][:120] or '(top level)'}; "
                               "every number must be finite")
    cls = jsonschema.Draft202012Validator
    errors = sorted(cls(load_schema(), format_checker=cls.FORMAT_CHECKER).iter_errors(doc), key=lambda e: e.path)
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.absolute_path) or "(top level)"
        raise LeaderboardError(f"{name} does not match its schema at {where[:120]}: {e.message[:200]}")


def _non_finite(doc: Any, at: str = "") -> tuple[str, float] | None:
    """(path, value) of the first NaN or infinity in ``doc`` (JSON accepts them, the schema's bounds do not see
    them), None if every number is finite."""
    import math

    if isinstance(doc, float) and not math.isfinite(doc):
        return at, doc
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        found = _non_finite(v, f"{at}/{k}" if at else str(k))
        if found is not None:
            return found
    return None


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
        for i, e in enumerate(doc.get("entries", [])):
            if not isinstance(e.get("method", {}), dict):
                raise LeaderboardError(f"leaderboard {p}: schema 1 entries[{i}].method must be an object with a "
                                       f"name, got {json.dumps(e['method'])[:40]}")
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
           lock_timeout_s: float = 120.0, scored: tuple[dict[str, Any], TupleScores] | None = None) -> dict[str, Any]:
    """Evaluate and append one entry; returns the entry. Creates the file (with the paper rows) if missing.
    ``scored``: ``evaluate_with_scores(sub.predictions, sub.data, cfg)`` already made (on verified files)."""
    return submit_all([sub], path, cfg, lock_timeout_s, [scored])[0]


def _prepared(sub: Submission, cfg: EvalConfig,
              scored: tuple[dict[str, Any], TupleScores] | None) -> tuple[dict[str, Any], TupleScores]:
    """(entry without its scores file, per-tuple scores) of one submission, checked before anything is written."""
    if not sub.method.name.strip():
        raise LeaderboardError("--name must not be empty")
    if sub.training_data is None:
        raise LeaderboardError("state what the method was trained on: --training-data SPLIT[,SPLIT...] (split "
                               "names or free text; 'none' for a method without training)")
    if sub.track is not None and sub.track not in TRACKS:
        raise LeaderboardError(f"--track must be standard or open, got {sub.track!r}")
    report, scores = evaluate_with_scores(sub.predictions, sub.data, cfg) if scored is None else scored
    version = report["dataset"]["version"]
    track = track_of(list(sub.training_data), sub.track, version)
    entry = make_entry(sub, report, track, release_of(sub.data, version))
    validate({"schema_version": SCHEMA_VERSION, "dataset": "-", "version": "-", "entries": [entry]})
    return entry, scores


def _same_result(old: dict[str, Any], entry: dict[str, Any]) -> bool:
    """Two evaluated entries of the same scored split whose predictions are the same file, or score the same
    on every metric and CI (the same masks and outcomes, whatever the file's bytes)."""
    if old.get("dataset", {}).get("manifest_sha256") != entry["dataset"]["manifest_sha256"]:
        return False
    return old.get("predictions_sha256") == entry["predictions_sha256"] or old.get("metrics") == entry["metrics"]


def _check_against(doc: dict[str, Any], p: Path, entry: dict[str, Any], batch: list[dict[str, Any]]) -> None:
    """Refuse ``entry`` if it ranks another dataset, repeats a result already there (or earlier in the
    batch), or takes another method's short name."""
    ds = entry["dataset"]
    if (ds["name"], ds["version"]) != (doc["dataset"], doc["version"]):
        raise LeaderboardError(f"{p} ranks {doc['dataset']} {doc['version']} but --data holds "
                               f"{ds['name']} {ds['version']}; use a leaderboard for that version")
    short, name = entry["method"]["short_name"], entry["method"]["name"]
    for old in doc["entries"] + batch:
        if _same_result(old, entry):
            raise LeaderboardError(f"these predictions for {ds['version']}/{ds['split']} are already on {p} "
                                   f"(method {old['method']['name']!r}, {old['date']}): the same scores on the same "
                                   "split; nothing was submitted")
        if old["method"]["short_name"] == short and old["method"]["name"] != name:
            raise LeaderboardError(f"short name {short!r} is already used by {old['method']['name']!r} on "
                                   f"{p}; choose another --short-name")


def submit_all(subs: list[Submission], path: str | Path = DEFAULT_PATH, cfg: EvalConfig = EvalConfig(),
               lock_timeout_s: float = 120.0,
               scored: list[tuple[dict[str, Any], TupleScores] | None] | None = None) -> list[dict[str, Any]]:
    """Evaluate and append every submission's entry, or none: each is checked (duplicates against the file
    and against each other included) before the first scores file is written; the file is rewritten once."""
    from filelock import FileLock, Timeout

    prepared = [_prepared(sub, cfg, s) for sub, s in zip(subs, scored if scored is not None else [None] * len(subs))]
    p = Path(path)
    if p.is_file() and not p.stat().st_mode & stat.S_IWUSR:
        raise LeaderboardError(f"leaderboard {p} is read-only (mode {stat.S_IMODE(p.stat().st_mode):o}); make it "
                               "writable (chmod u+w) to submit to it, or pass another --leaderboard")
    p.parent.mkdir(parents=True, exist_ok=True)
    try:
        with FileLock(str(p) + ".lock", timeout=lock_timeout_s):
            first = prepared[0][0]["dataset"]
            doc = load(p) if p.exists() else new_leaderboard(first["name"], first["version"])
            batch: list[dict[str, Any]] = []
            for entry, _ in prepared:
                _check_against(doc, p, entry, batch)
                batch.append(entry)
            _write_entries(p, doc, prepared)
    except Timeout:
        raise LeaderboardError(f"could not lock {p}.lock within {lock_timeout_s:.0f} s; is another submit stuck?")
    return [entry for entry, _ in prepared]


def _write_entries(p: Path, doc: dict[str, Any], prepared: list[tuple[dict[str, Any], TupleScores]]) -> None:
    """Write each entry's scores file, then the leaderboard once; on a failure no orphan scores file stays."""
    written: list[Path] = []
    try:
        for entry, scores in prepared:
            rel = f"scores/{scores_file_name(entry)}"
            scores.write_parquet(p.parent / rel, dict(entry["dataset"], method=entry["method"]["name"],
                                                      predictions_sha256=entry["predictions_sha256"]))
            written.append(p.parent / rel)
            entry["scores"] = {"path": rel, "sha256": sha256_of(p.parent / rel)}
        doc["entries"].extend(entry for entry, _ in prepared)
        validate(doc)
        write_atomic(p, json.dumps(doc, indent=1) + "\n", fsync=True)
    except (OSError, LeaderboardError) as exc:
        for f in written:
            f.unlink(missing_ok=True)
        if isinstance(exc, LeaderboardError):
            raise
        raise LeaderboardError(f"cannot write {exc.filename or p} ({exc.strerror}); nothing was "
                               "submitted") from None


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
        raise LeaderboardError(f"{path}: the per-tuple scores of {entry['method']['name']!r} are missing; the "
                               "scores/ folder belongs with the leaderboard file: copy it beside it")
    if sha256_of(path) != ref["sha256"]:
        raise LeaderboardError(f"{path}: does not match the sha256 its entry records (altered or replaced)")
    return read_scores(path)[0]


def size_label(dataset: dict[str, Any]) -> str:
    """What ``--size`` names an entry's split by: its size name (mini, full), or its number of tuples for a
    split of another size (stored as size name ``custom``)."""
    name = dataset.get("size_name")
    return str(dataset["size"]) if name in (None, "", "custom") else str(name)


def missing_scores(doc: dict[str, Any], path: str | Path) -> list[dict[str, Any]]:
    """Entries whose per-tuple scores file is not under ``path``'s folder (a leaderboard copied without its
    ``scores/``): the pages leave their significance marks and size tables out."""
    base = Path(path).parent
    return [e for e in doc["entries"] if e.get("scores") and not (base / e["scores"]["path"]).is_file()]


def find_entry(doc: dict[str, Any], split: str, size_name: str, name: str) -> dict[str, Any]:
    """The latest evaluated entry named ``name`` (its method's name or the short name the tables show) on
    (split, size name)."""
    here = [e for e in doc["entries"] if e["kind"] == "evaluated" and e["dataset"]["split"] == split
            and size_label(e["dataset"]) == size_name]
    named = [e for e in here if e["method"]["name"] == name] or [e for e in here if e["method"]["short_name"] == name]
    if not named:
        known = ", ".join(sorted({repr(e["method"]["name"]) for e in here})) or "none"
        raise LeaderboardError(f"no entry named {name!r} on {split} (size {size_name}); entries there: {known}")
    return max(named, key=lambda e: e["date"])


def compare_entries(path: str | Path, split: str, size_name: str, names: list[str], cfg=None) -> dict[str, Any]:
    """``compare`` on stored entries: methods 2..k against the first, from their per-tuple scores."""
    from ..compare import CompareConfig, compare_scores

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
