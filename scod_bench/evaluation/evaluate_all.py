"""``scod-bench evaluate-all``: one method's predictions on several splits, scored in one command.

Each predictions file names its split in its ids (``v1/test-gen/000123``); the split directory is
``DATA_ROOT/<split>`` (the layout ``generate --out DATA_ROOT/<split>`` and ``download`` make). The
result is ``{"splits": {split: report}, "missing": [test splits not given]}``, each report the one
``evaluate`` writes (with ``"tuples"``, the per-tuple results, when asked).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scod_bench.core.input_files import file_problem
from scod_bench.core.split_roles import TEST_SPLITS
from scod_bench.data.split_format import MANIFEST

from .evaluate import EvalConfig, _fmt, evaluate_with_scores
from .predictions import PredictionError, shown
from .tuple_scores import TupleScores

_ID = re.compile(rb'"id"\s*:\s*"([^"\\]{1,200})"')
_ID_FORM = re.compile(r"^(v\d+[^/]*)/([a-z0-9][a-z0-9-]*)/\d+$")
COLUMNS = ("movable_iou", "immovable_accuracy", "free_space_accuracy", "balanced_accuracy")


@dataclass(frozen=True)
class SplitPredictions:
    """A predictions file and the split directory its ids belong to."""

    split: str
    predictions: Path
    data: Path


def predictions_split(path: Path) -> str:
    """The split named by the first id of a predictions file; PredictionError if there is none."""
    problem = file_problem(path)
    if problem == "is a directory":
        raise PredictionError(f"predictions file {path} is a directory; pass the .jsonl files")
    if problem:
        raise PredictionError(f"predictions file {path} {problem}; pass a .jsonl file")
    try:
        with open(path, "rb") as f:  # at most 1 MiB of the first non-blank line is read
            raw = next((line for line in iter(lambda: f.readline(1 << 20), b"") if line.strip()), b"")
    except IsADirectoryError:
        raise PredictionError(f"predictions file {path} is a directory; pass the .jsonl files") from None
    except OSError as exc:
        raise PredictionError(f"predictions file {path} cannot be read ({exc.strerror})") from None
    if not raw.strip():
        raise PredictionError(f"predictions file {path} is empty (expected one JSON object per line)")
    found = _ID.search(raw)
    form = _ID_FORM.match(found.group(1).decode("utf-8", "replace")) if found else None
    if form is None:
        what = shown(found.group(1).decode("utf-8", "replace")) if found else "no \"id\""
        raise PredictionError(f"{path} line 1: {what} is not a tuple id like \"v1/test-id/000123\"; is it a "
                              "scod-bench predictions file?")
    return form.group(2)


def pair_splits(predictions: list[Path], data_root: Path) -> list[SplitPredictions]:
    """Each predictions file with its split directory under ``data_root``, test splits in table order."""
    pairs: dict[str, SplitPredictions] = {}
    for path in predictions:
        split = predictions_split(Path(path))
        if split in pairs:
            raise PredictionError(f"{pairs[split].predictions} and {path} are both predictions on {split}; "
                                  "pass one file per split")
        data = Path(data_root) / split
        if not (data / MANIFEST).is_file():
            raise PredictionError(f"{path} predicts {split}, but {data} is not a split directory (no "
                                  f"manifest.json); --data must hold one directory per split, e.g. "
                                  f"scod-bench generate --split {split} --out {data}")
        pairs[split] = SplitPredictions(split, Path(path), data)
    order = {s: i for i, s in enumerate(TEST_SPLITS)}
    return sorted(pairs.values(), key=lambda p: (order.get(p.split, len(order)), p.split))


def score_all(pairs: list[SplitPredictions], cfg: EvalConfig = EvalConfig()) -> dict[str, tuple[dict, TupleScores]]:
    """``evaluate_with_scores`` of every pair, by split: (report, per-tuple scores)."""
    return {p.split: evaluate_with_scores(p.predictions, p.data, cfg) for p in pairs}


def evaluate_all(pairs: list[SplitPredictions], cfg: EvalConfig = EvalConfig(), per_tuple: bool = False,
                 scored: dict[str, tuple[dict, TupleScores]] | None = None) -> dict[str, Any]:
    """The reports by split (``scored``: ``score_all``'s result, else computed here) and the test splits no
    file was given for; ``per_tuple`` adds each report's per-tuple records as ``"tuples"``."""
    scored = score_all(pairs, cfg) if scored is None else scored
    reports = {split: dict(report, tuples=scores.records()) if per_tuple else report
               for split, (report, scores) in scored.items()}
    return {"splits": reports, "missing": missing_test_splits(list(reports))}


def missing_test_splits(given: list[str]) -> list[str]:
    """The release's test splits (table order) that are not in ``given``."""
    return [s for s in TEST_SPLITS if s not in given]


def format_table(result: dict[str, Any]) -> str:
    """One row per split: tuples, then each column's value and 95 % CI."""
    head = ("split", "tuples", "movable IoU [95 % CI]", "immovable", "free space", "balanced")
    rows = [head]
    for split, report in result["splits"].items():
        cells = []
        for k in COLUMNS:
            value, ci = _fmt(report["metrics"][k], k != "movable_iou")
            cells.append(f"{value} {ci}".strip())
        rows.append((split, str(report["dataset"]["size"]), *cells))
    widths = [max(len(r[k]) for r in rows) for k in range(len(head))]
    lines = ["  ".join(c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in enumerate(zip(r, widths)))
             for r in rows]
    if result["missing"]:
        lines.append(f"not given: {', '.join(result['missing'])}")
    return "\n".join(lines)
