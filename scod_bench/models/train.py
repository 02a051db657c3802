"""Training loop for mask models (``scod-bench train``; needs torch, not the simulator).

Run directory::

    RUN_DIR/run.json                  model name + config, TrainConfig, data paths, software versions
    RUN_DIR/checkpoints/step-NNNNNNN.pt   full training state every ``checkpoint_every`` steps and at each
                                      cycle end (last 2 kept): weights, optimiser, scheduler, step and the
                                      best validation pass so far ("best": step, score, val, weights; the
                                      weights None when that pass is this step), so that run.json,
                                      metrics.jsonl and this one file resume the run; ``--resume`` also
                                      reads it xz-compressed (``step-NNNNNNN.pt.xz``), as a run in progress
                                      is committed when its state holds a copy of the best weights
    RUN_DIR/best.pt                   the weights of the best validation pass so far (``select_on``), with
                                      its "val" metrics and "score"
    RUN_DIR/last.pt                   the last step's weights
    RUN_DIR/model.pt                  the run's result: best.pt's weights when the run validated, else
                                      last.pt's; {"format", "model", "model_config", "state_dict", "step"}
    RUN_DIR/metrics.jsonl             {"step", "loss", "lr", "samples_per_s", "elapsed_s"} and
                                      {"step", "val": {metric: value}, "score"} lines

``run.json`` names its splits by content too (``data_id``, ``val_id``: ``split_identity``), so a run folder
copied into a fresh clone resumes with the same splits read from other folders. It also records the
precision the step ran in (``precision``; a resumed run keeps it, whatever its CPU) and, once the run ends, the
selected step (``selected``: step, the ``select_on`` rule, its score).

Checkpoints are plain dicts of tensors and primitives, loaded with
``torch.load(..., weights_only=True)``. Batches are a pure function of
(seed, step), so a run resumed with ``--resume`` after a kill sees the same
batches as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import lzma
import math
import os
import re
import shutil
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scod_bench.core.errors import ConfigError, ScodError
from scod_bench.core.input_files import file_problem
from scod_bench.core.versions import software_versions
from scod_bench.data.manifest import read_manifest
from scod_bench.data.split_format import MANIFEST
from scod_bench.models import make_config, resolve

from . import file_model_parts, is_file_model
from .checkpoint import CHECKPOINT_FORMAT, load_checkpoint, model_checkpoint, save_atomic, untrusted_model_file
from .device import autocast_for, cpu_has_native_bf16, flush_denormals
from .predict import write_predictions
from .schedules import Restarts

SELECTABLE_METRICS = ("movable_iou", "immovable_accuracy", "free_space_accuracy", "moved_accuracy", "accuracy",
                      "balanced_accuracy")
"""Evaluator metrics (``validate``) a run can select its checkpoint on."""


@dataclass
class TrainConfig:
    """Optimisation settings (defaults: the model's ``recipe()``, then a config file's ``train`` section)."""

    steps: int = 2000
    """Optimiser steps."""
    batch_size: int = 8
    optimizer: str = "adamw"
    """adam | adamw."""
    lr: float = 1e-4
    fresh_lr: float | None = None
    """Peak learning rate of the parameters an ``--init`` did not supply (a refined variant's new part, which
    starts at zero and is all it has to learn), the schedule applied to it as to ``lr``; None: ``lr``. Needs an
    ``--init`` from the model the variant refines."""
    weight_decay: float = 0.0
    """Applied to weights, not to biases and norm parameters."""
    eps: float = 1e-8
    scheduler: str = "none"
    """none | onecycle (linear, 5 % warm-up) | multistep (x0.5 at 50 %, 75 %, 90 % of the steps) | restarts
    (cosine with warm restarts, cycles of ``cycle_steps`` x ``cycle_mult``^k steps: ``schedules.Restarts``)."""
    cycle_steps: int = 0
    """restarts: length of the first cycle in steps (required there; ``steps`` must be a cycle end)."""
    cycle_mult: int = 2
    """restarts: each cycle this many times as long as the one before."""
    plateau_gain: float = 0.0
    """restarts: stop at a cycle end whose ``plateau_on`` metric on val gained less than this over the previous
    cycle end (about one doubling of samples back with ``cycle_mult`` 2); 0 runs to ``steps``."""
    plateau_on: str = "movable_iou"
    """The val metric the plateau rule reads."""
    grad_clip: float | None = None
    """Max gradient norm (None: no clipping)."""
    checkpoint_every: int = 100
    val_every: int = 0
    """Validate every N steps (0: only at the end)."""
    log_every: int = 10
    seed: int = 0
    max_train_tuples: int | None = None
    """Train on the first N tuples of the train split only (None: all)."""
    threads: int | None = None
    """torch.set_num_threads (None: torch's default)."""
    val_batch_size: int = 16
    bf16: bool = True
    """bfloat16 autocast on CUDA (ignored on the CPU)."""
    cpu_bf16: bool = False
    """bfloat16 autocast of the training step on the CPU too (oneDNN uses AMX / AVX-512 BF16 where the CPU
    has them: `python bench/bench_models.py --bf16` measures the gain); validation stays float32."""
    # --- generalizing recipe (all off in the paper-faithful recipes; see scod_bench/models/augment.py) ---
    photometric: float = 0.0
    """Photometric augmentation strength in [0, 1] (brightness, contrast, saturation, hue, gamma, noise)."""
    hflip: bool = False
    """Mirror pairs and masks left-right with probability 1/2."""
    swap_order: bool = False
    """Swap (obs1, obs2) and the mask channels with probability 1/2 (order-swap consistency)."""
    zoom_out: float = 0.0
    """Max zoom-out: content shrunk by up to 1 / (1 + zoom_out), reflect-padded (objects as a wide FOV shows
    them); 0 disables, at most 1.5."""
    zoom_prob: float = 0.5
    """Probability of a zoom-out per pair."""
    dice_weight: float = 0.0
    """Weight of a soft-Dice term on the final logits added to the model's loss (small objects weigh as much
    as large ones); 0 disables."""
    presence_weight: float = 0.0
    """Weight of an image-level presence term on the final logits (``augment.presence_loss``: the
    ``presence_topk`` most confident pixels of each mask against whether its target is non-empty), aimed at
    spurious blobs on identical pairs; 0 disables."""
    presence_topk: int = 4
    """Pixels per mask the presence term reads (4: just above the evaluator's 3.3-px identical floor)."""
    select_on: str = "movable_iou+balanced_accuracy"
    """The validation score that picks ``model.pt``: the sum of these ``+``-joined evaluator metrics
    (higher is better; an undefined metric counts 0)."""

    def augment(self):
        from .augment import Augment

        return Augment(self.photometric, self.hflip, self.swap_order, self.zoom_out, self.zoom_prob)


@dataclass
class TrainRequest:
    model: str
    data: Path
    out: Path
    val: Path | None = None
    model_overrides: dict[str, Any] = field(default_factory=dict)
    train_overrides: dict[str, Any] = field(default_factory=dict)
    device: str = "cpu"
    resume: bool = False
    init: Path | None = None
    """Start from these weights (a checkpoint of the same model and config) instead of the seed's."""


def _read_config_doc(path: Path) -> dict[str, Any]:
    problem = file_problem(path)
    if problem:
        raise ConfigError(f"--config {path} {problem}; give a JSON file")
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError, RecursionError) as exc:
        raise ConfigError(f"--config {path}: cannot read JSON ({type(exc).__name__}: {str(exc)[:80]})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"--config {path}: expected a JSON object with 'model' and 'train' sections")
    extra = set(doc) - {"model", "train", "model_name", "_doc"}
    if extra:
        raise ConfigError(f"--config {path}: unknown sections {sorted(extra)} (expected 'model_name', 'model' "
                          "and 'train')")
    return doc


def read_config_file(path: Path | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """A JSON file ``{"model_name": ..., "model": {...}, "train": {...}}`` -> (model overrides, train overrides)."""
    if path is None:
        return {}, {}
    doc = _read_config_doc(path)
    for key in ("model", "train"):
        if not isinstance(doc.get(key, {}), dict):
            raise ConfigError(f"--config {path}: '{key}' must be an object of field: value, got "
                              f"{json.dumps(doc[key])[:60]}")
    return dict(doc.get("model", {})), dict(doc.get("train", {}))


def config_model(path: Path | None, model: str | None, trust_model_file: bool = False) -> str:
    """The model a run trains: ``--model`` or the config's ``model_name``; they must agree. A ``model_name``
    of the form ``FILE.py:Class`` is read relative to the config file's folder, and is trained only when
    ``--model`` names the same file or ``trust_model_file`` is true (a shared recipe is data, not code)."""
    named = _read_config_doc(path).get("model_name") if path is not None else None
    if named is not None and not isinstance(named, str):
        raise ConfigError(f"--config {path}: model_name must be a string (a registered model or FILE.py:Class), "
                          f"got {named!r}")
    if isinstance(named, str) and is_file_model(named) and not file_model_parts(named)[0].is_absolute():
        named = str(Path(path).parent / named)
    if model is None and named is None:
        raise ConfigError("no model to train: pass --model NAME or a --config that names its 'model_name'")
    if model is not None and named is not None and not same_model(model, str(named)):
        hint = (f"for your model, set the config's model_name to {model!r} (or delete it) and its 'model' section "
                "to your Config's fields" if is_file_model(model) else "drop --model or pick the config of that model")
        raise ConfigError(f"--model {model} but --config {path} is a recipe for {named}; {hint}")
    if model is None and is_file_model(str(named)) and not trust_model_file:
        raise untrusted_model_file(f"--config {path}", str(named), verb="train it")
    return model if model is not None else str(named)


def same_model(a: str, b: str) -> bool:
    """Registered names equal, or two ``FILE.py:Class`` specs naming the same file and class."""
    if is_file_model(a) and is_file_model(b):
        (fa, ca), (fb, cb) = file_model_parts(a), file_model_parts(b)
        return ca == cb and fa.resolve() == fb.resolve()
    return a == b


_LOWER = {"steps": 1, "batch_size": 1, "checkpoint_every": 1, "val_every": 0, "log_every": 1, "seed": 0,
          "max_train_tuples": 1, "threads": 1, "val_batch_size": 1, "presence_topk": 1, "cycle_steps": 0,
          "cycle_mult": 1, "weight_decay": 0.0, "plateau_gain": 0.0, "dice_weight": 0.0, "presence_weight": 0.0,
          "photometric": 0.0, "zoom_out": 0.0, "zoom_prob": 0.0, "lr": 0.0, "fresh_lr": 0.0}
"""Smallest value of each numeric TrainConfig field (inclusive; lr 0 keeps the weights); eps and grad_clip must
be above 0."""
_POSITIVE = ("eps", "grad_clip")
_UPPER = {"photometric": 1.0, "zoom_out": 1.5, "zoom_prob": 1.0, "steps": 10**9, "batch_size": 1 << 16,
          "val_batch_size": 1 << 16, "threads": 1024}


def _check_field(name: str, kind: str, value: Any) -> None:
    """One TrainConfig value against its annotation (``int``, ``float``, ``bool``, ``str``, ``... | None``) and
    its range; ConfigError naming the field otherwise."""
    if value is None and kind.endswith("| None"):
        return
    base = kind.split("|")[0].strip()
    ok = {"int": isinstance(value, int) and not isinstance(value, bool),
          "float": isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value),
          "bool": isinstance(value, bool), "str": isinstance(value, str)}[base]
    if not ok:
        want = {"int": "an integer", "float": "a finite number", "bool": "true or false", "str": "a string"}[base]
        raise ConfigError(f"train config: {name} must be {want}, got {json.dumps(value)[:60]}")
    low, high = _LOWER.get(name), _UPPER.get(name)
    if (name in _POSITIVE and value <= 0) or (low is not None and value < low) or (high is not None and value > high):
        rng = ("> 0" if name in _POSITIVE else f">= {low}") + (f" and <= {high}" if high is not None else "")
        raise ConfigError(f"train config: {name} must be {rng}, got {value}")


def make_train_config(model_cls: type, overrides: dict[str, Any]) -> TrainConfig:
    values = {**getattr(model_cls, "recipe", lambda: {})(), **overrides}
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(values) - known
    if unknown:
        raise ConfigError(f"TrainConfig has no field(s) {sorted(unknown)}; fields: {sorted(known)}")
    for f in dataclasses.fields(TrainConfig):
        _check_field(f.name, str(f.type), values.get(f.name, f.default))
    cfg = TrainConfig(**values)
    if cfg.optimizer not in ("adam", "adamw"):
        raise ConfigError(f"optimizer must be adam or adamw, got {cfg.optimizer!r}")
    if cfg.scheduler not in ("none", "onecycle", "multistep", "restarts"):
        raise ConfigError(f"scheduler must be none, onecycle, multistep or restarts, got {cfg.scheduler!r}")
    if cfg.steps < 1 or cfg.batch_size < 1 or cfg.checkpoint_every < 1:
        raise ConfigError("steps, batch_size and checkpoint_every must be >= 1")
    _check_restarts(cfg)
    unknown_metrics = set(cfg.select_on.split("+")) - set(SELECTABLE_METRICS)
    if unknown_metrics:
        raise ConfigError(f"select_on names unknown metric(s) {sorted(unknown_metrics)}; choose from "
                          f"{list(SELECTABLE_METRICS)} joined by '+'")
    if not (0 <= cfg.photometric <= 1 and 0 <= cfg.zoom_out <= 1.5 and 0 <= cfg.zoom_prob <= 1
            and cfg.dice_weight >= 0 and cfg.presence_weight >= 0 and cfg.presence_topk >= 1):
        raise ConfigError("need 0 <= photometric <= 1, 0 <= zoom_out <= 1.5, 0 <= zoom_prob <= 1, dice_weight >= 0, "
                          "presence_weight >= 0, presence_topk >= 1")
    return cfg


class _Batches:
    """Collates rows of a ``SCODDataset`` into tensors; caches the epoch permutation."""

    def __init__(self, dataset, batch: int, seed: int, limit: int | None):
        self.ds, self.batch, self.seed = dataset, batch, seed
        self.n = min(len(dataset), limit) if limit else len(dataset)
        self._perm: tuple[int, np.ndarray] | None = None

    def _index(self, p: int) -> int:
        epoch, k = divmod(p, self.n)
        if self._perm is None or self._perm[0] != epoch:
            self._perm = (epoch, np.random.default_rng([self.seed, epoch]).permutation(self.n))
        return int(self._perm[1][k])

    def __call__(self, step: int):
        import torch

        items = [self.ds[self._index(p)] for p in range(step * self.batch, (step + 1) * self.batch)]
        return (torch.stack([it["obs1"] for it in items]), torch.stack([it["obs2"] for it in items]),
                torch.stack([it["masks"] for it in items]))


def _param_groups(model, cfg: TrainConfig, fresh: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """Optimiser groups: weights (``weight_decay``) and biases / norm parameters (none), each split into the
    parameters an ``--init`` supplied (``lr``) and the top-level modules in ``fresh`` (``fresh_lr``)."""
    groups: dict[tuple[bool, bool], list[Any]] = {(f, d): [] for f in (False, True) for d in (True, False)}
    for name, p in model.named_parameters():
        if p.requires_grad:
            is_fresh = cfg.fresh_lr is not None and name.split(".")[0] in fresh
            groups[(is_fresh, p.ndim > 1)].append(p)
    # The two groups of supplied parameters are always present, even empty: a run without fresh parameters keeps
    # the two-group layout that the optimiser states of runs recorded before fresh_lr existed have, so they resume.
    return [{"params": ps, "weight_decay": cfg.weight_decay if decay else 0.0,
             "lr": cfg.fresh_lr if is_fresh else cfg.lr}
            for (is_fresh, decay), ps in groups.items() if ps or not is_fresh]


def _check_restarts(cfg: TrainConfig) -> None:
    """The restarts fields: a first cycle, a whole number of cycles, a plateau metric the evaluator reports."""
    if cfg.plateau_on not in SELECTABLE_METRICS:
        raise ConfigError(f"plateau_on must be one of {list(SELECTABLE_METRICS)}, got {cfg.plateau_on!r}")
    if not (isinstance(cfg.plateau_gain, (int, float)) and math.isfinite(cfg.plateau_gain) and cfg.plateau_gain >= 0):
        raise ConfigError(f"plateau_gain must be a finite number >= 0, got {cfg.plateau_gain!r}")
    if cfg.scheduler != "restarts":
        if cfg.plateau_gain:
            raise ConfigError("plateau_gain needs scheduler 'restarts' (the rule compares cycle ends)")
        return
    if not (isinstance(cfg.cycle_steps, int) and cfg.cycle_steps >= 1 and isinstance(cfg.cycle_mult, int)
            and cfg.cycle_mult >= 1):
        raise ConfigError("scheduler 'restarts' needs integer cycle_steps >= 1 and cycle_mult >= 1")
    ends = restart_schedule(cfg).ends(cfg.steps)
    if not ends or ends[-1] != cfg.steps:
        after = restart_schedule(cfg).ends(cfg.steps * cfg.cycle_mult + cfg.cycle_steps)
        near = [e for e in after if e > cfg.steps][:1]
        raise ConfigError(f"steps {cfg.steps} is not the end of a restarts cycle (cycle_steps {cfg.cycle_steps}, "
                          f"cycle_mult {cfg.cycle_mult}); use {' or '.join(str(e) for e in ends[-1:] + near)}")


def restart_schedule(cfg: TrainConfig) -> Restarts:
    """The ``restarts`` schedule of ``cfg`` (``cycle_steps``, ``cycle_mult``)."""
    return Restarts(cfg.cycle_steps, cfg.cycle_mult)


def cycle_ends(cfg: TrainConfig) -> list[int]:
    """Steps at which a restarts cycle ends (validated and checkpointed there); [] for other schedulers."""
    return restart_schedule(cfg).ends(cfg.steps) if cfg.scheduler == "restarts" else []


def make_optimizer(model, cfg: TrainConfig, fresh: tuple[str, ...] = ()):
    """(optimizer, scheduler) of ``cfg``; the top-level modules in ``fresh`` learn at ``cfg.fresh_lr``."""
    import torch

    groups = _param_groups(model, cfg, fresh)
    if cfg.optimizer == "adam":
        opt = torch.optim.Adam(groups, lr=cfg.lr, betas=(0.9, 0.999), eps=cfg.eps)
    else:
        opt = torch.optim.AdamW(groups, lr=cfg.lr, eps=cfg.eps)
    if cfg.scheduler == "onecycle":
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, [g["lr"] for g in groups], total_steps=cfg.steps + 100,
                                                    pct_start=0.05, cycle_momentum=False, anneal_strategy="linear")
    elif cfg.scheduler == "multistep":
        marks = sorted({max(1, int(cfg.steps * f)) for f in (0.5, 0.75, 0.9)})
        sched = torch.optim.lr_scheduler.MultiStepLR(opt, marks, gamma=0.5)
    elif cfg.scheduler == "restarts":
        sched = torch.optim.lr_scheduler.LambdaLR(opt, restart_schedule(cfg).factor)
    else:
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    return opt, sched


def validate(model, val_dir: Path, device: str, batch: int) -> dict[str, Any]:
    """Evaluator metrics of ``model`` on a split (values only), with the movable IoU of each moved-object size
    bin as ``movable_iou_<bin>`` (``movable_iou_0-1%``, ...; None for an empty bin)."""
    from scod_bench.evaluation.evaluate import EvalConfig, evaluate

    with tempfile.TemporaryDirectory() as tmp:
        preds = Path(tmp) / "val.jsonl"
        write_predictions(model, val_dir, preds, device=device, batch_size=batch, progress=False)
        report = evaluate(preds, val_dir, EvalConfig(verify_files=False))
    values = {k: m["value"] for k, m in report["metrics"].items()}
    for name, in_bin in report["breakdown"]["moved_size"].items():
        values[f"movable_iou_{name}"] = in_bin["movable_iou"]["value"]
    return values


def selection_score(val: dict[str, Any], select_on: str) -> float:
    """The ``select_on`` score of one validation pass: the sum of the named metrics (None counts 0)."""
    return float(sum(val.get(name) or 0.0 for name in select_on.split("+")))


def step_precision(device: str, tcfg: TrainConfig) -> str:
    """What the training step runs in: "bfloat16-autocast" or "float32" (``cpu_bf16`` asks for bfloat16 on
    the CPU, granted only where the CPU has native bfloat16: ``device.cpu_has_native_bf16``)."""
    if str(device).startswith("cuda"):
        return "bfloat16-autocast" if tcfg.bf16 else "float32"
    return "bfloat16-autocast" if tcfg.cpu_bf16 and cpu_has_native_bf16() else "float32"


PRECISIONS = ("float32", "bfloat16-autocast")


def resumed_precision(recorded: str | None, here: str) -> str:
    """What a resumed run's step runs in: the precision its run.json recorded, not the one this machine would
    pick for a new run (``here``), so that a run's numerics do not change with the CPU it resumes on: a float32
    run resumed on a CPU with native bfloat16 stays float32; a bfloat16 run resumed without it stays bfloat16
    (slower: reference kernels). A record without a known precision (older runs) takes ``here``."""
    return recorded if recorded in PRECISIONS else here


def _load_init(req: TrainRequest, model) -> dict[str, Any]:
    """Copy the weights of ``req.init`` into ``model``: the same model and config, or a variant of the same
    class whose every checkpoint tensor has a same-named, same-shaped place in ``model`` (its shared weights;
    the parts the checkpoint lacks keep the seed's initialisation). Returns what run.json records of it."""
    ckpt = load_checkpoint(req.init)
    same = same_model(ckpt["model"], req.model) and ckpt["model_config"] == dataclasses.asdict(model.cfg)
    state = ckpt.get("state_dict")
    own = model.state_dict()
    fits = isinstance(state, dict) and all(k in own and getattr(v, "shape", None) == own[k].shape
                                           for k, v in state.items())
    shared = not same and fits and not is_file_model(req.model) and resolve(ckpt["model"])[0] is type(model)
    if not (same or shared):
        raise ConfigError(f"--init {req.init} holds {ckpt['model']} with config {ckpt['model_config']}; this run "
                          f"builds {req.model} with {dataclasses.asdict(model.cfg)} (use the same --model and "
                          "model config, or a variant of the same model whose weights include all of the "
                          "checkpoint's)")
    model.load_state_dict(state, strict=not shared)
    if not shared:
        return {}
    fresh = sorted({k.split(".")[0] for k in own if k not in state})
    return {"shared_from": ckpt["model"], "fresh": fresh}


def split_identity(split_dir: Path) -> dict[str, Any]:
    """What a split directory holds, wherever it lies: {"version", "split", "rows", "files_sha256"} (the last a
    SHA-256 over the manifest's sorted (path, sha256) list): two copies of one split have the same identity."""
    manifest = read_manifest(Path(split_dir))
    files = sorted([str(f.get("path")), str(f.get("sha256"))] for f in manifest["files"])
    return {"version": manifest.get("version"), "split": manifest.get("split"),
            "rows": sum(int(f.get("num_rows") or 0) for f in manifest["files"]),
            "files_sha256": hashlib.sha256(json.dumps(files).encode()).hexdigest()}


def _run_record(req: TrainRequest, model, tcfg: TrainConfig) -> dict[str, Any]:
    rec = {"model": req.model, "model_config": dataclasses.asdict(model.cfg), "train": dataclasses.asdict(tcfg),
           "data": str(req.data), "val": None if req.val is None else str(req.val),
           "data_id": split_identity(req.data), "val_id": None if req.val is None else split_identity(req.val),
           "parameters": sum(p.numel() for p in model.parameters())}
    if req.init is not None:
        rec["init"] = {"path": str(req.init), "sha256": hashlib.sha256(Path(req.init).read_bytes()).hexdigest()}
    return rec, software_versions()


def _resume_key(rec: dict[str, Any]) -> dict[str, Any]:
    """The part of a run record that a resumed run must share: everything but where the splits and the --init
    file lie (a run moved to a fresh clone reads the same splits from other folders; ``data_id`` and ``val_id``
    identify them by content, the --init file by its sha256)."""
    key = {k: v for k, v in rec.items() if k not in ("data", "val")}
    if isinstance(key.get("init"), dict):
        key["init"] = {"sha256": key["init"].get("sha256")}
    return key


def _recorded_run(out: Path) -> dict[str, Any]:
    """``out/run.json``, a train field added since the run started read as its default (the old behaviour)."""
    try:
        old = json.loads((out / "run.json").read_text())
    except (OSError, ValueError) as exc:
        raise ScodError(f"{out / 'run.json'} is unreadable ({exc}); choose another --out") from None
    if not isinstance(old, dict) or not isinstance(old.get("train"), dict):
        raise ScodError(f"{out / 'run.json'} is not a run record; choose another --out")
    added = {f.name: f.default for f in dataclasses.fields(TrainConfig) if f.default is not dataclasses.MISSING}
    return dict(old, train={**added, **old["train"]})


def _check_resumable(out: Path, record: dict[str, Any]) -> None:
    """Refuse ``--resume`` of a run whose run.json names another model, config or data (the fields named)."""
    old = _recorded_run(out)
    if "data_id" not in old:
        raise ScodError(f"{out / 'run.json'} was recorded before runs identified their splits by content "
                        "(data_id), so --resume cannot check them; choose another --out")
    now = _resume_key(json.loads(json.dumps(record)))  # tuples are JSON lists on disk
    then = _resume_key(old)
    fields = sorted(k for k in now if then.get(k) != now[k])
    if fields:
        raise ScodError(f"{out} was started with another {', '.join(fields)}; --resume needs the same model, "
                        "config and data (or choose another --out)")


_STATE_NAME = re.compile(r"step-([0-9]+)\.pt(\.xz)?")  # as the trainer writes it, or committed xz-compressed


def state_step(path: Path) -> int | None:
    """The step a training state file is named for (``step-NNNNNNN.pt`` or ``.pt.xz``), None for any other name."""
    match = _STATE_NAME.fullmatch(Path(path).name)
    return int(match[1]) if match else None


def _checkpoints(out: Path) -> list[Path]:
    """The run's training states, oldest first; of a step held both plain and compressed, the plain file."""
    states: dict[int, Path] = {}
    for path in (out / "checkpoints").glob("step-*"):
        step = state_step(path)
        if step is not None and path.is_file() and (step not in states or not path.name.endswith(".xz")):
            states[step] = path
    return [states[k] for k in sorted(states)]


def last_checkpoint_step(out: Path) -> int | None:
    """The step of the run's last full checkpoint (what ``--resume`` continues from), None if none yet."""
    last = _checkpoints(Path(out))[-1:]
    return state_step(last[0]) if last else None


def _log(out: Path, rec: dict[str, Any]) -> None:
    with open(out / "metrics.jsonl", "a") as f:
        f.write(json.dumps(rec) + "\n")


def _check_out(out: Path, req: TrainRequest) -> None:
    """A run folder is never a file, a split directory or a folder inside one, nor one of the splits it reads."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file; give a run directory")
    for folder in (out, *out.parents):
        if (folder / MANIFEST).is_file():
            raise ConfigError(f"--out {out} is inside the split directory {folder}; give a run directory elsewhere")
    for split in (req.data, req.val):
        if split is not None and out.resolve() == Path(split).resolve():
            raise ConfigError(f"--out {out} is the split {split}; give a run directory elsewhere")


def _read_state(path: Path, device: str) -> dict[str, Any]:
    """A training state file (``checkpoints/step-N.pt``, or ``.pt.xz``); ScodError naming it when it cannot be one."""
    import torch

    try:
        source = io.BytesIO(lzma.decompress(path.read_bytes())) if path.name.endswith(".xz") else path
        with warnings.catch_warnings():  # torch warns on stderr about a foreign pickle before it refuses it
            warnings.simplefilter("ignore")
            state = torch.load(source, map_location=device, weights_only=True)
    except Exception as exc:  # truncated, empty, foreign or pickled-code files
        raise ScodError(f"{path} cannot be loaded as a training state ({type(exc).__name__}); delete it to resume "
                        "from the one before, or choose another --out") from None
    if not isinstance(state, dict) or not isinstance(state.get("step"), int):
        raise ScodError(f"{path} is not a training state (no integer 'step'); delete it to resume from the one "
                        "before, or choose another --out")
    return state


def _log_lines(out: Path) -> list[tuple[str, dict[str, Any]]]:
    """(line, record) of each line of RUN_DIR/metrics.jsonl; ScodError naming the line if one is not a record."""
    path = out / "metrics.jsonl"
    if not path.exists():
        return []
    lines = []
    for i, ln in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        if not ln.strip():
            continue
        try:
            rec = json.loads(ln)
        except (ValueError, RecursionError):
            rec = None
        if not (isinstance(rec, dict) and isinstance(rec.get("step"), int) and not isinstance(rec["step"], bool)):
            raise ScodError(f"{path} line {i} is not a metrics record with an integer step; fix or remove the line, "
                            "or choose another --out")
        lines.append((ln, rec))
    return lines


def _trim_log(out: Path, step: int) -> None:
    """Drop log lines past the checkpoint being resumed from (they will be written again)."""
    path = out / "metrics.jsonl"
    if not path.exists():
        return
    keep = [ln for ln, rec in _log_lines(out) if rec["step"] <= step]
    tmp = path.with_name(".metrics.jsonl.tmp")
    tmp.write_text("".join(ln + "\n" for ln in keep))
    os.replace(tmp, path)


def train(req: TrainRequest, progress: bool = True) -> dict[str, Any]:
    """Train (or fit) ``req.model``; returns {"step", "loss", "val", "model_path"}."""
    import torch

    cls, preset = resolve(req.model)
    tcfg = make_train_config(cls, req.train_overrides)
    torch.manual_seed(tcfg.seed)  # the initial weights depend on the seed only
    model = cls(make_config(cls, preset, req.model_overrides)).to(req.device)
    init_note = _load_init(req, model) if req.init is not None else {}
    if tcfg.threads:
        torch.set_num_threads(tcfg.threads)
    with flush_denormals(req.device == "cpu"):
        return _train(req, cls, preset, tcfg, model, progress, init_note)


def _train(req: TrainRequest, cls, preset, tcfg: TrainConfig, model, progress: bool,
           init_note: dict[str, Any]) -> dict[str, Any]:
    import torch
    from tqdm import tqdm

    from scod_bench.data.torch_dataset import SCODDataset

    out = Path(req.out)
    _check_out(out, req)
    record, software = _run_record(req, model, tcfg)
    if init_note:
        record["init"].update(init_note)
    existing = _checkpoints(out)
    started = bool(existing) or (out / "model.pt").exists()
    if (out / "run.json").exists() and not req.resume and started:
        raise ScodError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
    here = step_precision(req.device, tcfg)
    precision = here
    if req.resume and (out / "run.json").exists():
        _check_resumable(out, record)
        precision = resumed_precision(_recorded_run(out).get("precision"), here)
    if not model.trainable and req.val is None:
        raise ConfigError(f"{req.model} has no trainable parameters; it is fitted on --val, which is missing")
    fresh = tuple(init_note.get("fresh", ()))
    if tcfg.fresh_lr is not None and not fresh:
        raise ConfigError("train config: fresh_lr needs --init with a checkpoint of the model this variant refines "
                          "(its new parts learn at fresh_lr); drop fresh_lr or pass such an --init")
    opt, sched = make_optimizer(model, tcfg, fresh) if model.trainable else (None, None)
    start, state = 0, {}
    # a fine-tune's step-0 weights: its best pass while that is step 0, restored from --init, not stored again
    initial = ({k: v.detach().clone() for k, v in model.state_dict().items()}
               if req.init is not None and model.trainable else None)
    if req.resume and existing and model.trainable:
        state = _read_state(existing[-1], req.device)
        try:
            model.load_state_dict(state["state_dict"])
            opt.load_state_dict(state["optimizer"])
            sched.load_state_dict(state["scheduler"])
            start = int(state["step"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise ScodError(f"{existing[-1]} is not a training state of this run ({type(exc).__name__}); delete it "
                            "to resume from the one before, or choose another --out") from None
    history = _val_history(out, start)  # checks metrics.jsonl before anything is written
    batches = None
    if model.trainable:
        batches = _Batches(SCODDataset(req.data), tcfg.batch_size, tcfg.seed, tcfg.max_train_tuples)
        if tcfg.batch_size > batches.n:
            raise ConfigError(f"batch_size {tcfg.batch_size:,} is larger than the {batches.n:,} training tuples of "
                              f"{req.data}; use a smaller batch")
    # every input checked: only now is the run folder written
    out.mkdir(parents=True, exist_ok=True)
    _write_run_json(out, dict(record, software=software, precision=precision))
    if not model.trainable:
        return _fit_untrainable(req, model, out)
    _trim_log(out, start if start else -1)  # lines past the state resumed from (all when there is no state yet)
    best = _Best.resume(out, start, state, req.model, model, initial)
    ends = cycle_ends(tcfg)
    plateau = _Plateau(tcfg, ends, history)
    augment = tcfg.augment()
    model.train()
    bar = tqdm(total=tcfg.steps, initial=start, unit="step", desc=f"train {req.model}", disable=not progress,
               file=sys.stderr)
    if progress and start:
        kept = f"; best validation so far: step {best.step:,} ({best.score:.4f})" if best.step is not None else ""
        bar.write(f"resumed {out} at step {start:,} of {tcfg.steps:,} from {existing[-1].name}{kept}",
                  file=sys.stderr)
    if progress and precision != here:
        bar.write(f"the step runs in {precision}, as the run was recorded (a new run here would run in {here})",
                  file=sys.stderr)
    elif progress and tcfg.cpu_bf16 and precision == "float32" and req.device == "cpu":
        bar.write("cpu_bf16: this CPU has no native bfloat16 (AVX-512 BF16 or AMX); the step runs in float32",
                  file=sys.stderr)
    val: dict[str, Any] | None = None
    if req.init is not None and req.val is not None and start == 0 and plateau.stopped is None:
        val = _validation_pass(model, req, tcfg, best, 0, bar)  # where a fine-tune starts from
    t0, seen, loss_sum, loss_n, last_loss = time.time(), 0, 0.0, 0, math.nan

    end = tcfg.steps
    for step in range(start if plateau.stopped is None else tcfg.steps, tcfg.steps):
        batch = augment(*batches(step), seed=tcfg.seed, step=step)
        obs1, obs2, masks = (x.to(req.device) for x in batch)
        last_loss = _step(model, opt, sched, tcfg, req.device, precision, obs1, obs2, masks)
        if not math.isfinite(last_loss):
            raise ScodError(f"the training loss is {last_loss} at step {step + 1:,}; the run stopped (its last "
                            f"checkpoint is kept in {out / 'checkpoints'}): lower lr or set grad_clip, and start "
                            "again in another --out")
        seen += tcfg.batch_size
        loss_sum, loss_n = loss_sum + last_loss, loss_n + 1
        bar.update(1)
        bar.set_postfix(loss=f"{last_loss:.4f}")
        done = step + 1
        if done % tcfg.log_every == 0 or done == tcfg.steps:
            _log(out, {"step": done, "loss": loss_sum / loss_n, "lr": sched.get_last_lr()[0],
                       "samples_per_s": seen / (time.time() - t0), "elapsed_s": time.time() - t0})
            loss_sum, loss_n = 0.0, 0
        if req.val is not None and ((tcfg.val_every and done % tcfg.val_every == 0) or done == tcfg.steps
                                    or done in ends):
            val = _validation_pass(model, req, tcfg, best, done, bar)
            plateau.offer(done, val)
        if done % tcfg.checkpoint_every == 0 or done == tcfg.steps or done in ends:
            # after the validation of this step, so the state holds the best pass up to and including it
            save_atomic({"format": CHECKPOINT_FORMAT, "model": req.model, "step": done,
                         "model_config": dataclasses.asdict(model.cfg), "state_dict": model.state_dict(),
                         "optimizer": opt.state_dict(), "scheduler": sched.state_dict(), **best.record(done)},
                        out / "checkpoints" / f"step-{done:07d}.pt")
            for old in _checkpoints(out)[:-2]:
                old.unlink()
        if plateau.stopped is not None:
            end = done
            bar.write(f"plateau at step {done:,}: {plateau.stopped['reason']}; the run ends here", file=sys.stderr)
            break
    bar.close()
    if plateau.stopped is not None:
        end = plateau.stopped["step"]
    if start < end or not (out / "last.pt").exists():
        save_atomic(model_checkpoint(req.model, model, end), out / "last.pt")
    selected = best.step if best.step is not None else end
    shutil.copyfile(out / ("best.pt" if best.step is not None else "last.pt"), out / ".model.pt.tmp")
    os.replace(out / ".model.pt.tmp", out / "model.pt")
    ended = {"stopped": plateau.stopped} if plateau.stopped is not None else {}
    _write_run_json(out, dict(json.loads((out / "run.json").read_text()), **ended,
                              selected={"step": selected, "select_on": tcfg.select_on, "score": best.score}))
    return {"step": end, "loss": last_loss, "val": val, "selected_step": selected,
            "model_path": str(out / "model.pt")}


def _val_history(out: Path, up_to: int) -> dict[int, dict[str, Any]]:
    """{step: val metrics} of the run's validation passes up to ``up_to`` (from metrics.jsonl)."""
    return {rec["step"]: rec["val"] for _, rec in _log_lines(out) if isinstance(rec.get("val"), dict)
            and rec["step"] <= up_to}


class _Plateau:
    """The plateau rule of a ``restarts`` run: stop at a cycle end whose ``plateau_on`` val metric gained less
    than ``plateau_gain`` over the previous cycle end's (an undefined metric counts 0)."""

    def __init__(self, tcfg: TrainConfig, ends: list[int], history: dict[int, dict[str, Any]]):
        self.gain, self.metric, self.ends = tcfg.plateau_gain, tcfg.plateau_on, set(ends)
        self.at: list[tuple[int, float]] = []
        self.stopped: dict[str, Any] | None = None
        for step in sorted(history):
            self.offer(step, history[step])

    def offer(self, step: int, val: dict[str, Any]) -> None:
        """Record the pass at ``step`` if it is a cycle end; sets ``stopped`` when the rule fires."""
        if step not in self.ends or not self.gain or self.stopped is not None:
            return
        self.at.append((step, float(val.get(self.metric) or 0.0)))
        if len(self.at) >= 2 and self.at[-1][1] - self.at[-2][1] < self.gain:
            (a, va), (b, vb) = self.at[-2:]
            self.stopped = {"step": step, "reason": f"val {self.metric} {va:.4f} at step {a:,} -> {vb:.4f} at step "
                                                    f"{b:,} ({vb - va:+.4f}, under the plateau_gain {self.gain})"}


def _validation_pass(model, req: TrainRequest, tcfg: TrainConfig, best: "_Best", step: int, bar) -> dict[str, Any]:
    """Validate ``model`` on ``req.val`` after ``step`` steps: offer it as the best pass, log it to metrics.jsonl
    and print its line above the progress bar; returns its metrics."""
    import torch

    model.eval()
    with torch.no_grad():
        val = validate(model, req.val, req.device, tcfg.val_batch_size)
    model.train()
    score = selection_score(val, tcfg.select_on)
    improved = best.offer(step, score, val, req.model, model)
    _log(Path(req.out), {"step": step, "val": val, "score": score})
    bar.write(_val_line(step, val, score, tcfg.select_on, best, improved), file=sys.stderr)
    return val


def _step(model, opt, sched, tcfg: TrainConfig, device: str, precision: str, obs1, obs2, masks) -> float:
    """One optimiser step on a batch; returns its loss."""
    import torch

    from .augment import presence_loss, soft_dice_loss
    from .base import final_logits

    with autocast_for(device, precision != "float32", precision != "float32"):
        outputs = model(obs1, obs2)
        loss = model.loss(outputs, masks)
        if tcfg.dice_weight:
            loss = loss + tcfg.dice_weight * soft_dice_loss(final_logits(outputs).float(), masks)
        if tcfg.presence_weight:
            loss = loss + tcfg.presence_weight * presence_loss(final_logits(outputs).float(), masks,
                                                               tcfg.presence_topk)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    if tcfg.grad_clip:
        torch.nn.utils.clip_grad_norm_(model.parameters(), tcfg.grad_clip)
    opt.step()
    sched.step()
    return float(loss.detach())


class _Best:
    """The best validation pass so far, kept as RUN_DIR/best.pt (weights, step, val metrics, score)."""

    def __init__(self, out: Path, step: int | None = None, score: float | None = None,
                 val: dict[str, Any] | None = None, weights: dict[str, Any] | None = None,
                 initial: dict[str, Any] | None = None):
        self.path, self.step, self.score, self.val, self.weights = out / "best.pt", step, score, val, weights
        self.initial = initial  # a fine-tune's step-0 weights (what --init loads), None otherwise

    @classmethod
    def resume(cls, out: Path, step: int, state: dict[str, Any], name: str, model,
               initial: dict[str, Any] | None = None) -> "_Best":
        """The best pass of a resumed run up to ``step`` (a later one is made again, identically): the one the
        training state holds (then best.pt is written from it: a run folder needs no best.pt to resume), else
        best.pt if it is not past ``step``. ``initial``: a fine-tune's step-0 weights."""
        kept = state.get("best")
        if isinstance(kept, dict):
            weights = kept["state_dict"]
            if weights is None and kept.get("weights_of") == "init":  # step 0 of a fine-tune: --init's weights
                if initial is None or int(kept["step"]) != 0:
                    raise ScodError(f"the training state of step {state['step']:,} in {out / 'checkpoints'} keeps "
                                    "its best pass as the --init weights; resume with the run's --init")
                weights = initial
            elif weights is None:  # the best pass is the state's own step: its weights are the state's
                if int(kept["step"]) != int(state["step"]):
                    raise ScodError(f"the training state of step {state['step']:,} in {out / 'checkpoints'} "
                                    f"names best pass {kept['step']:,} without its weights; delete it to resume "
                                    "from the one before, or choose another --out")
                weights = state["state_dict"]
            best = cls(out, int(kept["step"]), float(kept["score"]), kept["val"], weights, initial)
            save_atomic({"format": CHECKPOINT_FORMAT, "model": name, "model_config": dataclasses.asdict(model.cfg),
                         "state_dict": best.weights, "step": best.step, "val": best.val, "score": best.score},
                        best.path)
            return best
        path = out / "best.pt"
        if not path.exists():
            return cls(out, initial=initial)
        ckpt = load_checkpoint(path)
        if ckpt["step"] > step:
            path.unlink()
            return cls(out, initial=initial)
        return cls(out, ckpt["step"], ckpt["score"], ckpt.get("val"), ckpt["state_dict"], initial)

    def offer(self, step: int, score: float, val: dict[str, Any], name: str, model) -> bool:
        """Keep ``model`` if ``score`` beats the best so far (ties keep the earlier step)."""
        if self.score is not None and score <= self.score:
            return False
        save_atomic(dict(model_checkpoint(name, model, step), val=val, score=score), self.path)
        self.step, self.score, self.val = step, score, val
        self.weights = {k: v.detach().clone() for k, v in model.state_dict().items()}
        return True

    def record(self, step: int) -> dict[str, Any]:
        """``{"best": {step, score, val, state_dict}}`` for the training state of ``step`` ({} before the first
        pass); ``state_dict`` is None when the best pass is ``step`` itself, whose weights the state holds anyway
        (a state file of a run at its best pass holds the weights once), or step 0 of a fine-tune
        (``weights_of: "init"``: the resumed run reloads them from its --init)."""
        if self.step is None:
            return {}
        rec = {"step": self.step, "score": self.score, "val": self.val, "state_dict": self.weights}
        if self.step == step:
            rec["state_dict"] = None
        elif self.step == 0 and self.initial is not None:
            rec.update(state_dict=None, weights_of="init")
        return {"best": rec}


def _val_line(step: int, val: dict[str, Any], score: float, select_on: str, best: _Best, improved: bool) -> str:
    def pct(k: str) -> str:
        return "-" if val.get(k) is None else f"{100 * val[k]:.1f} %"

    iou = "-" if val.get("movable_iou") is None else f"{val['movable_iou']:.3f}"
    mark = "new best" if improved else f"best {best.score:.4f} at step {best.step:,}"
    return (f"val @ step {step:,}: movable IoU {iou}, immovable {pct('immovable_accuracy')}, free space "
            f"{pct('free_space_accuracy')}, balanced {pct('balanced_accuracy')}; {select_on} = {score:.4f} ({mark})")


def _write_run_json(out: Path, doc: dict[str, Any]) -> None:
    tmp = out / ".run.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    os.replace(tmp, out / "run.json")


def _fit_untrainable(req: TrainRequest, model, out: Path) -> dict[str, Any]:
    """Models without parameters (naive subtraction) are fitted on ``val`` through ``model.fit``."""
    if req.val is None:
        raise ConfigError(f"{req.model} has no trainable parameters; it is fitted on --val, which is missing")
    if not hasattr(model, "fit"):
        raise ConfigError(f"{req.model} has no trainable parameters and no fit() method")
    val = model.fit(lambda m: validate(m, req.val, req.device, 32))
    _log(out, {"step": 0, "val": val, "config": dataclasses.asdict(model.cfg)})
    save_atomic(model_checkpoint(req.model, model, 0), out / "model.pt")
    return {"step": 0, "loss": None, "val": val, "model_path": str(out / "model.pt")}
