"""Checkpoints shared by training, prediction and the tools (torch, no simulator).

A portable checkpoint is a dict ``{"format", "model", "model_config", "state_dict", "step"}``
of tensors and primitives, loaded with ``torch.load(..., weights_only=True)``. A checkpoint of a
``FILE.py:Class`` model also holds ``"model_file": {"relative": str, "sha256": str}``: the file's path
relative to the checkpoint's folder and its SHA-256, so a folder that holds both the model file and its
runs can move and still predict. The source itself is never stored (loading a checkpoint runs no code).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from scod_bench.core.errors import ConfigError, ScodError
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
    if not p.is_file():
        raise ScodError(f"checkpoint {p} does not exist")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle errors, truncated files, non-weights content
        raise ScodError(f"checkpoint {p} cannot be loaded with weights_only=True ({exc})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ScodError(f"{p} is not a scod-bench checkpoint (format {CHECKPOINT_FORMAT})")
    if isinstance(ckpt.get("model"), str) and is_file_model(ckpt["model"]):
        ckpt["model"] = _locate_model_file(ckpt, p)
    return ckpt


def _changed(ckpt: dict[str, Any], spec: str) -> bool:
    record = ckpt.get("model_file")
    return isinstance(record, dict) and sha256_of(file_model_parts(spec)[0]) != record.get("sha256")


def load_model(name: str | None, checkpoint: str | Path | None, overrides: dict[str, Any] | None = None):
    """A model ready for inference: from a checkpoint (its own name and config) or built fresh."""
    if checkpoint is None:
        if name is None:
            raise ConfigError("give --model NAME, --checkpoint CKPT or both")
        return build_model(name, overrides), name
    ckpt = load_checkpoint(checkpoint)
    stored = ckpt["model"]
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
    model = build_model(name if moved else stored, {**ckpt["model_config"], **(overrides or {})})
    model.load_state_dict(ckpt["state_dict"])
    if ckpt.get("postprocess"):  # fitted by scod-bench calibrate; predict applies it
        model.postprocess = MaskCleanup(**ckpt["postprocess"])
    if ckpt.get("tta"):  # test-time views chosen by scod-bench calibrate --fit views; predict averages them
        model.tta = TestTimeViews(**ckpt["tta"])
    return model, ckpt["model"]
