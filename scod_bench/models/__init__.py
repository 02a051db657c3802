"""Mask-model API: a registry of models that map (obs1, obs2) to two mask logits.

A model is a ``torch.nn.Module`` with

* ``forward(obs1, obs2)``: obs B x 3 x H x W float32 RGB in [0, 1] (as ``SCODDataset``
  yields them; each model applies its own normalisation inside) -> mask logits
  B x 2 x H x W (channel 0 for obs1, 1 for obs2), or a list of predictions whose
  **last** element is those full-resolution logits (deep supervision);
* ``loss(outputs, masks)``: the training loss for ``forward``'s output and the
  B x 2 x H x W {0, 1} float target (default: BCE with logits on the final output);
* a ``Config`` dataclass (constructor argument ``cfg``) and a ``recipe()``
  classmethod giving the default ``TrainConfig`` of its original paper.

Register with ``@register_model("name", preset=dict(...))``; load by name
(``build_model("raft-small")``) or from a user file (``build_model("my.py:MyNet")``).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import sys
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable

from scod_bench.core.errors import ConfigError

_REGISTRY: dict[str, tuple[type, dict[str, Any]]] = {}
_BUILTIN_MODULES = ("naive", "aligned_subtraction", "diff_unet", "flownet_s", "raft")


def register_model(name: str, preset: dict[str, Any] | None = None) -> Callable[[type], type]:
    """Class decorator: make ``cls`` loadable as ``name`` with config fields ``preset`` changed."""
    def deco(cls: type) -> type:
        if name in _REGISTRY and _REGISTRY[name][0] is not cls:
            raise ConfigError(f"model name {name!r} is already registered by {_REGISTRY[name][0].__name__}")
        _REGISTRY[name] = (cls, dict(preset or {}))
        return cls
    return deco


def _load_builtins() -> None:
    for m in _BUILTIN_MODULES:
        importlib.import_module(f"{__name__}.{m}")


def list_models() -> list[str]:
    _load_builtins()
    return sorted(_REGISTRY)


def is_file_model(name: str) -> bool:
    """Whether ``name`` is a ``path/to/file.py:ClassName`` model rather than a registered name."""
    return ".py:" in name


def file_model_parts(spec: str) -> tuple[Path, str]:
    """(file, class name) of a ``path/to/file.py:ClassName`` model."""
    path, _, cls_name = spec.rpartition(":")
    return Path(path), cls_name


def _class_from_file(spec: str) -> type:
    p, cls_name = file_model_parts(spec)
    if not p.is_file():
        raise ConfigError(f"--model {spec}: file {p} does not exist (expected path/to/file.py:ClassName)")
    mod_name = f"scod_user_model_{abs(hash(str(p.resolve())))}"
    module = sys.modules.get(mod_name)
    if module is None:
        loader_spec = importlib.util.spec_from_file_location(mod_name, p)
        module = importlib.util.module_from_spec(loader_spec)
        sys.modules[mod_name] = module
        loader_spec.loader.exec_module(module)
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise ConfigError(f"--model {spec}: {p} defines no {cls_name}")
    return cls


def resolve(name: str) -> tuple[type, dict[str, Any]]:
    """Model class and preset for a registered name or ``path/to/file.py:ClassName``."""
    if name.endswith(".py") or is_file_model(name):
        if ":" not in name:
            raise ConfigError(f"--model {name}: give the class too, as path/to/file.py:ClassName")
        return _class_from_file(name), {}
    _load_builtins()
    if name not in _REGISTRY:
        raise ConfigError(f"unknown model {name!r}; registered: {', '.join(sorted(_REGISTRY))}, "
                          "or path/to/file.py:ClassName")
    return _REGISTRY[name]


def make_config(cls: type, preset: dict[str, Any], overrides: dict[str, Any] | None = None):
    """``cls.Config`` with the preset, then ``overrides``, applied; unknown keys are an error."""
    cfg_cls = getattr(cls, "Config", None)
    if cfg_cls is None or not dataclasses.is_dataclass(cfg_cls):
        raise ConfigError(f"{cls.__name__} needs a Config dataclass attribute")
    values = {**preset, **(overrides or {})}
    known = {f.name for f in fields(cfg_cls)}
    unknown = set(values) - known
    if unknown:
        raise ConfigError(f"{cls.__name__}.Config has no field(s) {sorted(unknown)}; fields: {sorted(known)}")
    return cfg_cls(**values)


def build_model(name: str, overrides: dict[str, Any] | None = None):
    """Instantiate a model by registered name or file path, with config ``overrides``."""
    cls, preset = resolve(name)
    return cls(make_config(cls, preset, overrides))


def config_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


@dataclass(frozen=True)
class ModelInfo:
    name: str
    parameters: int
    config: dict[str, Any]


def describe(name: str, model) -> ModelInfo:
    return ModelInfo(name, sum(p.numel() for p in model.parameters()), config_dict(model.cfg))
