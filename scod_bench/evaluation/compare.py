"""Paired comparison of mask predictors on the same tuples (no simulator, no torch).

Every method is scored with the evaluator's own per-tuple results; methods 2..k are each compared with
method 1 on exactly the same tuples:

* Δ = metric(B) − metric(A) for movable-object IoU, immovable, free-space and balanced accuracy, with a
  paired bootstrap: tuple indices are resampled once, stratified by true outcome (as the evaluator's CIs
  are), and applied to both methods (Koehn 2004; Dror et al. 2018). The two-sided p-value is the share
  of resampled Δ* at least as far from Δ as Δ is from 0, ``(1 + #{|Δ* − Δ| >= |Δ|}) / (B + 1)``;
* an exact McNemar test on per-tuple outcome correctness (``scipy.stats.binomtest`` on the discordant
  tuples);
* Holm's step-down correction of each metric's p-values over the k − 1 comparisons;
* the same Δ with paired CIs per factor value (scene family, palette, object set, FOV) and per
  moved-object size bin.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scod_bench.core.atomic import write_atomic
from scod_bench.core.tuples import DIFFERENT, IDENTICAL, MOVED, OUTCOMES

from .evaluate import (
    FACTORS,
    EvalConfig,
    EvaluationError,
    _headline,
    load_ground_truth,
    moved_sizes,
    score_predictions,
    size_bins,
    tuple_scores,
)
from .metrics import BootstrapConfig, StratifiedBootstrap
from .tuple_scores import TupleScores

PROTOCOL = "scod-compare-1"
METRICS = ("movable_iou", "immovable_accuracy", "free_space_accuracy", "balanced_accuracy")
_DEFINED_ON = {"movable_iou": MOVED, "immovable_accuracy": DIFFERENT, "free_space_accuracy": IDENTICAL}


@dataclass(frozen=True)
class CompareConfig:
    bootstrap: BootstrapConfig = field(default_factory=lambda: BootstrapConfig(resamples=5000))
    """Paired, outcome-stratified bootstrap (the same draws for every method)."""
    alpha: float = 0.05
    """Significance level after Holm's correction."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """How predictions are read and outcomes decided (the evaluator's rule)."""
    reference: str | None = None
    """The method the others are compared with, by name (None: the first given)."""


@dataclass(frozen=True)
class Method:
    """One predictions file scored per tuple: ``pred`` outcome index, ``pair_iou`` in [0, 1] (length n)."""

    name: str
    path: str
    sha256: str
    pred: np.ndarray
    pair_iou: np.ndarray


def holm(pvalues: list[float]) -> list[float]:
    """Holm-adjusted p-values (step-down, monotone, capped at 1), in the input order."""
    m = len(pvalues)
    order = np.argsort(pvalues)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted.tolist()


def mcnemar_exact(correct_a: np.ndarray, correct_b: np.ndarray) -> dict[str, Any]:
    """Exact two-sided McNemar test on paired 0/1 correctness; b: A right, B wrong; c: A wrong, B right."""
    from scipy.stats import binomtest

    b = int(np.sum(correct_a & ~correct_b))
    c = int(np.sum(~correct_a & correct_b))
    p = 1.0 if b + c == 0 else float(binomtest(min(b, c), b + c, 0.5).pvalue)
    return {"a_only_correct": b, "b_only_correct": c, "p": p}


def _paired(boot: StratifiedBootstrap, values_a, values_b, defined) -> dict[str, Any] | None:
    """Δ of the mean over ``defined`` tuples with its paired-bootstrap CI and two-sided p-value."""
    n = int(defined.sum())
    if n == 0:
        return None
    diff = values_b - values_a
    delta = float(diff[defined].mean())
    stats = boot.means(diff, defined)
    return _summary(boot, delta, stats, n)


def _summary(boot: StratifiedBootstrap, delta: float, stats: np.ndarray, n: int) -> dict[str, Any]:
    far = np.abs(stats - delta) >= abs(delta) - 1e-12
    p = float((1 + far.sum()) / (len(stats) + 1))
    lo, hi = boot.interval(stats)
    return {"delta": delta, "ci": [lo, hi], "p": min(1.0, p), "n": n}


def _metric_deltas(boot, truth, a: Method, b: Method, subset: np.ndarray) -> dict[str, Any]:
    ca, cb = (a.pred == truth).astype(float), (b.pred == truth).astype(float)
    out: dict[str, Any] = {}
    for name, cls in _DEFINED_ON.items():
        va, vb = (a.pair_iou, b.pair_iou) if name == "movable_iou" else (ca, cb)
        out[name] = _paired(boot, va, vb, subset & (truth == cls))
    return out


def _check_same_tuples(a: TupleScores, b: TupleScores, name_b: str, name_a: str) -> None:
    """Raise unless ``b`` was scored on ``a``'s tuples (same ids in the same order, same true outcomes)."""
    if a.ids != b.ids or not np.array_equal(a.truth, b.truth):
        raise EvaluationError(f"{name_b} was scored on other tuples than {name_a}; a paired comparison needs the "
                              "same split")


