"""The main job (``scod-bench demo``): the embedded default, end to end, on the CPU.

generate the v1 ``mini`` splits -> predict every shipped baseline checkpoint on every
test split (and on swapped inputs) -> evaluate -> submit to a local leaderboard copy ->
render it (Markdown, HTML) -> qualitative grids -> an immovable-object map of a held-out
layout, scored for the exact labeller and every baseline -> the results table.

Layout of ``OUT`` (default ``out/demo``)::

    data/<version>/<size>/<split>/    the generated splits (manifest.json, data/*.parquet)
    predictions/<baseline>/<split>.jsonl
    reports/<baseline>/<split>.json    the evaluator's reports
    leaderboard/leaderboard.json       + README.md, index.html
    figures/<split>--<baseline>.png
    map/<family>-<seed>/<predictor>/   map.png, map.csv, map.json
    results.md, summary.json           the table printed at the end; every path and step time

Re-runnable: a split is reused when its manifest matches the request and every file
verifies; every other step records its inputs (checkpoint and manifest hashes, configs)
and the sha256 of its outputs in ``OUT/.steps/``, and is skipped when both still match.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.core.jsonable import to_jsonable
from scod_bench.core.split_roles import MAIN_TEST_SPLITS, TEST_SPLITS, VALIDATION_SPLIT
from scod_bench.core.versions import software_versions
from scod_bench.data.manifest import sha256_of
from scod_bench.data.split_format import MANIFEST
from scod_bench.evaluation.leaderboard import format_metric
from scod_bench.models.shipped import ShippedCheckpoint, read_index

from .immovable_map import MapConfig

SC_TEST_SPLITS = TEST_SPLITS


@dataclass(frozen=True)
class DemoConfig:
    out: Path = Path("out/demo")
    version: str = "v1"
    size: str = "mini"
    """Split size: "mini", "full" or a number of tuples per split."""
    splits: tuple[str, ...] = ("train", VALIDATION_SPLIT, *SC_TEST_SPLITS)
    """Splits generated."""
    test_splits: tuple[str, ...] = SC_TEST_SPLITS
    """Splits every baseline is scored on (a subset of ``splits``)."""
    checkpoints: Path = Path("baselines/checkpoints")
    baselines: tuple[ShippedCheckpoint, ...] | None = None
    """The checkpoints run; None: every one of ``checkpoints``/index.json, in its order."""
    workers: int = 2
    """Generation worker processes."""
    threads: int = 2
    """Torch CPU threads for prediction."""
    batch_size: int = 16
    show_splits: tuple[str, ...] = MAIN_TEST_SPLITS
    """A qualitative grid of the last baseline on each of these splits."""
    show_rows: int = 6
    map_split: str = "test-id"
    """The map uses this split's palettes, objects, camera and DOFs..."""
    map_scene: tuple[str, int] = ("apartment", 801)
    """...in this layout (family, seed): a held-out test-id layout with several poses near walls."""
    map: MapConfig = field(default_factory=lambda: MapConfig(grid_step=1.0, headings=4, experiments=1))
    progress: bool = True


# ------------------------------------------------------------------ step records


class StepRecords:
    """``OUT/.steps/<step>.json``: a step's inputs and the sha256 of each output file."""

    def __init__(self, out: Path):
        self.dir = out / ".steps"

    def _path(self, step: str) -> Path:
        return self.dir / (step.replace("/", "__") + ".json")

    def fresh(self, step: str, inputs: dict[str, Any]) -> bool:
        """True if ``step`` ran with these inputs and its outputs are still what it wrote."""
        try:
            rec = json.loads(self._path(step).read_text())
        except (OSError, json.JSONDecodeError):
            return False
        if rec.get("inputs") != json.loads(json.dumps(inputs)):
            return False
        return all(Path(p).is_file() and sha256_of(Path(p)) == h for p, h in rec.get("outputs", {}).items())

    def record(self, step: str, inputs: dict[str, Any], outputs: list[Path]) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        doc = {"inputs": inputs, "outputs": {str(p): sha256_of(p) for p in outputs}}
        write_atomic(self._path(step), json.dumps(doc, indent=1, default=str) + "\n")


# ------------------------------------------------------------------ the job


