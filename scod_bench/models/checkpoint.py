"""Checkpoints shared by training, prediction and the tools (torch, no simulator).

A portable checkpoint is a dict ``{"format", "model", "model_config", "state_dict", "step"}``
of tensors and primitives, loaded with ``torch.load(..., weights_only=True)``. A checkpoint of a
``FILE.py:Class`` model also holds ``"model_file": {"relative": str, "sha256": str}``: the file's path
relative to the checkpoint's folder and its SHA-256, so a folder that holds both the model file and its
runs can move and still predict. The source itself is never stored, and a checkpoint never decides which
Python file runs: ``load_model`` imports a model file only when the caller names it (``--model FILE.py:Class``)
or opts in (``trust_model_file``, the ``--trust-model-file`` flag); the stored SHA-256 proves nothing by itself,
since a checkpoint supplies both the hash and the file.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path
from typing import Any

from scod_bench.core.errors import ConfigError, ScodError
from scod_bench.core.input_files import file_problem
from scod_bench.data.manifest import sha256_of

from . import build_model, file_model_parts, is_file_model
from .postprocess import MaskCleanup
from .tta import TestTimeViews

CHECKPOINT_FORMAT = "scod-bench-checkpoint-1"


def save_atomic(obj: Any, path: Path) -> None:
    """Write ``obj`` to ``path`` (temp + rename); a file model's checkpoint gets its ``model_file`` record."""
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(obj, dict) and isinstance(obj.get("model"), str) and is_file_model(obj["model"]):
        obj = {**obj, **_model_file_record(obj["model"], path)}
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def model_checkpoint(model_name: str, model, step: int) -> dict[str, Any]:
    """The portable checkpoint: weights and config only."""
    return {"format": CHECKPOINT_FORMAT, "model": model_name, "model_config": dataclasses.asdict(model.cfg),
            "state_dict": model.state_dict(), "step": step}


def _model_file_record(spec: str, checkpoint: Path) -> dict[str, Any]:
    """``{"model": absolute spec, "model_file": {...}}`` for a file model saved at ``checkpoint``."""
    file, cls = file_model_parts(spec)
    if not file.is_file():
        return {}
    file = file.resolve()
    rel = os.path.relpath(file, Path(checkpoint).resolve().parent)
    return {"model": f"{file}:{cls}", "model_file": {"relative": Path(rel).as_posix(), "sha256": sha256_of(file)}}


def _locate_model_file(ckpt: dict[str, Any], checkpoint: Path) -> str:
    """The stored ``FILE.py:Class`` spec, or the same file found relative to the checkpoint after a move."""
    stored = ckpt["model"]
    record = ckpt.get("model_file")
    if not isinstance(record, dict) or not isinstance(record.get("relative"), str):
        return stored
    file, cls = file_model_parts(stored)
    moved = Path(checkpoint).resolve().parent / record["relative"]
    if moved.suffix != ".py":  # a checkpoint names a Python file of its model, nothing else
        return stored
    for candidate in (file, moved):
        if candidate.is_file() and sha256_of(candidate) == record.get("sha256"):
            return f"{candidate.resolve()}:{cls}"
    return f"{moved.resolve()}:{cls}" if moved.is_file() and not file.is_file() else stored


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    import torch

    p = Path(path)
    problem = file_problem(p)
    if problem:
        raise ScodError(f"checkpoint {p} {problem}; give a model.pt")
    try:
        with warnings.catch_warnings():  # torch warns on stderr about a foreign pickle before it refuses it
            warnings.simplefilter("ignore")
            ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle errors, truncated files, non-weights content
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]
        raise ScodError(f"checkpoint {p} is not a plain-weights file ({type(exc).__name__}: {first}); loading it "
                        "would run code or it is damaged: use a checkpoint written by scod-bench train") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ScodError(f"{p} is not a scod-bench checkpoint (format {CHECKPOINT_FORMAT})")
    if isinstance(ckpt.get("model"), str) and is_file_model(ckpt["model"]):
        ckpt["model"] = _locate_model_file(ckpt, p)
    return ckpt


def _changed(ckpt: dict[str, Any], spec: str) -> bool:
    record = ckpt.get("model_file")
    return isinstance(record, dict) and sha256_of(file_model_parts(spec)[0]) != record.get("sha256")