def paired_movable_iou(a: TupleScores, b: TupleScores, cfg: CompareConfig = CompareConfig()) -> dict[str, Any] | None:
    """Δ movable IoU of ``b`` over ``a`` (scored on the same tuples) with its paired-bootstrap CI and two-sided
    p-value, exactly as ``compare_scores`` reports it, without the other metrics and breakdowns; None if the
    split has no moved tuple."""
    _check_same_tuples(a, b, "the second method", "the first")
    return _paired(StratifiedBootstrap(a.truth, cfg.bootstrap), a.pair_iou, b.pair_iou, a.truth == MOVED)


def compare_methods(paths: list[str | Path], data: str | Path, names: list[str] | None = None,
                    cfg: CompareConfig = CompareConfig()) -> dict[str, Any]:
    """Compare predictions files 2..k with the first on the split in ``data``; a JSON-able report."""
    if len(paths) < 2:
        raise EvaluationError("compare needs at least two predictions files (the first is the reference)")
    names = _check_names(list(names) if names else [Path(p).stem for p in paths], len(paths))
    gt = load_ground_truth(data, cfg.eval.verify_files)
    sizes = moved_sizes(gt)
    scored = []
    for path in paths:
        s, sha = score_predictions(path, gt, cfg.eval)
        scored.append((str(path), sha, tuple_scores(gt, s, sizes)))
    dataset = {"name": gt.manifest.get("dataset"), "version": gt.manifest.get("version"),
               "split": gt.manifest.get("split"), "size": len(gt.ids), "manifest_sha256": gt.manifest_sha256}
    return compare_scores(names, scored, dataset, cfg)


def _check_names(names: list[str], n: int) -> list[str]:
    if len(names) != n:
        raise EvaluationError(f"--names gives {len(names)} names for {n} predictions files")
    if len(set(names)) != len(names):
        raise EvaluationError(f"method names must differ, got {names}; pass --names")
    return names


