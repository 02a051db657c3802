"""The index of shipped baseline checkpoints, ``baselines/checkpoints/index.json`` (JSON only, no torch).

One record per checkpoint, next to the file it describes (as torchvision keeps weights metadata beside
each builder)::

    {"format": "scod-bench-checkpoint-index-1", "checkpoints": [{
        "file": "raft-small-diff-mix.pt",      # a file name in the index's folder
        "model": "raft-small-diff",            # registered model name
        "parameters": 999570, "bytes": 4036907, "sha256": "<64 hex>",
        "config": "baselines/configs/raft-small-diff-mix.json",   # the recipe that made it, or null
        "training_data": ["train-mix"],        # splits it was trained on ([] : training-free)
        "predict": ["--tta", "flip+swap"],     # predict options of its leaderboard entries
        "leaderboard_name": "...",             # method name of those entries
        "demo_label": "...", "description": "..."}]}   # how scod-bench demo submits it

The demo reads it to know which checkpoints to run; the tests check it against the files, the models
and ``baselines/checkpoints/README.md``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scod_bench.core.errors import ScodError

INDEX_FILE = "index.json"
INDEX_FORMAT = "scod-bench-checkpoint-index-1"


@dataclass(frozen=True)
class ShippedCheckpoint:
    """One shipped checkpoint and how it is scored and shown."""

    file: str
    model: str
    parameters: int
    bytes: int
    sha256: str
    config: str | None
    training_data: tuple[str, ...]
    predict: tuple[str, ...]
    leaderboard_name: str
    demo_label: str
    """Leaderboard method name of the demo's entries (at most 40 characters: also its short name)."""
    description: str


def _record(raw: Any, where: Path) -> ShippedCheckpoint:
    if not isinstance(raw, dict):
        raise ScodError(f"{where}: every entry of \"checkpoints\" is an object")
    want = {"file": str, "model": str, "parameters": int, "bytes": int, "sha256": str, "training_data": list,
            "predict": list, "leaderboard_name": str, "demo_label": str, "description": str}
    for key, kind in want.items():
        if not isinstance(raw.get(key), kind):
            raise ScodError(f"{where}: checkpoint {str(raw.get('file'))[:80]!r} needs {key!r} as {kind.__name__}")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*\.pt", raw["file"]):
        raise ScodError(f"{where}: {raw['file'][:80]!r} is not a checkpoint file name in the index's folder")
    if not re.fullmatch(r"[0-9a-f]{64}", raw["sha256"]):
        raise ScodError(f"{where}: checkpoint {raw['file']!r} needs a 64-hex sha256")
    return ShippedCheckpoint(raw["file"], raw["model"], raw["parameters"], raw["bytes"], raw["sha256"],
                             raw.get("config"), tuple(map(str, raw["training_data"])), tuple(map(str, raw["predict"])),
                             raw["leaderboard_name"], raw["demo_label"], raw["description"])


def read_index(directory: str | Path) -> tuple[ShippedCheckpoint, ...]:
    """The records of ``directory/index.json``, in the index's order."""
    path = Path(directory) / INDEX_FILE
    if not path.is_file():
        raise ScodError(f"{path} is missing: {directory} is not a folder of shipped checkpoints; run from the "
                        "repository root, pass --checkpoints DIR, or train them with the recipes in "
                        "baselines/README.md")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScodError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != INDEX_FORMAT or not isinstance(doc.get("checkpoints"), list):
        raise ScodError(f"{path} is not a checkpoint index (format {INDEX_FORMAT} with a \"checkpoints\" list)")
    return tuple(_record(r, path) for r in doc["checkpoints"])
