"""The standard evaluator: predictions JSONL + a split directory -> metrics report (no simulator, no torch).

Protocol ``PROTOCOL`` (bump it when any rule below changes):

* movable-object IoU: mean over tuples whose truth is *moved* of
  (IoU(p1, gt1) + IoU(p2, gt2)) / 2, with IoU(empty, empty) = 1;
* immovable-object accuracy: fraction of *different* tuples predicted *different*;
* free-space accuracy: fraction of *identical* tuples predicted *identical*;
* moved accuracy (recall), overall accuracy, balanced accuracy, 3x3 confusion matrix;
* predicted outcome: the line's ``outcome`` when given, else ``metrics.OutcomeRule`` on the masks;
* 95 % stratified percentile bootstrap CIs (``metrics.BootstrapConfig``: 2000 resamples, seed 0);
* breakdowns by scene family, palette, object set, FOV and moved-object size (``SIZE_BINS``);
* order-swap consistency when every line has ``swapped``: mean of
  (IoU(s1, p2) + IoU(s2, p1)) / 2 over all tuples, and the fraction of equal predicted outcomes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scod_bench import __version__
from scod_bench.core.png import decode_mask
from scod_bench.core.tuples import DIFFERENT, IDENTICAL, MOVED, OUTCOMES
from scod_bench.data.manifest import SplitError, read_manifest, sha256_of, split_files, verify_file
from scod_bench.data.split_format import MANIFEST, ShardError, read_shard

from .metrics import (
    BootstrapConfig,
    OutcomeRule,
    StratifiedBootstrap,
    class_recalls,
    confusion,
    coverage,
    iou,
)
from .predictions import PredictionError, PredictionReader, shown
from .tuple_scores import FACTOR_COLUMNS, TupleScores

PROTOCOL = "scod-eval-1"
FACTORS = FACTOR_COLUMNS
SIZE_BINS = ((0.0, 0.01), (0.01, 0.02), (0.02, 0.05), (0.05, 1.01))
"""Moved-object size bins: mean ground-truth mask coverage, as a fraction of the image."""
HEADLINE = ("movable_iou", "immovable_accuracy", "free_space_accuracy")


class EvaluationError(PredictionError):
    """Predictions that do not cover the split exactly, or a split directory that cannot be scored."""


@dataclass(frozen=True)
class EvalConfig:
    """How predictions are scored (part of the protocol)."""

    rule: OutcomeRule = OutcomeRule()
    bootstrap: BootstrapConfig = BootstrapConfig()
    verify_files: bool = True
    """Re-hash every Parquet file against manifest.json before scoring."""


@dataclass
class GroundTruth:
    """A split's labels, held compactly: masks bit-packed, one row per tuple.

    ``masks``: uint8 (n, 2, ceil(H*W/8)) from ``np.packbits``; ``truth``: int64 (n,);
    ``factors``: column -> list of n values (strings; FOV as text).
    """

    directory: Path
    manifest: dict[str, Any]
    manifest_sha256: str
    ids: list[str]
    truth: np.ndarray
    masks: np.ndarray
    shape: tuple[int, int]
    factors: dict[str, list[str]]
    index: dict[str, int] = field(init=False)

    def __post_init__(self) -> None:
        self.index = {t: i for i, t in enumerate(self.ids)}

    @property
    def prefix(self) -> str:
        return f"{self.manifest['version']}/{self.manifest['split']}/"

    def mask(self, i: int, j: int) -> np.ndarray:
        h, w = self.shape
        return np.unpackbits(self.masks[i, j], count=h * w).reshape(h, w).astype(bool)


def _read_shard(path: Path, columns: list[str]):
    """``columns`` of one shard; EvaluationError (not a traceback) for a damaged or foreign file."""
    try:
        return read_shard(path, columns)
    except ShardError as exc:
        raise EvaluationError(str(exc)) from None


def load_ground_truth(directory: str | Path, verify_files: bool = True) -> GroundTruth:
    """Read labels and factors of the split in ``directory`` (layout: ``data.split_format``)."""
    d = Path(directory)
    mpath = d / MANIFEST
    try:
        manifest = read_manifest(d)
        files = split_files(d, manifest)
    except SplitError as exc:
        raise EvaluationError(str(exc)) from None
    for path, entry in zip(files, manifest["files"]):
        if verify_files:
            problem = verify_file(path, entry)
            if problem:
                raise EvaluationError(f"{path}: {problem}; download or generate the split again")
    ids: list[str] = []
    truth: list[int] = []
    packed: list[np.ndarray] = []
    factors: dict[str, list[str]] = {f: [] for f in FACTORS}
    shape: tuple[int, int] | None = None
    for path in files:
        table = _read_shard(path, ["id", "mask1", "mask2", "outcome", *FACTORS])
        ids += table.column("id").to_pylist()
        truth += table.column("outcome").to_pylist()
        for f in FACTORS:
            factors[f] += [f"{v:g}" if isinstance(v, float) else str(v) for v in table.column(f).to_pylist()]
        m1 = table.column("mask1").combine_chunks().field("bytes").to_pylist()
        m2 = table.column("mask2").combine_chunks().field("bytes").to_pylist()
        for a, b in zip(m1, m2):
            ma, mb = decode_mask(a), decode_mask(b)
            shape = shape or ma.shape
            packed.append(np.stack([np.packbits(ma.ravel()), np.packbits(mb.ravel())]))
    if not ids:
        raise EvaluationError(f"{d} holds no tuples")
    return GroundTruth(d, manifest, sha256_of(mpath), ids, np.asarray(truth, dtype=np.int64),
                       np.stack(packed), shape, factors)


@dataclass
class _Scores:
    """Per-tuple results, filled while streaming the predictions (n = number of tuples)."""

    n: int
    pred: np.ndarray = field(init=False)
    pair_iou: np.ndarray = field(init=False)
    swap_iou: np.ndarray = field(init=False)
    swap_same: np.ndarray = field(init=False)
    line: np.ndarray = field(init=False)
    from_field: int = 0
    with_swap: int = 0

    def __post_init__(self) -> None:
        self.pred = np.full(self.n, -1, np.int64)
        self.pair_iou = np.zeros(self.n)
        self.swap_iou = np.zeros(self.n)
        self.swap_same = np.zeros(self.n)
        self.line = np.zeros(self.n, np.int64)


def _outcome(pair, rule: OutcomeRule) -> int:
    if pair.outcome is not None:
        return pair.outcome
    return rule.classify(coverage(pair.mask1), coverage(pair.mask2))


def score_predictions(path: str | Path, gt: GroundTruth, cfg: EvalConfig) -> tuple[_Scores, str]:
    """Stream ``path`` against ``gt``; returns per-tuple scores and the file's sha256."""
    s = _Scores(len(gt.ids))
    reader = PredictionReader(path, gt.shape)
    for p in reader:
        i = gt.index.get(p.id)
        if i is None:
            if not p.id.startswith(gt.prefix):
                raise EvaluationError(f"line {p.line}: id {shown(p.id)} is not from {gt.prefix.rstrip('/')} (the split in "
                                      f"{gt.directory}); wrong split or dataset version for --data")
            raise EvaluationError(f"line {p.line}: unknown id {shown(p.id)} (not in {gt.directory})")
        if s.line[i]:
            raise EvaluationError(f"line {p.line}: duplicate id {shown(p.id)} (first on line {s.line[i]})")
        s.line[i] = p.line
        g1, g2 = gt.mask(i, 0), gt.mask(i, 1)
        s.pred[i] = _outcome(p.pair, cfg.rule)
        s.from_field += p.pair.outcome is not None
        s.pair_iou[i] = 0.5 * (iou(p.pair.mask1, g1) + iou(p.pair.mask2, g2))
        if p.swapped is not None:
            s.with_swap += 1
            s.swap_iou[i] = 0.5 * (iou(p.swapped.mask1, p.pair.mask2) + iou(p.swapped.mask2, p.pair.mask1))
            s.swap_same[i] = float(_outcome(p.swapped, cfg.rule) == s.pred[i])
    missing = np.flatnonzero(s.line == 0)
    if len(missing):
        first = ", ".join(gt.ids[i] for i in missing[:3])
        raise EvaluationError(f"{len(missing)} of {len(gt.ids)} ids have no prediction (first: {first}); "
                              "predict every tuple of the split")
    if s.with_swap not in (0, s.n):
        raise EvaluationError(f"{s.with_swap} of {s.n} lines have 'swapped'; give it on every line or on none")
    return s, reader.sha256 or ""


