"""Leaderboard JSON (schema ``schemas/leaderboard.schema.json``): submit, validate, render (no simulator).

``submit`` runs the evaluator itself (numbers in a submission are never trusted),
refuses a dataset/version mismatch and an exact duplicate, and rewrites the file
atomically under a lock file (``<path>.lock``), so concurrent submits all land.
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.data.manifest import sha256_of

from .evaluate import HEADLINE, EvalConfig, evaluate_with_scores
from .tuple_scores import TupleScores, read_scores

SCHEMA_PATH = Path(__file__).parent / "schemas" / "leaderboard.schema.json"
DEFAULT_PATH = Path("leaderboard/leaderboard.json")
REPORTED_NOTE = "reported in the paper, different data (iGibson), not reproduced here"
PAPER = "Caselles-Dupre, Garcia-Ortiz, Filliat: SCOD, CoRL 2021, Table 1"
METRIC_TITLES = {"movable_iou": "movable IoU", "immovable_accuracy": "immovable acc.",
                 "free_space_accuracy": "free-space acc."}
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
    """Who is submitted: shown in the tables."""

    name: str
    description: str = ""
    url: str | None = None
    parameters: int | None = None


@dataclass(frozen=True)
class Submission:
    """A submit request: the evaluator scores ``predictions`` against ``data`` itself."""

    predictions: Path
    data: Path
    method: Method
    submitter: str = ""
    notes: str = ""
    trained_on_official_train: bool | None = True


def load_schema() -> dict[str, Any]:
    return json.loads(SCHEMA_PATH.read_text())


def validate(doc: Any) -> None:
    """Raise ``LeaderboardError`` naming the first schema violation (formats checked too)."""
    import jsonschema

    cls = jsonschema.Draft202012Validator
    errors = sorted(cls(load_schema(), format_checker=cls.FORMAT_CHECKER).iter_errors(doc), key=lambda e: e.path)
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.absolute_path) or "(top level)"
        raise LeaderboardError(f"leaderboard does not match its schema at {where}: {e.message}")


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def _metric(value: float) -> dict[str, Any]:
    return {"value": value, "ci": None, "n": None}


def reference_entries() -> list[dict[str, Any]]:
    """The paper's Table 1 rows, marked as reported, not reproduced."""
    return [{
        "kind": "reported",
        "method": {"name": name, "description": f"{name.split()[0]} mask predictor; {PAPER}",
                   "url": None, "parameters": None},
        "dataset": {"name": "scod-paper-igibson", "version": "corl2021", "split": split, "size": None,
                    "size_name": None, "manifest_sha256": None},
        "metrics": {"movable_iou": _metric(i), "immovable_accuracy": _metric(a), "free_space_accuracy": _metric(f)},
        "evaluator": None, "predictions_sha256": None, "date": REFERENCE_DATE,
        "submitter": "scod-bench maintainers", "notes": REPORTED_NOTE, "trained_on_official_train": None,
    } for name, split, i, a, f in PAPER_TABLE1]


def new_leaderboard(dataset: str = "scod-bench", version: str = "v1") -> dict[str, Any]:
    return {"schema_version": 1, "dataset": dataset, "version": version, "entries": reference_entries()}


