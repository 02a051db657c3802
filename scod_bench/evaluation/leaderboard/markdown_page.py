"""The Markdown pages: README.md (the main table, the other splits, method details) and ablations.md (every
entry, one table per split, size and release revision)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..evaluate import HEADLINE
from .store import link_target, METRIC_TITLES, PAPER, REPORTED_NOTE
from .tables import (
    ABLATIONS_PAGE, _check, _mark_text, _md_text, _methods, _params, _reference_rows, _releases, _row_order, _size_label,
    _sort_key, _tables, _training_text, _value, entry_roles, format_metric, INTRO, MAIN_SPLITS, main_table, md_code,
    significance_marks, size_breakdown, SIZE_NOTE, SPLIT_ORDER,
)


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
                             f"{md_code(mark['command'])}")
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