def _metric(value: float | None, ci: tuple[float, float] | None, n: int) -> dict[str, Any]:
    return {"value": value, "ci": None if ci is None else [ci[0], ci[1]], "n": int(n)}


def _headline(truth: np.ndarray, pred: np.ndarray, pair_iou: np.ndarray,
              boot: StratifiedBootstrap | None) -> dict[str, dict[str, Any]]:
    """Headline and outcome metrics for the tuples given (CIs when ``boot`` is given)."""
    correct = (pred == truth).astype(float)
    out: dict[str, dict[str, Any]] = {}

    def add(name: str, values: np.ndarray, defined: np.ndarray) -> None:
        n = int(defined.sum())
        value = float(values[defined].mean()) if n else None
        out[name] = _metric(value, boot.mean_ci(values, defined) if (boot and n) else None, n)

    add("movable_iou", pair_iou, truth == MOVED)
    add("immovable_accuracy", correct, truth == DIFFERENT)
    add("free_space_accuracy", correct, truth == IDENTICAL)
    add("moved_accuracy", correct, truth == MOVED)
    add("accuracy", correct, np.ones_like(truth, bool))
    recalls = [r for r in class_recalls(confusion(truth, pred)) if r is not None]
    out["balanced_accuracy"] = _metric(float(np.mean(recalls)) if recalls else None,
                                       boot.balanced_accuracy_ci(correct) if boot else None, len(truth))
    return out