def untrusted_model_file(source: str, spec: str, verb: str = "load it") -> ConfigError:
    """The one-line refusal for a model file named by data (a checkpoint or a config), not by the user."""
    file, cls = file_model_parts(spec)
    return ConfigError(f"{source} asks to run the Python file {file} (class {cls}); files named by a checkpoint or "
                       f"a config are not run: pass --model {file}:{cls} to {verb}, or --trust-model-file")


def load_model(name: str | None, checkpoint: str | Path | None, overrides: dict[str, Any] | None = None,
               trust_model_file: bool = False):
    """A model ready for inference: from a checkpoint (its own name and config) or built fresh. A checkpoint of a
    ``FILE.py:Class`` model is loaded only into the file the caller names (``name``), or into the file it records
    when ``trust_model_file`` is true; otherwise ConfigError, before anything is imported."""
    if checkpoint is None:
        if name is None:
            raise ConfigError("give --model NAME, --checkpoint CKPT or both")
        return build_model(name, overrides), name
    ckpt = load_checkpoint(checkpoint)
    stored = ckpt["model"]
    if not isinstance(stored, str) or not isinstance(ckpt.get("model_config"), dict):
        raise ConfigError(f"checkpoint {checkpoint}: 'model' must be a model name and 'model_config' an object; "
                          "train it again or use another checkpoint")
    if name is None and is_file_model(stored) and not trust_model_file:
        raise untrusted_model_file(f"checkpoint {checkpoint}", stored)
    moved = (name is not None and is_file_model(name) and is_file_model(stored)
             and file_model_parts(name)[1] == file_model_parts(stored)[1])  # the same class, its file elsewhere
    if name is not None and name != stored and not moved:
        raise ConfigError(f"checkpoint {checkpoint} is for model {stored!r}, not --model {name!r}")
    if name is None and is_file_model(stored) and not file_model_parts(stored)[0].is_file():
        where, cls = file_model_parts(stored)
        raise ConfigError(f"checkpoint {checkpoint} holds a {cls} from {where}, which is not there any more; "
                          f"pass --model PATH/TO/FILE.py:{cls} where the file is now")
    if name is None and is_file_model(stored) and _changed(ckpt, stored):
        raise ConfigError(f"{file_model_parts(stored)[0]} has changed since checkpoint {checkpoint} was saved "
                          f"(SHA-256 differs); pass --model {stored} to load these weights into it anyway")
    try:
        model = build_model(name if moved else stored, {**ckpt["model_config"], **(overrides or {})})
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ConfigError(f"checkpoint {checkpoint}: its model_config does not build {stored} ({exc}); use the "
                          "checkpoint with the model and config it was trained with") from None
    _load_weights(model, ckpt.get("state_dict"), checkpoint)
    if ckpt.get("postprocess"):  # fitted by scod-bench calibrate; predict applies it
        model.postprocess = _fitted(MaskCleanup, ckpt["postprocess"], "postprocess", checkpoint)
    if ckpt.get("tta"):  # test-time views chosen by scod-bench calibrate --fit views; predict averages them
        model.tta = _fitted(TestTimeViews, ckpt["tta"], "tta", checkpoint)
    return model, ckpt["model"]


def _load_weights(model, state: Any, checkpoint: str | Path) -> None:
    """``model.load_state_dict(state)``; a ConfigError naming the checkpoint when the weights do not fit."""
    if not isinstance(state, dict):
        raise ConfigError(f"checkpoint {checkpoint}: 'state_dict' is not a mapping of tensors; train it again or use "
                          "another checkpoint")
    try:
        model.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"checkpoint {checkpoint}: its weights do not fit the model it names ({first}); use the "
                          "checkpoint with the model and config it was trained with") from None


def _fitted(cls: type, fields: Any, key: str, checkpoint: str | Path):
    """A ``calibrate`` record (``postprocess`` or ``tta``) rebuilt; ConfigError naming the field otherwise."""
    known = {f.name for f in dataclasses.fields(cls)}
    if not isinstance(fields, dict) or set(fields) - known:
        extra = sorted(set(fields) - known) if isinstance(fields, dict) else type(fields).__name__
        raise ConfigError(f"checkpoint {checkpoint}: {key!r} holds {extra}, not {cls.__name__}'s fields "
                          f"{sorted(known)}; calibrate the checkpoint again")
    try:
        return cls(**fields)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"checkpoint {checkpoint}: {key!r} is not a valid {cls.__name__} ({exc})") from None