def compare_scores(names: list[str], scored: list[tuple[str, str, TupleScores]], dataset: dict[str, Any],
                   cfg: CompareConfig = CompareConfig()) -> dict[str, Any]:
    """Compare methods 2..k with the first from their per-tuple scores ((source, sha256, scores) each) on the
    same tuples of the split described by ``dataset``; a JSON-able report."""
    names = _check_names(names, len(scored))
    if cfg.reference is not None:
        if cfg.reference not in names:
            raise EvaluationError(f"--reference {cfg.reference!r} is none of the compared methods "
                                  f"({', '.join(repr(n) for n in names)})")
        k = names.index(cfg.reference)
        names, scored = [names[k], *names[:k], *names[k + 1:]], [scored[k], *scored[:k], *scored[k + 1:]]
    first = scored[0][2]
    for name, (_, _, sc) in zip(names[1:], scored[1:]):
        _check_same_tuples(first, sc, name, names[0])
    methods = [Method(n, src, sha, sc.pred.copy(), sc.pair_iou.copy()) for n, (src, sha, sc) in zip(names, scored)]
    truth, sizes = first.truth, first.moved_size
    boot = StratifiedBootstrap(truth, cfg.bootstrap)
    everything = np.ones(len(truth), bool)
    ref = methods[0]
    comparisons = []
    for other in methods[1:]:
        deltas = _metric_deltas(boot, truth, ref, other, everything)
        ca, cb = (ref.pred == truth).astype(float), (other.pred == truth).astype(float)
        stats = boot.balanced_accuracy_means(cb) - boot.balanced_accuracy_means(ca)
        deltas["balanced_accuracy"] = _summary(boot, _balanced(truth, cb) - _balanced(truth, ca), stats, len(truth))
        comparisons.append({
            "a": ref.name, "b": other.name, "metrics": deltas,
            "mcnemar": mcnemar_exact(ref.pred == truth, other.pred == truth),
            "by_factor": _by_factor(first.factors, boot, truth, ref, other),
            "by_size": _by_size(sizes, boot, truth, ref, other),
        })
    _apply_holm(comparisons, cfg.alpha)
    return {
        "protocol": PROTOCOL,
        "dataset": dataset,
        "bootstrap": {"resamples": cfg.bootstrap.resamples, "seed": cfg.bootstrap.seed, "level": cfg.bootstrap.level,
                      "stratified_by": "true outcome", "paired": True},
        "alpha": cfg.alpha,
        "reference": ref.name,
        "methods": [{"name": m.name, "predictions": m.path, "sha256": m.sha256, "metrics": _levels(truth, m),
                     "ci": _level_cis(boot, truth, m), "movable_iou_by_size": _iou_by_size(sizes, boot, truth, m)}
                    for m in methods],
        "comparisons": comparisons,
    }


def _balanced(truth: np.ndarray, correct: np.ndarray) -> float:
    """Mean per-class recall of 0/1 ``correct`` (the evaluator's balanced accuracy, from correctness alone)."""
    return float(np.mean([correct[truth == c].mean() for c in range(len(OUTCOMES)) if np.any(truth == c)]))


def _levels(truth: np.ndarray, m: Method) -> dict[str, float | None]:
    """Each method's own headline values, as the evaluator reports them."""
    headline = _headline(truth, m.pred, m.pair_iou, None)
    return {name: headline[name]["value"] for name in METRICS}


def _level_cis(boot, truth: np.ndarray, m: Method) -> dict[str, list[float] | None]:
    """The 95 % CI of each headline value (the evaluator's stratified bootstrap, the same draws for all)."""
    headline = _headline(truth, m.pred, m.pair_iou, boot)
    return {name: (list(headline[name]["ci"]) if headline[name]["ci"] is not None else None) for name in METRICS}


def _by_factor(factors: dict[str, list[str]], boot, truth, a: Method, b: Method) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in FACTORS:
        vals = np.asarray(factors[f])
        out[f] = {v: _metric_deltas(boot, truth, a, b, vals == v) for v in sorted(set(vals.tolist()))}
    return out


def _by_size(sizes, boot, truth, a: Method, b: Method) -> dict[str, Any]:
    return {name: _paired(boot, a.pair_iou, b.pair_iou, sel) for name, sel in size_bins(sizes, truth)}


def _iou_by_size(sizes, boot, truth, m: Method) -> dict[str, Any]:
    out = {}
    for name, sel in size_bins(sizes, truth):
        n = int(sel.sum())
        ci = boot.mean_ci(m.pair_iou, sel) if n else None
        out[name] = {"value": float(m.pair_iou[sel].mean()) if n else None, "ci": list(ci) if ci else None, "n": n}
    return out


def _apply_holm(comparisons: list[dict[str, Any]], alpha: float) -> None:
    """Holm per metric over the comparisons (and for McNemar); marks ``significant`` at ``alpha``."""
    for key in (*METRICS, "mcnemar"):
        entries = [c["mcnemar"] if key == "mcnemar" else c["metrics"][key] for c in comparisons]
        present = [e for e in entries if e is not None]
        for e, adj in zip(present, holm([e["p"] for e in present])):
            e["p_holm"] = adj
            e["significant"] = adj < alpha