def load(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise LeaderboardError(f"leaderboard {p} does not exist; submit once to create it or pass --leaderboard")
    except json.JSONDecodeError as exc:
        raise LeaderboardError(f"leaderboard {p} is not valid JSON ({exc})") from None
    validate(doc)
    return doc


def make_entry(sub: Submission, report: dict[str, Any]) -> dict[str, Any]:
    d, ev = report["dataset"], report["evaluator"]
    return {
        "kind": "evaluated",
        "method": {"name": sub.method.name, "description": sub.method.description, "url": sub.method.url,
                   "parameters": sub.method.parameters},
        "dataset": {k: d[k] for k in ("name", "version", "split", "size", "size_name", "manifest_sha256")},
        "metrics": report["metrics"],
        "evaluator": {"name": ev["name"], "version": ev["version"], "protocol": ev["protocol"]},
        "predictions_sha256": report["predictions"]["sha256"],
        "date": _now(), "submitter": sub.submitter, "notes": sub.notes,
        "trained_on_official_train": sub.trained_on_official_train,
    }


def submit(sub: Submission, path: str | Path = DEFAULT_PATH, cfg: EvalConfig = EvalConfig(),
           lock_timeout_s: float = 120.0) -> dict[str, Any]:
    """Evaluate and append one entry; returns the entry. Creates the file (with the paper rows) if missing."""
    from filelock import FileLock, Timeout

    if not sub.method.name.strip():
        raise LeaderboardError("--name must not be empty")
    report, scores = evaluate_with_scores(sub.predictions, sub.data, cfg)
    entry = make_entry(sub, report)
    validate({"schema_version": 1, "dataset": "-", "version": "-", "entries": [entry]})
    p = Path(path)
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
            rel = f"scores/{scores_file_name(entry)}"
            scores.write_parquet(p.parent / rel, dict(entry["dataset"], method=entry["method"]["name"],
                                                      predictions_sha256=entry["predictions_sha256"]))
            entry["scores"] = {"path": rel, "sha256": sha256_of(p.parent / rel)}
            doc["entries"].append(entry)
            validate(doc)
            write_atomic(p, json.dumps(doc, indent=1) + "\n", fsync=True)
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
    """The latest evaluated entry named ``name`` on (split, size name)."""
    here = [e for e in doc["entries"] if e["kind"] == "evaluated" and e["dataset"]["split"] == split
            and str(e["dataset"]["size_name"] or e["dataset"]["size"]) == size_name]
    named = [e for e in here if e["method"]["name"] == name]
    if not named:
        known = ", ".join(sorted({repr(e["method"]["name"]) for e in here})) or "none"
        raise LeaderboardError(f"no entry named {name!r} on {split} ({size_name}); entries there: {known}")
    return max(named, key=lambda e: e["date"])


def compare_entries(path: str | Path, split: str, size_name: str, names: list[str], cfg=None) -> dict[str, Any]:
    """``compare`` on stored entries: methods 2..k against the first, from their per-tuple scores."""
    from .compare import CompareConfig, compare_scores

    p = Path(path)
    doc = load(p)
    scored, dataset = [], None
    for name in names:
        e = find_entry(doc, split, size_name, name)
        sc = entry_scores(e, p.parent)
        if sc is None:
            raise LeaderboardError(f"entry {name!r} on {split} ({size_name}) has no per-tuple scores (submitted "
                                   "before they were kept); submit its predictions again to add them")
        scored.append((f"{p}#{e['scores']['path']}", e["predictions_sha256"], sc))
        dataset = dataset or {k: e["dataset"][k] for k in ("name", "version", "split", "size", "manifest_sha256")}
    return compare_scores(list(names), scored, dataset, cfg or CompareConfig())


MARK_RESAMPLES = 2000
"""Paired-bootstrap resamples behind the rendered significance marks (fixed seed: the marks are reproducible)."""


def significance_marks(doc: dict[str, Any], path: Path | None, alpha: float = 0.05) -> dict[int, dict[str, Any]]:
    """Per table, each evaluated entry with per-tuple scores is compared (movable IoU, paired bootstrap)
    with the best entry before it by date; Holm's correction over that table's comparisons. ``path``: the
    leaderboard file (its scores lie under its folder; the reproducing ``command`` names it as given).
    Returns ``{id(entry): {"vs": name, "delta", "ci", "p", "p_holm", "significant", "command"}}``."""
    if path is None:
        return {}
    base = Path(path).parent
    from .compare import CompareConfig, compare_scores, holm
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
        best, made = None, []
        for e, sc in rows:
            if best is not None and sc.ids == best[1].ids and e["method"]["name"] != best[0]["method"]["name"]:
                rep = compare_scores([best[0]["method"]["name"], e["method"]["name"]],
                                     [("", "", best[1]), ("", "", sc)], {}, cfg)
                m = rep["comparisons"][0]["metrics"]["movable_iou"]
                if m is not None:
                    d = e["dataset"]
                    made.append((e, {"vs": best[0]["method"]["name"], "delta": m["delta"], "ci": m["ci"], "p": m["p"],
                                     "command": f"scod-bench compare --leaderboard {path} --split {d['split']} "
                                                f"--size {d['size_name'] or d['size']} "
                                                f"\"{best[0]['method']['name']}\" \"{e['method']['name']}\""}))
            v = e["metrics"]["movable_iou"]["value"]
            if v is not None and (best is None or v > best[0]["metrics"]["movable_iou"]["value"]):
                best = (e, sc)
        for (e, mark), adj in zip(made, holm([m["p"] for _, m in made])):
            marks[id(e)] = dict(mark, p_holm=adj, significant=bool(adj < alpha and mark["delta"] > 0),
                                comparisons=len(made))
    return marks


# ---------------------------------------------------------------- rendering


SPLIT_ORDER = ("test-id", "test-gen", "test-gen-scene", "test-gen-object", "test-gen-fov")
"""Tables are shown in this order (other splits after them, by name); within a split, full before
numbered prefixes (largest first) before mini."""


def _table_order(title: str, size: int | None, size_name: str | None) -> tuple:
    split = title.split(" ")[0]
    rank = SPLIT_ORDER.index(split) if split in SPLIT_ORDER else len(SPLIT_ORDER)
    return (rank, split, {"full": 0, "mini": 2}.get(size_name or "", 1), -(size or 0))


def _tables(doc: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """Entries grouped by table: "<split> (<size_name>)" for evaluated rows; reported rows join every table of
    the split they compare with (and get one of their own if none exists). Ordered by ``SPLIT_ORDER``."""
    tables: dict[str, list[dict[str, Any]]] = {}
    order: dict[str, tuple] = {}
    evaluated = [e for e in doc["entries"] if e["kind"] == "evaluated"]
    for e in evaluated:
        d = e["dataset"]
        title = f"{d['split']} ({d['size_name'] or d['size']}, {d['size']} tuples)"
        tables.setdefault(title, []).append(e)
        order[title] = _table_order(title, d["size"], d["size_name"])
    for e in doc["entries"]:
        if e["kind"] != "reported":
            continue
        keys = [k for k in tables if k.split(" ")[0] == e["dataset"]["split"]] or [e["dataset"]["split"]]
        for k in keys:
            tables.setdefault(k, []).append(e)
            order.setdefault(k, _table_order(k, None, "full"))
    return dict(sorted(tables.items(), key=lambda kv: order[kv[0]]))


def _anchor(title: str) -> str:
    return "t-" + re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")


def _sort_key(metric: str):
    def key(e: dict[str, Any]):
        v = e["metrics"].get(metric, {}).get("value")
        return (e["kind"] != "evaluated", -(v if v is not None else -1.0))
    return key


def format_metric(m: dict[str, Any] | None, pct: bool) -> str:
    """A metric as "value [lo, hi]" (percent when ``pct``); "–" when undefined."""
    if not m or m.get("value") is None:
        return "–"
    v, ci = m["value"], m.get("ci")
    s = f"{100 * v:.1f} %" if pct else f"{v:.3f}"
    if ci:
        s += f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]" if pct else f" [{ci[0]:.3f}, {ci[1]:.3f}]"
    return s


def _md_text(s: Any) -> str:
    return html.escape(str(s), quote=False).replace("|", "\\|").replace("\n", " ")


def _mark_text(mark: dict[str, Any]) -> str:
    return (f"Δ movable IoU {mark['delta']:+.3f} [{mark['ci'][0]:+.3f}, {mark['ci'][1]:+.3f}] vs "
            f"{mark['vs']} (the best before it), paired bootstrap p {mark['p']:.4f}, Holm over "
            f"{mark['comparisons']} comparison(s) {mark['p_holm']:.4f}")


def render_markdown(doc: dict[str, Any], sort: str = "movable_iou", path: Path | None = None) -> str:
    """Markdown tables; with ``path`` (the leaderboard file, its ``scores/`` beside it) entries significantly
    better than the best before them are marked ▲ and their comparison is listed under the table."""
    if sort not in HEADLINE:
        raise LeaderboardError(f"--sort must be one of {', '.join(HEADLINE)}, got {sort!r}")
    marks = significance_marks(doc, path)
    out = [f"# scod-bench leaderboard ({_md_text(doc['dataset'])} {_md_text(doc['version'])})", "",
           "Written by `scod-bench leaderboard` from `leaderboard.json`; every evaluated row was scored by "
           "`scod-bench submit`. Values with 95 % bootstrap CIs; sorted by "
           f"{METRIC_TITLES[sort]} (`--sort` to change). *Italic rows: {REPORTED_NOTE}.* ▲: significantly "
           "better movable IoU than the best entry before it (paired bootstrap on the same tuples, p < 0.05 "
           "after Holm's correction; comparisons listed under each table).", ""]
    for title, entries in _tables(doc).items():
        notes = []
        out += [f"## {_md_text(title)}", "",
                "| # | method | " + " | ".join(METRIC_TITLES[m] for m in HEADLINE)
                + " | params | official train only | submitter | date |",
                "|---|---|" + "---|" * len(HEADLINE) + "---|---|---|---|"]
        for rank, e in enumerate(sorted(entries, key=_sort_key(sort)), start=1):
            name = _md_text(e["method"]["name"])
            if e["method"].get("url"):
                name = f"[{name}]({_md_text(e['method']['url'])})"
            mark = marks.get(id(e))
            if mark and mark["significant"]:
                notes.append(f"- ▲ {_md_text(e['method']['name'])}: {_md_text(_mark_text(mark))}; "
                             f"`{mark['command']}`")
                name += " ▲"
            cells = [format_metric(e["metrics"].get(m), m != "movable_iou") for m in HEADLINE]
            params = e["method"].get("parameters")
            official = {True: "yes", False: "no", None: "–"}[e.get("trained_on_official_train")]
            row = [str(rank) if e["kind"] == "evaluated" else "ref", name, *cells,
                   f"{params:,}" if params is not None else "–", official,
                   _md_text(e["submitter"]) or "–", e["date"][:10]]
            if e["kind"] == "reported":
                row = [f"*{c}*" if c not in ("–", "") else c for c in row]
            out.append("| " + " | ".join(row) + " |")
        out.append("")
        if notes:
            out += [*notes, ""]
    return "\n".join(out).rstrip("\n") + "\n"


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
"""


def _chart_svg(entries: list[dict[str, Any]]) -> str:
    """Inline SVG: movable IoU per evaluated method with its 95 % CI, best first (no external resources)."""
    esc = html.escape
    rows = [e for e in sorted(entries, key=_sort_key("movable_iou"))
            if e["kind"] == "evaluated" and e["metrics"]["movable_iou"].get("value") is not None]
    if not rows:
        return ""
    label_w, plot_w, row_h, top = 230, 360, 20, 22
    h = top + row_h * len(rows) + 24
    x = lambda v: label_w + plot_w * max(0.0, min(1.0, v))  # noqa: E731
    parts = [f'<svg class="chart" width="{label_w + plot_w + 60}" height="{h}" '
             f'role="img" aria-label="movable IoU with 95 % CI per method">',
             f'<text x="{label_w}" y="14" font-size="12">movable IoU (95 % CI)</text>']
    for t in (0.0, 0.25, 0.5, 0.75, 1.0):
        parts.append(f'<line x1="{x(t):.1f}" x2="{x(t):.1f}" y1="{top - 4}" y2="{h - 20}" stroke="#ddd"/>'
                     f'<text x="{x(t):.1f}" y="{h - 6}" font-size="10" text-anchor="middle">{t:g}</text>')
    for k, e in enumerate(rows):
        m = e["metrics"]["movable_iou"]
        y = top + k * row_h
        ci = m.get("ci") or [m["value"], m["value"]]
        parts.append(f'<g class="bar" data-method="{esc(e["method"]["name"])}" data-v="{m["value"]:.6f}">'
                     f'<text x="{label_w - 6}" y="{y + 13}" font-size="11" text-anchor="end">'
                     f'{esc(e["method"]["name"][:34])}</text>'
                     f'<rect x="{label_w}" y="{y + 3}" width="{x(m["value"]) - label_w:.1f}" height="{row_h - 6}" '
                     f'fill="#6a8fc7"/>'
                     f'<line x1="{x(ci[0]):.1f}" x2="{x(ci[1]):.1f}" y1="{y + row_h / 2}" y2="{y + row_h / 2}" '
                     f'stroke="#222" stroke-width="1.5"/>'
                     f'<text x="{x(ci[1]) + 4:.1f}" y="{y + 13}" font-size="10">{m["value"]:.3f}</text></g>')
    parts.append("</svg>")
    return "".join(parts)


def render_html(doc: dict[str, Any], path: Path | None = None) -> str:
    """Static page, no external resources; every text value escaped. A selector jumps to a split's section;
    each section has a chart of movable IoU with CIs and a table (click a metric header to sort); with
    ``path`` (the leaderboard file, its ``scores/`` beside it), significance marks link to their comparison."""
    esc = html.escape
    marks = significance_marks(doc, path)
    tables = _tables(doc)
    options = "".join(f'<option value="{_anchor(t)}">{esc(t)}</option>' for t in tables)
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>scod-bench leaderboard {esc(doc['version'])}</title>",
             "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin-bottom:1em}"
             "td,th{border:1px solid #ccc;padding:4px 8px}th[data-col]{cursor:pointer}"
             "tr.reported td{font-style:italic;color:#555}.mark{color:#0a7a2f;font-weight:bold;"
             "text-decoration:none}section{margin-bottom:2.5em}</style></head><body>",
             f"<h1>scod-bench leaderboard ({esc(doc['dataset'])} {esc(doc['version'])})</h1>",
             f'<p><label for="split-select">Split: </label><select id="split-select">{options}</select></p>',
             f"<p>Evaluated rows were scored by <code>scod-bench submit</code>; values with 95 % bootstrap CIs. "
             f"Click a metric header to sort. Italic rows: {esc(REPORTED_NOTE)}. ▲: significantly better movable "
             f"IoU than the best entry before it (paired bootstrap on the same tuples, p &lt; 0.05 after Holm's "
             f"correction); it links to the comparison.</p>"]
    for title, entries in tables.items():
        anchor, notes = _anchor(title), []
        parts.append(f'<section id="{anchor}"><h2>{esc(title)}</h2>{_chart_svg(entries)}'
                     '<table><thead><tr><th>method</th>'
                     + "".join(f'<th data-col="{k + 1}">{esc(METRIC_TITLES[m])}</th>' for k, m in enumerate(HEADLINE))
                     + "<th>params</th><th>official train only</th><th>submitter</th><th>date</th><th>notes</th>"
                     "</tr></thead><tbody>")
        for e in sorted(entries, key=_sort_key("movable_iou")):
            name = esc(e["method"]["name"])
            if e["method"].get("url"):
                name = f'<a href="{esc(e["method"]["url"])}">{name}</a>'
            mark = marks.get(id(e))
            if mark and mark["significant"]:
                cid = f"{anchor}-cmp-{len(notes)}"
                name += f' <a class="mark" href="#{cid}" title="{esc(_mark_text(mark))}">▲</a>'
                notes.append(f'<li id="{cid}">▲ {esc(e["method"]["name"])}: {esc(_mark_text(mark))}; '
                             f'<code>{esc(mark["command"])}</code></li>')
            cells = "".join(f'<td data-v="{esc(str((e["metrics"].get(m) or {}).get("value")))}">'
                            f'{esc(format_metric(e["metrics"].get(m), m != "movable_iou"))}</td>' for m in HEADLINE)
            params = e["method"].get("parameters")
            official = {True: "yes", False: "no", None: "–"}[e.get("trained_on_official_train")]
            parts.append(f'<tr class="{esc(e["kind"])}"><td title="{esc(e["method"]["description"])}">{name}</td>'
                         f"{cells}<td>{esc(f'{params:,}' if params is not None else '–')}</td>"
                         f"<td>{official}</td><td>{esc(e['submitter'])}</td><td>{esc(e['date'][:10])}</td>"
                         f"<td>{esc(e['notes'])}</td></tr>")
        parts.append("</tbody></table>" + (f'<ul class="comparisons">{"".join(notes)}</ul>' if notes else "")
                     + "</section>")
    parts += [f"<script>{_SORT_JS}{_SELECT_JS}</script>", "</body></html>"]
    return "\n".join(parts) + "\n"


def render(doc: dict[str, Any], fmt: str, sort: str = "movable_iou", path: Path | None = None) -> str:
    """``doc`` as md, html or json; ``path``: the leaderboard file (its ``scores/`` beside it) for the marks."""
    if fmt == "md":
        return render_markdown(doc, sort, path)
    if fmt == "html":
        return render_html(doc, path)
    if fmt == "json":
        return json.dumps(doc, indent=1) + "\n"
    raise LeaderboardError(f"--format must be md, html or json, got {fmt!r}")
