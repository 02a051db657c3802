"""``scod-bench new-model``: a runnable starting point for a new mask architecture (no simulator).

``write_template("my-net", DIR)`` writes

    DIR/my_net.py     a MaskModel subclass with a Config dataclass and a recipe (edit the network here)
    DIR/my_net.json   a CPU training config ({"model": {...}, "train": {...}})
    DIR/README.md     the commands that train, predict, submit and compare it

The model is loaded by path (``--model DIR/my_net.py:MyNet``), so nothing needs registering.
"""

from __future__ import annotations

import builtins
import json
import keyword
import re
import shlex
import sys
from pathlib import Path

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ConfigError
from scod_bench.core.split_roles import TEST_SPLITS

_MODEL = '''"""{title}: a mask model for scod-bench (written by `scod-bench new-model {name}`).

forward(obs1, obs2): B x 3 x H x W float32 RGB in [0, 1] -> B x 2 x H x W mask logits
(channel 0: where obs1 differs, channel 1: where obs2 differs). Replace the network below.
"""

from dataclasses import dataclass

import torch
from torch import nn

from scod_bench.models.base import MaskModel


class {cls}(MaskModel):
    @dataclass
    class Config:
        width: int = 16
        """Channels of the hidden layers."""

    def __init__(self, cfg):
        super().__init__(cfg)
        w = cfg.width
        self.net = nn.Sequential(
            nn.Conv2d(9, w, 3, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(w, w, 3, padding=2, dilation=2), nn.ReLU(inplace=True),
            nn.Conv2d(w, w, 3, padding=4, dilation=4), nn.ReLU(inplace=True),
            nn.Conv2d(w, 2, 1))

    def forward(self, obs1: torch.Tensor, obs2: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs1, obs2, (obs1 - obs2).abs()], 1))

    @classmethod
    def recipe(cls) -> dict:
        """Default TrainConfig fields (a config file's "train" section overrides them)."""
        return {{"optimizer": "adamw", "lr": 1e-3, "weight_decay": 1e-4, "batch_size": 8, "scheduler": "onecycle",
                "grad_clip": 1.0}}
'''

_README = '''# {title}

A mask model for the scod-bench benchmark, started with `scod-bench new-model {name}`.
Edit `{file}` (the network, its Config and its recipe) and `{config}` (the training run).
The scod-bench documentation walks the same path step by step ("Compare your architecture").

```bash
# the splits: mini (400 training tuples, 60 for val and each test split), or --size full
TESTS="{tests}"
for s in train-mix val $TESTS; do scod-bench generate --split $s --size mini --out DATA/$s --workers 2 && scod-bench verify DATA/$s; done
# train; runs/{name}/model.pt is the best validation pass (Ctrl-C names the command that resumes it)
scod-bench train --model {spec} --config {config_path} --data DATA/train-mix --val DATA/val --out runs/{name}
# predict the five test splits, also on swapped inputs (order-swap consistency): predictions/{name}/<split>.jsonl
scod-bench predict --model {spec} --checkpoint runs/{name}/model.pt --swap --data $(for s in $TESTS; do echo DATA/$s; done) --out predictions/{name}
# score all five in one table, and add them to a leaderboard (leaderboard.json with its scores/ folder)
scod-bench evaluate-all predictions/{name}/*.jsonl --data DATA --leaderboard leaderboard/leaderboard.json --name "{title}" --training-data train-mix
# compare it with the training-free floor on the same tuples (paired bootstrap, McNemar, Holm): aligned
# subtraction, fitted on val here (no weights to download; a clone of scod-bench also ships it fitted, as
# baselines/checkpoints/aligned-subtraction.pt)
scod-bench train --model aligned-subtraction --data DATA/val --val DATA/val --out runs/aligned-subtraction
scod-bench predict --checkpoint runs/aligned-subtraction/model.pt --swap --data $(for s in $TESTS; do echo DATA/$s; done) --out predictions/aligned
for s in $TESTS; do scod-bench compare predictions/{name}/$s.jsonl predictions/aligned/$s.jsonl --data DATA/$s --names {name} aligned-subtraction --plot {name}-vs-aligned-$s.png; done
```
'''


NAME_MAX = 40
"""Longest model name ``new-model`` accepts (it becomes a file name, a class name and a leaderboard name)."""


def _names(name: str) -> tuple[str, str]:
    """(module file stem, class name) for a model name such as ``my-net``."""
    if len(name) > NAME_MAX or not re.fullmatch(r"[a-z][a-z0-9]*(?:[-_][a-z0-9]+)*", name):
        raise ConfigError(f"model name {name[:60]!r}: use at most {NAME_MAX} lower-case letters, digits and '-' "
                          "(e.g. my-net)")
    stem = name.replace("-", "_")
    cls = "".join(p.capitalize() for p in re.split(r"[-_]", name))
    if keyword.iskeyword(stem) or keyword.iskeyword(cls) or cls in dir(builtins) or stem in sys.stdlib_module_names:
        raise ConfigError(f"model name {name!r} would make the Python name {cls!r} or module {stem!r}, which Python "
                          "already uses; choose another (e.g. my-net)")
    return stem, cls


def write_template(name: str, out: str | Path, steps: int = 1500) -> list[Path]:
    """Write the model file, its config and a README into ``out``; refuses to overwrite anything."""
    stem, cls = _names(name)
    out = Path(out)
    files = {out / f"{stem}.py": None, out / f"{stem}.json": None, out / "README.md": None}
    existing = [str(p) for p in files if p.exists()]
    if existing:
        raise ConfigError(f"{', '.join(existing)} already exist(s); choose another --out or remove them")
    title = " ".join(p.capitalize() for p in re.split(r"[-_]", name))
    config = {"_doc": f"CPU training run for {name}", "model": {"width": 16},
              "train": {"steps": steps, "batch_size": 8, "checkpoint_every": 100, "val_every": 500, "log_every": 25}}
    texts = [_MODEL.format(title=title, name=name, cls=cls), json.dumps(config, indent=2) + "\n",
             _README.format(title=title, name=name, cls=cls, file=f"{stem}.py", config=f"{stem}.json",
                            spec=shlex.quote(f"{out.as_posix()}/{stem}.py:{cls}"),
                            config_path=shlex.quote(f"{out.as_posix()}/{stem}.json"), tests=" ".join(TEST_SPLITS))]
    return [write_atomic(p, text) for p, text in zip(files, texts)]
