"""What the leaderboard pages show, computed from the store: tables per split, size and release, the main
table's rows and roles, significance marks and size breakdowns from the kept per-tuple scores, cell text."""

from __future__ import annotations

import html
import re
import shlex
from pathlib import Path
from typing import Any

from scod_bench.core.errors import ScodError
from scod_bench.core.split_roles import MAIN_TEST_SPLITS, TEST_SPLITS

from ..evaluate import HEADLINE
from .store import LeaderboardError, TRACKS, content_of, entry_scores, size_label


def size_breakdown(rows: list[dict[str, Any]], path: Path | None) -> tuple[list[str], list[dict[str, Any]]]:
    """Movable IoU by moved-object size (the evaluator's ``SIZE_BINS``) of each main-table row on each of
    ``MAIN_SPLITS``, from the entries' per-tuple scores under ``path``'s folder: (bin names, one
    ``{"row", "splits": {split: [(iou or None, n), ...]}}`` per row that has scores). Empty without ``path``."""
    from ..evaluate import SIZE_BIN_NAMES, size_bins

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
    from ..compare import CompareConfig, holm, paired_movable_iou
    from ..metrics import BootstrapConfig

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
                                     "command": shlex.join(["scod-bench", "compare", "--leaderboard", str(path),
                                                            "--split", d["split"], "--size", size_label(d),
                                                            best[0]["method"]["name"], e["method"]["name"]])}))
            v = e["metrics"]["movable_iou"]["value"]
            if v is not None and (best is None or v > best[0]["metrics"]["movable_iou"]["value"]):
                bests[content] = (e, sc)
        for (e, mark), adj in zip(made, holm([m["p"] for _, m in made])):
            marks[id(e)] = dict(mark, p_holm=adj, significant=bool(adj < alpha and mark["delta"] > 0),
                                comparisons=len(made))
    return marks


SPLIT_ORDER = TEST_SPLITS
"""Tables are shown in this order (other splits after them, by name); within a split, full before
numbered prefixes (largest first) before mini."""
MAIN_SPLITS = MAIN_TEST_SPLITS
"""The main table's splits (movable IoU and balanced accuracy side by side); the other three follow it."""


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


BIDI_CONTROLS = re.compile("[\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")
"""Unicode bidirectional controls: they reorder the text around them (a name could read as another)."""


def show_controls(s: Any) -> str:
    """``str(s)`` with each bidirectional control shown as its escape (``\\u202e``), so it cannot reorder the page."""
    return BIDI_CONTROLS.sub(lambda m: f"\\u{ord(m.group()):04x}", str(s))


def inert_html(s: Any, quote: bool = True) -> str:
    """Text from an entry for an HTML page: bidi controls shown escaped, then HTML-escaped."""
    return html.escape(show_controls(s), quote=quote)


def md_code(s: Any) -> str:
    """Text from an entry as one inert Markdown code span: bidi controls shown escaped, fenced by more
    backticks than any run inside it (so no backtick in a name closes the span early)."""
    text = show_controls(s).replace("\n", " ")
    fence = "`" * (max((len(r) for r in re.findall(r"`+", text)), default=0) + 1)
    return f"{fence} {text} {fence}" if len(fence) > 1 else f"`{text}`"


def _md_text(s: Any) -> str:
    """Text from an entry as inert Markdown: bidi controls shown escaped, HTML escaped, and the characters that
    open a link or an image (``[``, ``]``) or escape one (``\\``) backslash-escaped, so a name is never a live
    link."""
    s = html.escape(show_controls(s), quote=False).replace("\\", "\\\\").replace("[", "\\[").replace("]", "\\]")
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


INTRO = ("**standard** track: trained only on the release's official training split(s) (`official_train` in "
         "`splits/<version>/release.json`), model selection on `val`; **open** track: any other training data, "
         "named in the method's details. Compare entries of the same track only (protocol: docs/evaluation.md, "
         "section Tracks).")

PAGES = ("main", "ablations")
ABLATIONS_PAGE = "ablations.md"
"""The Markdown page of the entries outside the main table, beside the main page (README.md)."""


def _check(sort: str, page: str) -> None:
    if sort not in HEADLINE:
        raise LeaderboardError(f"--sort must be one of {', '.join(HEADLINE)}, got {sort!r}")
    if page not in PAGES:
        raise LeaderboardError(f"--page must be one of {', '.join(PAGES)}, got {page!r}")
