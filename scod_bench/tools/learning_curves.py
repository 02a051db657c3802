"""``scod-bench curves``: learning curves of training runs, drawn from their run records (no torch needed).

Reads each run directory's ``run.json`` and ``metrics.jsonl`` (the formats ``scod_bench.models.train``
writes) and draws two panels against training samples seen (step x batch size): the logged training loss
and one validation metric, with the selected pass (``run.json``'s ``selected``) marked. The figure is SVG
(or PNG by the file suffix), written atomically; the same records give the same bytes.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError

METRIC_NAMES = {"movable_iou": "movable IoU", "balanced_accuracy": "balanced accuracy",
                "immovable_accuracy": "immovable accuracy", "free_space_accuracy": "free-space accuracy",
                "score": "selection score"}
METRICS = tuple(METRIC_NAMES)
"""What the validation panel can show: an evaluator metric, or ``score`` (the run's ``select_on`` sum)."""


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


def read_run(run_dir: Path, name: str | None = None) -> RunCurves:
    """The curves of a run directory; ScodError names what is missing or unreadable."""
    run_dir = Path(run_dir)
    try:
        record = json.loads((run_dir / "run.json").read_text())
        lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    except FileNotFoundError as exc:
        raise ScodError(f"{run_dir} is not a training run directory (no {Path(exc.filename).name}); pass the "
                        "--out of a scod-bench train run") from None
    except (OSError, ValueError) as exc:
        raise ScodError(f"{run_dir}: cannot read the run record ({exc})") from None
    loss, val = [], []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            if "loss" in rec and rec["loss"] is not None:
                loss.append((int(rec["step"]), float(rec["loss"])))
            elif isinstance(rec.get("val"), dict):
                val.append((int(rec["step"]), dict(rec["val"], **({"score": rec["score"]} if "score" in rec else {}))))
        except (ValueError, KeyError, TypeError):
            raise ScodError(f"{run_dir}/metrics.jsonl line {n} is not a metrics record") from None
    try:
        batch = int(record["train"]["batch_size"])
    except (KeyError, TypeError, ValueError):
        raise ScodError(f"{run_dir}/run.json has no train.batch_size") from None
    selected = record.get("selected", {}).get("step") if isinstance(record.get("selected"), dict) else None
    val_path = record.get("val")
    return RunCurves(name or run_dir.name, batch, loss, val, selected,
                     "/".join(Path(val_path).parts[-2:]) if isinstance(val_path, str) else None)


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
                ax_loss.plot(x, _smooth([v for _, v in run.loss], smooth), color=color, lw=1.2, label=run.name)
            points = [(s, v[metric]) for s, v in run.val if v.get(metric) is not None]
            if points:
                label = run.name + (f" (val: {run.val_split})" if run.val_split else "")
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
            fig.suptitle(title)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=110, metadata={"Date": None} if fmt == "svg" else {"Software": None})
        plt.close(fig)
    write_atomic(Path(out), buf.getvalue())
    return Path(out)
