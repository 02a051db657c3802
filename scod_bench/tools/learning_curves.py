"""``scod-bench curves``: learning curves of training runs, drawn from their run records (no torch needed).

Reads each run directory's ``run.json`` and ``metrics.jsonl`` (the formats ``scod_bench.models.train``
writes) and draws two panels against training samples seen (step x batch size): the logged training loss
and one validation metric, with the selected pass (``run.json``'s ``selected``) marked. The figure is SVG
(or PNG by the file suffix), written atomically; the same records give the same bytes.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.evaluation.evaluate import SIZE_BIN_NAMES

METRIC_NAMES = {"movable_iou": "movable IoU", "balanced_accuracy": "balanced accuracy",
                "immovable_accuracy": "immovable accuracy", "free_space_accuracy": "free-space accuracy",
                "score": "selection score",
                **{f"movable_iou_{b}": f"movable IoU, {b.replace('-', '–')} objects"
                   for b in SIZE_BIN_NAMES}}
METRICS = tuple(METRIC_NAMES)
"""What the validation panel can show: an evaluator metric, a size bin's movable IoU (``movable_iou_0-1%``, ...;
passes validated before the bins were logged have none), or ``score`` (the run's ``select_on`` sum)."""


@dataclass(frozen=True)
class RunCurves:
    """One run's record: the training loss and the validation passes, by step."""

    name: str
    batch_size: int
    loss: list[tuple[int, float]]
    """(step, mean loss of the logged interval)."""
    val: list[tuple[int, dict]]
    """(step, {metric: value}); a pass's ``score`` is stored as a metric too."""
    selected: int | None
    """The step of the pass ``model.pt`` holds (None: the run has not ended or did not validate)."""
    val_split: str | None
    """The last two parts of the validation split's path (e.g. ``full/val``)."""

    @property
    def samples(self) -> int:
        """Training samples seen by the last logged step."""
        return self.batch_size * max([s for s, _ in self.loss] + [s for s, _ in self.val] + [0])


def _count(value, where: str) -> int:
    """A step or batch count: a JSON integer >= 0 (not a bool, a float or a string); ScodError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ScodError(f"{where} is {json.dumps(value)[:40]}, not a whole number of steps; fix the run record")
    return value


def _number(value, where: str) -> float:
    """A finite JSON number; ScodError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScodError(f"{where} is {json.dumps(value)[:40]}, not a finite number; fix the run record")
    return float(value)


def _record_line(rec, where: str, loss: list, val: list) -> None:
    """Add one metrics.jsonl record to ``loss`` or ``val``; ScodError naming the line if it is not one."""
    if not isinstance(rec, dict):
        raise ScodError(f"{where} is not a metrics record (a JSON object with a step)")
    step = _count(rec.get("step"), f"{where}: step")
    if rec.get("loss") is not None:
        loss.append((step, _number(rec["loss"], f"{where}: loss")))
    elif isinstance(rec.get("val"), dict):
        metrics = {k: (None if v is None else _number(v, f"{where}: val.{k}")) for k, v in rec["val"].items()
                   if k in METRICS and not isinstance(v, (dict, list, str))}
        if "score" in rec:
            metrics["score"] = _number(rec["score"], f"{where}: score")
        val.append((step, metrics))


def read_run(run_dir: Path, name: str | None = None) -> RunCurves:
    """The curves of a run directory; ScodError names what is missing or unreadable."""
    run_dir = Path(run_dir)
    try:
        record = json.loads((run_dir / "run.json").read_text())
        lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    except FileNotFoundError as exc:
        raise ScodError(f"{run_dir} is not a training run directory (no {Path(exc.filename).name}); pass the "
                        "--out of a scod-bench train run") from None
    except (OSError, ValueError, RecursionError) as exc:
        raise ScodError(f"{run_dir}: cannot read the run record ({type(exc).__name__})") from None
    if not isinstance(record, dict):
        raise ScodError(f"{run_dir}/run.json is not a run record (a JSON object)")
    loss, val = [], []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except (ValueError, RecursionError):
            raise ScodError(f"{run_dir}/metrics.jsonl line {n} is not a metrics record (not JSON)") from None
        _record_line(rec, f"{run_dir}/metrics.jsonl line {n}", loss, val)
    train = record.get("train")
    batch = train.get("batch_size") if isinstance(train, dict) else None
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ScodError(f"{run_dir}/run.json has no train.batch_size (a whole number >= 1)")
    chosen = record.get("selected")
    selected = chosen.get("step") if isinstance(chosen, dict) else None
    if selected is not None:
        selected = _count(selected, f"{run_dir}/run.json: selected.step")
    val_path = record.get("val")
    return RunCurves(name or run_dir.name, batch, loss, val, selected,
                     "/".join(Path(val_path).parts[-2:]) if isinstance(val_path, str) else None)


def until(run: RunCurves, samples: int) -> RunCurves:
    """``run`` cut to the steps that had seen at most ``samples`` training samples (runs of different lengths read
    at equal samples); its selected pass is kept only if it falls inside."""
    last = samples // run.batch_size
    selected = run.selected if run.selected is not None and run.selected <= last else None
    return dataclasses.replace(run, loss=[p for p in run.loss if p[0] <= last],
                               val=[p for p in run.val if p[0] <= last], selected=selected)


def _plain(text: str) -> str:
    """A label as matplotlib shows it literally: ``$`` would open mathtext."""
    return text.replace("$", r"\$")


def _smooth(values: list[float], window: int) -> list[float]:
    """Trailing mean over ``window`` logged points (the loss of single intervals is noisy)."""
    out, acc = [], 0.0
    for i, v in enumerate(values):
        acc += v
        if i >= window:
            acc -= values[i - window]
        out.append(acc / min(i + 1, window))
    return out


def draw(runs: list[RunCurves], out: Path, metric: str = "movable_iou", smooth: int = 20,
         title: str | None = None) -> Path:
    """Write the two-panel figure of ``runs`` to ``out`` (.svg or .png)."""
    if metric not in METRICS:
        raise ScodError(f"--metric {metric!r} is not one of {', '.join(METRICS)}")
    fmt = Path(out).suffix.lower().lstrip(".")
    if fmt not in ("svg", "png"):
        raise ScodError(f"--out {out}: write .svg or .png")
    if not runs:
        raise ScodError("no runs to draw")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with matplotlib.rc_context({"svg.hashsalt": "scod-bench", "svg.fonttype": "none", "font.size": 9}):
        fig, (ax_loss, ax_val) = plt.subplots(1, 2, figsize=(10, 3.6))
        for i, run in enumerate(runs):
            color = f"C{i % 10}"
            if run.loss:
                x = [run.batch_size * s / 1000 for s, _ in run.loss]
                ax_loss.plot(x, _smooth([v for _, v in run.loss], smooth), color=color, lw=1.2, label=_plain(run.name))
            points = [(s, v[metric]) for s, v in run.val if v.get(metric) is not None]
            if points:
                label = _plain(run.name + (f" (val: {run.val_split})" if run.val_split else ""))
                ax_val.plot([run.batch_size * s / 1000 for s, _ in points], [v for _, v in points], "o-",
                            color=color, ms=3, lw=1.2, label=label)
                chosen = [(s, v) for s, v in points if s == run.selected]
                if chosen:
                    ax_val.plot([run.batch_size * chosen[0][0] / 1000], [chosen[0][1]], "*", color=color, ms=11,
                                mec="black", mew=0.6)
        name = METRIC_NAMES[metric]
        ax_loss.set(xlabel="training samples seen (thousands)", ylabel=f"training loss ({smooth}-point mean)",
                    title="training loss (each model's own loss)", yscale="log")
        ax_val.set(xlabel="training samples seen (thousands)", ylabel=name, title=f"validation {name} (★ selected pass)")
        for ax in (ax_loss, ax_val):
            ax.grid(alpha=0.3)
        ax_val.legend(fontsize=7, loc="lower right")
        if title:
            fig.suptitle(_plain(title))
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=110, metadata={"Date": None} if fmt == "svg" else {"Software": None})
        plt.close(fig)
    write_atomic(Path(out), buf.getvalue())
    return Path(out)
