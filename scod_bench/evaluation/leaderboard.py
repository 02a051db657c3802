"""Leaderboard JSON (schema ``schemas/leaderboard.schema.json``): submit, validate, render (no simulator).

``submit`` runs the evaluator itself (numbers in a submission are never trusted),
refuses a dataset/version mismatch and an exact duplicate, and rewrites the file
atomically under a lock file (``<path>.lock``), so concurrent submits all land.
"""

from __future__ import annotations

import datetime as _dt
import html
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError

from .evaluate import HEADLINE, EvalConfig, evaluate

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
    report = evaluate(sub.predictions, sub.data, cfg)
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
            doc["entries"].append(entry)
            validate(doc)
            write_atomic(p, json.dumps(doc, indent=1) + "\n", fsync=True)
    except Timeout:
        raise LeaderboardError(f"could not lock {p}.lock within {lock_timeout_s:.0f} s; is another submit stuck?")
    return entry


# ---------------------------------------------------------------- rendering


def _tables(doc: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """Entries grouped by table: "<split> (<size_name>)" for evaluated rows; reported rows join every table of
    the split they compare with (and get one of their own if none exists)."""
    tables: dict[str, list[dict[str, Any]]] = {}
    evaluated = [e for e in doc["entries"] if e["kind"] == "evaluated"]
    for e in evaluated:
        d = e["dataset"]
        tables.setdefault(f"{d['split']} ({d['size_name'] or d['size']}, {d['size']} tuples)", []).append(e)
    for e in doc["entries"]:
        if e["kind"] != "reported":
            continue
        keys = [k for k in tables if k.split(" ")[0] == e["dataset"]["split"]] or [e["dataset"]["split"]]
        for k in keys:
            tables.setdefault(k, []).append(e)
    return dict(sorted(tables.items()))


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


def render_markdown(doc: dict[str, Any], sort: str = "movable_iou") -> str:
    if sort not in HEADLINE:
        raise LeaderboardError(f"--sort must be one of {', '.join(HEADLINE)}, got {sort!r}")
    out = [f"# scod-bench leaderboard ({_md_text(doc['dataset'])} {_md_text(doc['version'])})", "",
           "Written by `scod-bench leaderboard` from `leaderboard.json`; every evaluated row was scored by "
           "`scod-bench submit`. Values with 95 % bootstrap CIs; sorted by "
           f"{METRIC_TITLES[sort]} (`--sort` to change). *Italic rows: {REPORTED_NOTE}.*", ""]
    for title, entries in _tables(doc).items():
        out += [f"## {_md_text(title)}", "",
                "| # | method | " + " | ".join(METRIC_TITLES[m] for m in HEADLINE)
                + " | params | official train only | submitter | date |",
                "|---|---|" + "---|" * len(HEADLINE) + "---|---|---|---|"]
        for rank, e in enumerate(sorted(entries, key=_sort_key(sort)), start=1):
            name = _md_text(e["method"]["name"])
            if e["method"].get("url"):
                name = f"[{name}]({_md_text(e['method']['url'])})"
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


def render_html(doc: dict[str, Any]) -> str:
    """Static page, no external resources; every text value escaped; click a metric header to sort."""
    esc = html.escape
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>scod-bench leaderboard {esc(doc['version'])}</title>",
             "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin-bottom:2em}"
             "td,th{border:1px solid #ccc;padding:4px 8px}th[data-col]{cursor:pointer}"
             "tr.reported td{font-style:italic;color:#555}</style></head><body>",
             f"<h1>scod-bench leaderboard ({esc(doc['dataset'])} {esc(doc['version'])})</h1>",
             f"<p>Evaluated rows were scored by <code>scod-bench submit</code>; values with 95 % bootstrap CIs. "
             f"Click a metric header to sort. Italic rows: {esc(REPORTED_NOTE)}.</p>"]
    for title, entries in _tables(doc).items():
        parts.append(f"<h2>{esc(title)}</h2><table><thead><tr><th>method</th>"
                     + "".join(f'<th data-col="{k + 1}">{esc(METRIC_TITLES[m])}</th>' for k, m in enumerate(HEADLINE))
                     + "<th>params</th><th>official train only</th><th>submitter</th><th>date</th><th>notes</th>"
                     "</tr></thead><tbody>")
        for e in sorted(entries, key=_sort_key("movable_iou")):
            name = esc(e["method"]["name"])
            if e["method"].get("url"):
                name = f'<a href="{esc(e["method"]["url"])}">{name}</a>'
            cells = "".join(f'<td data-v="{esc(str((e["metrics"].get(m) or {}).get("value")))}">'
                            f'{esc(format_metric(e["metrics"].get(m), m != "movable_iou"))}</td>' for m in HEADLINE)
            params = e["method"].get("parameters")
            official = {True: "yes", False: "no", None: "–"}[e.get("trained_on_official_train")]
            parts.append(f'<tr class="{esc(e["kind"])}"><td title="{esc(e["method"]["description"])}">{name}</td>'
                         f"{cells}<td>{esc(f'{params:,}' if params is not None else '–')}</td>"
                         f"<td>{official}</td><td>{esc(e['submitter'])}</td><td>{esc(e['date'][:10])}</td>"
                         f"<td>{esc(e['notes'])}</td></tr>")
        parts.append("</tbody></table>")
    parts += [f"<script>{_SORT_JS}</script>", "</body></html>"]
    return "\n".join(parts) + "\n"


def render(doc: dict[str, Any], fmt: str, sort: str = "movable_iou") -> str:
    if fmt == "md":
        return render_markdown(doc, sort)
    if fmt == "html":
        return render_html(doc)
    if fmt == "json":
        return json.dumps(doc, indent=1) + "\n"
    raise LeaderboardError(f"--format must be md, html or json, got {fmt!r}")

