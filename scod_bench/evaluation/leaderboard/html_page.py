"""The static HTML page: sortable main table, a chart per split, every table; no external resources, every
text value escaped, a Content-Security-Policy that admits only its own script."""

from __future__ import annotations

import base64
import hashlib
import html
import re
from pathlib import Path
from typing import Any

from ..evaluate import HEADLINE
from .store import link_target, METRIC_TITLES, PAPER, REPORTED_NOTE
from .tables import (
    _check, _mark_text, _methods, _params, _reference_rows, _releases, _row_order, _size_label, _sort_key,
    _tables, _training_text, _value, entry_roles, format_metric, inert_html, MAIN_SPLITS, main_table,
    significance_marks, size_breakdown, SIZE_NOTE, SPLIT_ORDER,
)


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
    esc = inert_html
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
    esc = inert_html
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
    esc = inert_html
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
