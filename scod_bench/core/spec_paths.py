"""Where the versioned split specs and release pins live (``splits/`` in a checkout, shipped in the wheel)."""

from __future__ import annotations

import os
from pathlib import Path


def splits_dir() -> Path:
    """Where split specs live: ``$SCOD_SPLITS_DIR``, else the repository's ``splits/`` (source checkout or
    editable install), else the copy shipped in the wheel (``scod_bench/generation/split_specs``)."""
    env = os.environ.get("SCOD_SPLITS_DIR")
    if env:
        return Path(env)
    pkg = Path(__file__).resolve().parents[1]
    repo = pkg.parent / "splits"
    return repo if repo.is_dir() else pkg / "generation" / "split_specs"


RELEASE_FILE = "release.json"
"""``splits/<version>/release.json``: the pinned bytes of a version's generated splits (not a split spec)."""


def release_path(version: str) -> Path:
    """The release pin of dataset ``version`` (base version, e.g. ``v1``)."""
    return splits_dir() / version / RELEASE_FILE