def format_comparison(report: dict[str, Any]) -> str:
    """A readable table: one block per comparison, Δ with CI, p, Holm-adjusted p and a verdict."""
    d = report["dataset"]
    lines = [f"{d['version']}/{d['split']} ({d['size']} tuples); paired bootstrap, "
             f"{report['bootstrap']['resamples']} resamples, stratified by true outcome; Holm over "
             f"{len(report['comparisons'])} comparison(s) per metric; alpha {report['alpha']}"]
    pct = {"movable_iou": False}
    lines += ["", "each method (95 % CI):"]
    rows = [("method", *METRICS)]
    for m in report["methods"]:
        cells = []
        for name in METRICS:
            v, ci = m["metrics"][name], (m.get("ci") or {}).get(name)
            f = (lambda x: f"{x:.3f}") if not pct.get(name, True) else (lambda x: f"{100 * x:.1f}")
            unit = "" if not pct.get(name, True) else " %"
            cells.append("–" if v is None else f(v) + unit + (f" [{f(ci[0])}, {f(ci[1])}]" if ci else ""))
        mark = " (reference)" if m["name"] == report.get("reference", report["methods"][0]["name"]) else ""
        rows.append((m["name"] + mark, *cells))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines += ["  " + "  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows]
    for c in report["comparisons"]:
        lines.append("")
        lines.append(f"{c['b']}  vs  {c['a']}")
        rows = [("metric", "Δ (B − A)", "95 % CI", "p", "p (Holm)", "")]
        for name in METRICS:
            e = c["metrics"][name]
            if e is None:
                rows.append((name, "–", "–", "–", "–", "no tuples"))
                continue
            f = (lambda v: f"{v:+.3f}") if not pct.get(name, True) else (lambda v: f"{100 * v:+.1f} pt")
            rows.append((name, f(e["delta"]), f"[{f(e['ci'][0])}, {f(e['ci'][1])}]", f"{e['p']:.4f}",
                         f"{e['p_holm']:.4f}", "significant" if e["significant"] else "not significant"))
        mc = c["mcnemar"]
        rows.append(("outcome correctness (McNemar)", f"B-only {mc['b_only_correct']}, A-only {mc['a_only_correct']}",
                     "", f"{mc['p']:.4f}", f"{mc['p_holm']:.4f}",
                     "significant" if mc["significant"] else "not significant"))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines) + "\n"


def plot_comparison(report: dict[str, Any], out: str | Path) -> None:
    """PNG: movable IoU per moved-object size bin for every method (95 % CIs), and the paired Δ per bin."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise EvaluationError("--plot needs matplotlib: pip install matplotlib (or the [sim] extra)") from None
    import io

    methods, comps = report["methods"], report["comparisons"]
    bins = list(methods[0]["movable_iou_by_size"])
    x = np.arange(len(bins))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, series, title in ((ax1, [(m["name"], m["movable_iou_by_size"]) for m in methods],
                               "movable IoU by moved-object size (95 % CI)"),
                              (ax2, [(f"{c['b']} − {c['a']}", c["by_size"]) for c in comps],
                               "Δ movable IoU by size (95 % paired CI)")):
        width = 0.8 / len(series)
        for k, (label, per_bin) in enumerate(series):
            es = [per_bin[b] for b in bins]
            key = "value" if ax is ax1 else "delta"
            vals = np.array([e[key] if e and e.get(key) is not None else np.nan for e in es])
            err = np.array([[v - e["ci"][0], e["ci"][1] - v] if e and e.get("ci") else [np.nan, np.nan]
                            for v, e in zip(vals, es)]).T
            ax.bar(x + k * width, vals, width, yerr=err, capsize=3, label=label)
        n = [methods[0]["movable_iou_by_size"][b]["n"] for b in bins]
        ax.set_xticks(x + width * (len(series) - 1) / 2, [f"{b}\n(n {k})" for b, k in zip(bins, n)])
        ax.set_title(title, fontsize=10)
        ax.axhline(0, color="black", lw=0.8)
        ax.legend(fontsize=8)
    d = report["dataset"]
    fig.suptitle(f"{d['version']}/{d['split']} ({d['size']} tuples)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomic(Path(out), buf.getvalue())