class Demo:
    """Runs the steps in order; ``summary`` collects paths, timings and reuse per step."""

    def __init__(self, cfg: DemoConfig):
        if cfg.baselines is None:
            cfg = replace(cfg, baselines=read_index(cfg.checkpoints))
        self.cfg = cfg
        self.out = Path(cfg.out)
        self.steps = StepRecords(self.out)
        self.summary: dict[str, Any] = {"config": to_jsonable(asdict(cfg)), "steps": [], "files": {}}
        self.reports: dict[tuple[str, str], dict[str, Any]] = {}
        self._models: dict[str, Any] = {}

    # -- plumbing
    def say(self, msg: str) -> None:
        if self.cfg.progress:
            print(f"demo: {msg}", file=sys.stderr, flush=True)

    def _timed(self, name: str, fn: Callable[[], bool]) -> None:
        self.say(f"[{len(self.summary['steps']) + 1}] {name}")
        t0 = time.perf_counter()
        reused = fn()
        dt = time.perf_counter() - t0
        self.summary["steps"].append({"step": name, "seconds": round(dt, 1), "reused": bool(reused)})
        self.say(f"    {'reused' if reused else 'done'} in {dt:.1f} s")

    def split_dir(self, split: str) -> Path:
        return self.out / "data" / self.cfg.version / self.cfg.size / split

    def manifest_sha(self, split: str) -> str:
        return sha256_of(self.split_dir(split) / MANIFEST)

    def checkpoint(self, b: ShippedCheckpoint) -> Path:
        p = Path(self.cfg.checkpoints) / b.file
        if not p.is_file():
            raise ScodError(f"shipped checkpoint {p} is missing; run the demo from the repository root, pass "
                            f"--checkpoints DIR, or train it with the recipe in baselines/README.md")
        return p

    def model(self, b: ShippedCheckpoint):
        if b.model not in self._models:
            from scod_bench.models.checkpoint import load_model

            self._models[b.model] = load_model(b.model, self.checkpoint(b))[0].eval()
        return self._models[b.model]

    # -- steps
    def run(self) -> dict[str, Any]:
        self._check()
        t0 = time.perf_counter()
        for split in self.cfg.splits:
            self._timed(f"generate {self.cfg.version}/{split} ({self.cfg.size})", lambda s=split: self.generate(s))
            self.verify(split)
        import torch

        torch.set_num_threads(self.cfg.threads)
        for b in self.cfg.baselines:
            for split in self.cfg.test_splits:
                self._timed(f"predict {b.model} on {split}", lambda b=b, s=split: self.predict(b, s))
        self._timed("evaluate", self.evaluate)
        self._timed("leaderboard (submit + render)", self.leaderboard)
        for split in self.cfg.show_splits:
            self._timed(f"figure {split}", lambda s=split: self.figure(s))
        self._timed("immovable-object map", self.immovable_map)
        self.summary["seconds"] = round(time.perf_counter() - t0, 1)
        table = self.results_table()
        write_atomic(self.out / "results.md", table)
        self.summary["files"]["results"] = str(self.out / "results.md")
        write_atomic(self.out / "summary.json", json.dumps(self.summary, indent=1) + "\n")
        self.summary["table"] = table
        return self.summary

    def _check(self) -> None:
        from scod_bench.generation.splits import load_spec

        for split in self.cfg.splits:
            load_spec(split, self.cfg.version)  # unknown names fail before any work
        missing = [s for s in (*self.cfg.test_splits, *self.cfg.show_splits)
                   if s not in self.cfg.splits]
        if missing:
            raise ScodError(f"split(s) {missing} are scored or drawn but not generated; add them to the splits")
        for b in self.cfg.baselines:
            self.checkpoint(b)

    def generate(self, split: str) -> bool:
        from scod_bench.generation.generate import GenerateRequest, generate_split, manifest_holds, previous_manifest
        from scod_bench.generation.splits import load_spec

        spec = load_spec(split, self.cfg.version)
        d = self.split_dir(split)
        n = spec.size(self.cfg.size)
        self.summary["files"].setdefault("splits", {})[split] = str(d)
        size_name = self.cfg.size if not str(self.cfg.size).isdigit() else "custom"
        req = GenerateRequest(spec, size_name, n, d, workers=self.cfg.workers)
        previous = previous_manifest(req)
        if previous is not None and manifest_holds(d, previous):
            return True
        result = generate_split(req, progress=self.cfg.progress)
        for p in result["repaired"]:
            self.say(f"    {p} did not match its manifest; generated it again")
        return False

    def verify(self, split: str) -> None:
        """Compare the generated split with the pinned release; the verdict goes to the log and the summary."""
        from scod_bench.data.verify import verify_split

        try:
            report = verify_split(self.split_dir(split))
            verdict, lines = report.verdict, report.lines()
        except ScodError as e:  # e.g. more tuples than any pinned size of the split
            verdict, lines = "not pinned", [f"not compared with the release: {e}"]
        self.summary.setdefault("release", {})[split] = verdict
        for line in lines:
            self.say(f"    {line}")

    def _pred_path(self, b: ShippedCheckpoint, split: str) -> Path:
        return self.out / "predictions" / b.model / f"{split}.jsonl"

    def predict(self, b: ShippedCheckpoint, split: str) -> bool:
        from scod_bench.models.device import flush_denormals
        from scod_bench.models.predict import write_predictions

        out = self._pred_path(b, split)
        inputs = {"checkpoint_sha256": sha256_of(self.checkpoint(b)), "manifest_sha256": self.manifest_sha(split),
                  "swap": True, "model": b.model}
        self.summary["files"].setdefault("predictions", {})[f"{b.model}/{split}"] = str(out)
        if self.steps.fresh(f"predict/{b.model}/{split}", inputs):
            return True
        with flush_denormals(True):
            res = write_predictions(self.model(b), self.split_dir(split), out, batch_size=self.cfg.batch_size,
                                    swap=True, progress=self.cfg.progress)
        self.summary.setdefault("ms_per_pair", {})[f"{b.model}/{split}"] = round(res["ms_per_pair"], 2)
        self.steps.record(f"predict/{b.model}/{split}", inputs, [out])
        return False

    def evaluate(self) -> bool:
        from scod_bench.evaluation.evaluate import evaluate, load_ground_truth

        for split in self.cfg.test_splits:
            gt = load_ground_truth(self.split_dir(split))
            for b in self.cfg.baselines:
                report = evaluate(self._pred_path(b, split), gt)
                path = self.out / "reports" / b.model / f"{split}.json"
                write_atomic(path, json.dumps(report, indent=1) + "\n")
                self.reports[(b.model, split)] = report
                self.summary["files"].setdefault("reports", {})[f"{b.model}/{split}"] = str(path)
        return False

    def leaderboard(self) -> bool:
        """Submit every (baseline, split) not on the local copy yet; render it. Reused if nothing was new."""
        from scod_bench.evaluation.leaderboard import Method, Submission, load, render, submit

        d = self.out / "leaderboard"
        path = d / "leaderboard.json"
        on_board = set()
        if path.exists():
            on_board = {(e.get("predictions_sha256"), e["dataset"].get("manifest_sha256")) for e in load(path)["entries"]}
        added = 0
        for (model, split), report in self.reports.items():
            key = (report["predictions"]["sha256"], report["dataset"]["manifest_sha256"])
            if key in on_board:
                continue
            b = next(b for b in self.cfg.baselines if b.model == model)
            params = sum(p.numel() for p in self.model(b).parameters())
            sub = Submission(self._pred_path(b, split), self.split_dir(split),
                             Method(b.demo_label, b.description, None, int(params)), submitter="scod-bench demo",
                             notes=f"scod-bench demo, {self.cfg.size} splits, shipped checkpoint {b.file}",
                             training_data=b.training_data)
            submit(sub, path)
            added += 1
        doc = load(path)
        size = self.cfg.size if not str(self.cfg.size).isdigit() else "custom"  # the splits' size name
        write_atomic(d / "README.md", render(doc, "md", path=path, main_size=size))
        write_atomic(d / "ablations.md", render(doc, "md", path=path, page="ablations", main_size=size))
        write_atomic(d / "index.html", render(doc, "html", path=path, main_size=size))
        self.summary["files"]["leaderboard"] = {"json": str(path), "markdown": str(d / "README.md"),
                                                "ablations": str(d / "ablations.md"), "html": str(d / "index.html")}
        return added == 0

    def figure(self, split: str) -> bool:
        from .show import ShowRequest, show

        b = self.cfg.baselines[-1]
        out = self.out / "figures" / f"{split}--{b.model}.png"
        pred = self._pred_path(b, split)
        inputs = {"predictions_sha256": sha256_of(pred), "manifest_sha256": self.manifest_sha(split),
                  "rows": self.cfg.show_rows}
        self.summary["files"].setdefault("figures", {})[split] = str(out)
        if self.steps.fresh(f"figure/{split}", inputs):
            return True
        show(ShowRequest(self.split_dir(split), out, pred, sample=self.cfg.show_rows))
        self.steps.record(f"figure/{split}", inputs, [out])
        return False

    def immovable_map(self) -> bool:
        from scod_bench.generation.experiment import GENERATOR_VERSION, ActionConfig, ExperimentConfig
        from scod_bench.generation.splits import load_spec
        from scod_bench.sim.layout import SceneConfig, build_layout
        from scod_bench.sim.session import CameraConfig, SimSession

        from .immovable_map import ModelClassifier, config_meta, oracle, run_maps, write_map

        spec = load_spec(self.cfg.map_split, self.cfg.version)
        family, seed = self.cfg.map_scene
        scene = SceneConfig(family, seed, spec.palettes, spec.object_set)
        exp_cfg = ExperimentConfig(scene=scene, camera=CameraConfig(spec.fov_deg, spec.resolution),
                                   actions=ActionConfig(dofs=spec.dofs))
        root = self.out / "map" / f"{scene.family}-{scene.scene_seed}"
        predictors = {"oracle": "oracle (exact labeller)", **{b.model: b.demo_label for b in self.cfg.baselines}}
        inputs = {"scene": to_jsonable(asdict(scene)), "map": config_meta(self.cfg.map), "generator": GENERATOR_VERSION,
                  "checkpoints": {b.model: sha256_of(self.checkpoint(b)) for b in self.cfg.baselines}}
        self.summary["files"]["map"] = {p: str(root / p / "map.png") for p in predictors}
        if self.steps.fresh("map", inputs):
            self.summary["map"] = {p: json.loads((root / p / "map.json").read_text())["score"] for p in predictors}
            return True
        classifiers = {"oracle": oracle, **{b.model: ModelClassifier(self.model(b)) for b in self.cfg.baselines}}
        layout = build_layout(scene)
        session = SimSession(layout, exp_cfg.camera)
        try:
            maps = run_maps(session, layout, self.cfg.map, classifiers, exp_cfg, progress=self.cfg.progress)
        finally:
            session.close()
        scores, outputs = {}, []
        for p, points in maps.items():
            meta = {"scene": f"{scene.family}/{scene.scene_seed}", "predictor": predictors[p],
                    "config": config_meta(self.cfg.map), "dofs": list(spec.dofs), "software": software_versions()}
            scores[p] = write_map(root / p, layout, points, meta)
            outputs += [root / p / f for f in ("map.png", "map.csv", "map.json")]
        self.summary["map"] = scores
        self.steps.record("map", inputs, outputs)
        return False

    # -- the table
    def results_table(self) -> str:
        lines = [f"# scod-bench demo: shipped baselines on {self.cfg.version} `{self.cfg.size}` splits", "",
                 "Movable IoU, immovable and free-space accuracy with 95 % bootstrap CIs (scod-eval-1).", "",
                 "| method | split | n | movable IoU | immovable acc. | free-space acc. | swap consistency |",
                 "|---|---|---|---|---|---|---|"]
        for b in self.cfg.baselines:
            for split in self.cfg.test_splits:
                r = self.reports[(b.model, split)]
                m = r["metrics"]
                lines.append(f"| {b.model} | {split} | {r['dataset']['size']} | {format_metric(m['movable_iou'], False)} | "
                             f"{format_metric(m['immovable_accuracy'], True)} | {format_metric(m['free_space_accuracy'], True)} | "
                             f"{format_metric(m.get('swap_outcome_consistency'), True)} |")
        lines += ["", "*Paper (RAFT, iGibson, different data, not reproduced): 0.97 / 90.4 % / 96.1 % in distribution, "
                  "0.84 / 90.9 % / 98.6 % generalization.*", ""]
        if "map" in self.summary:
            lines += ["Immovable-object map (P(different) per pose vs. an immovable object in the swept reach):", "",
                      "| predictor | poses | in reach | AUROC | accuracy |", "|---|---|---|---|---|"]
            for p, s in self.summary["map"].items():
                auc = "n/a" if s["auroc"] is None else f"{s['auroc']:.3f}"
                acc = "n/a" if s["accuracy"] is None else f"{s['accuracy']:.3f}"
                lines.append(f"| {p} | {s['poses']} | {s['immovable_in_reach']} | {auc} | {acc} |")
            lines.append("")
        return "\n".join(lines)


def run_demo(cfg: DemoConfig = DemoConfig()) -> dict[str, Any]:
    """Run the main job; returns the summary (also written to ``OUT/summary.json``)."""
    return Demo(cfg).run()