def _size_bin(lo: float, hi: float) -> str:
    return f"{100 * lo:g}-{min(100 * hi, 100):g}%"


SIZE_BIN_NAMES = tuple(_size_bin(lo, hi) for lo, hi in SIZE_BINS)
"""The ``SIZE_BINS`` as the reports name them ("0-1%", ...)."""


def moved_sizes(gt: GroundTruth) -> np.ndarray:
    """float64 (n,): mean ground-truth coverage of each moved tuple's two masks (fraction of the image);
    0 for the other tuples."""
    sizes = np.zeros(len(gt.truth))
    for i in np.flatnonzero(gt.truth == MOVED):
        sizes[i] = 0.5 * (gt.mask(i, 0).mean() + gt.mask(i, 1).mean())
    return sizes


def size_bins(sizes: np.ndarray, truth: np.ndarray):
    """(bin name, bool mask of the moved tuples in it) for each of ``SIZE_BINS``."""
    for lo, hi in SIZE_BINS:
        yield _size_bin(lo, hi), (truth == MOVED) & (sizes >= lo) & (sizes < hi)


def _breakdowns(gt: GroundTruth, s: _Scores, sizes: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in FACTORS:
        vals = np.asarray(gt.factors[f])
        out[f] = {v: _headline(gt.truth[vals == v], s.pred[vals == v], s.pair_iou[vals == v], None)
                  for v in sorted(set(vals.tolist()))}
    bins = {}
    for name, in_bin in size_bins(sizes, gt.truth):
        sel = np.flatnonzero(in_bin)
        bins[name] = {"movable_iou": _metric(float(s.pair_iou[sel].mean()) if len(sel) else None,
                                                          None, len(sel))}
    out["moved_size"] = bins
    return out


def evaluate(predictions: str | Path, data: str | Path | GroundTruth, cfg: EvalConfig = EvalConfig()
             ) -> dict[str, Any]:
    """Score a predictions file against a split; returns the JSON-ready report."""
    return evaluate_with_scores(predictions, data, cfg)[0]


def evaluate_with_scores(predictions: str | Path, data: str | Path | GroundTruth, cfg: EvalConfig = EvalConfig()
                         ) -> tuple[dict[str, Any], TupleScores]:
    """The report of ``evaluate`` and the per-tuple scores it was computed from."""
    gt = data if isinstance(data, GroundTruth) else load_ground_truth(data, cfg.verify_files)
    s, sha = score_predictions(predictions, gt, cfg)
    sizes = moved_sizes(gt)
    boot = StratifiedBootstrap(gt.truth, cfg.bootstrap)
    metrics = _headline(gt.truth, s.pred, s.pair_iou, boot)
    if s.with_swap:
        every = np.ones(s.n, bool)
        metrics["swap_mask_consistency"] = _metric(float(s.swap_iou.mean()), boot.mean_ci(s.swap_iou, every), s.n)
        metrics["swap_outcome_consistency"] = _metric(float(s.swap_same.mean()),
                                                      boot.mean_ci(s.swap_same, every), s.n)
    m = gt.manifest
    return {
        "evaluator": {"name": "scod-bench", "version": __version__, "protocol": PROTOCOL,
                      "outcome_rule": asdict(cfg.rule), "bootstrap": asdict(cfg.bootstrap)},
        "dataset": {"name": m.get("dataset"), "version": m.get("version"), "split": m.get("split"),
                    "size": len(gt.ids), "size_name": m.get("size_name"), "manifest_sha256": gt.manifest_sha256,
                    "generator_version": m.get("generator_version"), "source": m.get("source")},
        "predictions": {"path": str(predictions), "sha256": sha, "lines": s.n,
                        "outcome_from_field": s.from_field, "outcome_from_masks": s.n - s.from_field,
                        "swapped": bool(s.with_swap)},
        "metrics": metrics,
        "confusion": {"rows": "truth", "columns": "prediction", "labels": list(OUTCOMES),
                      "matrix": confusion(gt.truth, s.pred).tolist()},
        "breakdown": _breakdowns(gt, s, sizes),
    }, tuple_scores(gt, s, sizes)


def tuple_scores(gt: GroundTruth, s: _Scores, sizes: np.ndarray) -> TupleScores:
    """The per-tuple results of ``score_predictions`` with the split's truth, factors and moved sizes."""
    return TupleScores(ids=list(gt.ids), truth=gt.truth.copy(), pred=s.pred.copy(), pair_iou=s.pair_iou.copy(),
                       swap_iou=s.swap_iou.copy() if s.with_swap else np.full(s.n, np.nan),
                       swap_same=s.swap_same.copy() if s.with_swap else np.full(s.n, np.nan),
                       factors={f: list(gt.factors[f]) for f in FACTORS}, moved_size=sizes)


def _fmt(metric: dict[str, Any], pct: bool) -> tuple[str, str]:
    v, ci = metric["value"], metric["ci"]
    if v is None:
        return "n/a", ""
    if pct:
        return f"{100 * v:.1f} %", "" if ci is None else f"[{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"
    return f"{v:.3f}", "" if ci is None else f"[{ci[0]:.3f}, {ci[1]:.3f}]"


def format_report(report: dict[str, Any]) -> str:
    """Human-readable table: metric, value, 95 % CI, n; then the confusion matrix and breakdowns."""
    d = report["dataset"]
    lines = [f"scod-bench {report['evaluator']['protocol']} on {d['name']} {d['version']}/{d['split']} "
             f"({d['size']} tuples)", ""]
    rows = [("metric", "value", "95 % CI", "n")]
    for name, metric in report["metrics"].items():
        rows.append((name, *_fmt(metric, name != "movable_iou" and name != "swap_mask_consistency"),
                     str(metric["n"])))
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    for r in rows:
        lines.append("  ".join(c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in enumerate(zip(r, widths))))
    lines += ["", "confusion (rows truth, columns prediction): " + " / ".join(OUTCOMES)]
    for name, row in zip(OUTCOMES, report["confusion"]["matrix"]):
        lines.append(f"  {name:<10}" + "".join(f"{v:>7}" for v in row))
    lines += ["", "breakdown (movable IoU / immovable acc / free-space acc, n):"]
    for factor, groups in report["breakdown"].items():
        for value, ms in groups.items():
            cells = [_fmt(ms[k], k != "movable_iou")[0] + f" ({ms[k]['n']})" for k in HEADLINE if k in ms]
            lines.append(f"  {factor}={value}: " + " / ".join(cells))
    return "\n".join(lines)

