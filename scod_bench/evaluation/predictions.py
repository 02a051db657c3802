"""Predictions file: JSON Lines, one tuple per line (schema: ``schemas/predictions.schema.json``).

Line format::

    {"id": "v1/test-id/000123",
     "mask1": {"size": [H, W], "counts": "<COCO RLE>"},   # mask for obs1
     "mask2": {"size": [H, W], "counts": "<COCO RLE>"},   # mask for obs2
     "outcome": "moved",                                  # optional: identical | different | moved
     "swapped": {"mask1": RLE, "mask2": RLE, "outcome": ...}}  # optional: output on (obs2, obs1)

Files are written to a temporary name and renamed when closed, and read
line by line (never loaded whole).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Iterator

import numpy as np

from scod_bench.core.errors import ScodError
from scod_bench.core.input_files import file_problem
from scod_bench.core.tuples import OUTCOMES

from . import rle

SCHEMA_PATH = Path(__file__).parent / "schemas" / "predictions.schema.json"
_KEYS = {"id", "mask1", "mask2", "outcome", "swapped"}
_SWAP_KEYS = {"mask1", "mask2", "outcome"}


class PredictionError(ScodError):
    """A predictions file that does not match the format or the split."""


def load_schema() -> dict[str, Any]:
    return json.loads(SCHEMA_PATH.read_text())


@dataclass
class MaskPair:
    """Two predicted H x W bool masks and an optional outcome index (None: derive from the masks)."""

    mask1: np.ndarray
    mask2: np.ndarray
    outcome: int | None = None


@dataclass
class Prediction:
    """One parsed line. ``swapped``: the prediction on (obs2, obs1), if given."""

    id: str
    line: int
    pair: MaskPair
    swapped: MaskPair | None = None


def record(tuple_id: str, mask1: np.ndarray, mask2: np.ndarray, outcome: str | None = None,
           swapped: tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, str | None] | None = None
           ) -> dict[str, Any]:
    """One predictions line as a dict, from H x W binary masks."""
    rec: dict[str, Any] = {"id": tuple_id, "mask1": rle.encode(mask1), "mask2": rle.encode(mask2)}
    if outcome is not None:
        rec["outcome"] = _check_outcome(outcome)
    if swapped is not None:
        s: dict[str, Any] = {"mask1": rle.encode(swapped[0]), "mask2": rle.encode(swapped[1])}
        if len(swapped) > 2 and swapped[2] is not None:
            s["outcome"] = _check_outcome(swapped[2])
        rec["swapped"] = s
    return rec


def _check_outcome(outcome: str) -> str:
    if outcome not in OUTCOMES:
        raise PredictionError(f"outcome must be one of {', '.join(OUTCOMES)}, got {outcome!r}")
    return outcome


class PredictionWriter:
    """Context manager that writes a predictions file atomically.

    >>> with PredictionWriter("preds.jsonl") as w:
    ...     w.add("v1/test-id/000000", mask1, mask2)
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        self._f: IO[str] | None = None
        self.count = 0

    def __enter__(self) -> "PredictionWriter":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self._tmp, "w", encoding="ascii")
        return self

    def add(self, tuple_id: str, mask1: np.ndarray, mask2: np.ndarray, outcome: str | None = None,
            swapped=None) -> None:
        assert self._f is not None, "use PredictionWriter as a context manager"
        self._f.write(json.dumps(record(tuple_id, mask1, mask2, outcome, swapped), separators=(",", ":")) + "\n")
        self.count += 1

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self._f is not None
        self._f.close()
        if exc_type is None and self.count:
            os.replace(self._tmp, self.path)
        else:
            self._tmp.unlink(missing_ok=True)
            if exc_type is None:
                raise PredictionError(f"no predictions were added; {self.path} was not written")


def _pair(obj: Any, shape: tuple[int, int], where: str) -> MaskPair:
    masks = []
    for key in ("mask1", "mask2"):
        if key not in obj:
            raise PredictionError(f"{where}: missing '{key}'")
        try:
            masks.append(rle.decode(obj[key], shape))
        except rle.RLEError as exc:
            raise PredictionError(f"{where}: {key}: {exc}") from None
    outcome = obj.get("outcome")
    if outcome is not None and outcome not in OUTCOMES:
        raise PredictionError(f"{where}: outcome must be one of {', '.join(OUTCOMES)}, got {outcome!r}")
    return MaskPair(masks[0], masks[1], None if outcome is None else OUTCOMES.index(outcome))


def shown(value: str, limit: int = 80) -> str:
    """``value`` as it may appear in a one-line message: quoted by ``repr`` (control characters, newlines
    and escape sequences escaped) and cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 1] + "…"


def parse_line(text: str | bytes, line: int, shape: tuple[int, int]) -> Prediction:
    """Parse and validate one line; ``shape`` = (H, W) the masks must have."""
    try:
        obj = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PredictionError(f"line {line}: not valid JSON ({exc.msg if hasattr(exc, 'msg') else exc})") from None
    except RecursionError:
        raise PredictionError(f"line {line}: JSON nested too deeply (a prediction is one flat object)") from None
    except ValueError as exc:  # e.g. an integer past Python's digit limit
        raise PredictionError(f"line {line}: not valid JSON ({str(exc)[:120]})") from None
    if not isinstance(obj, dict):
        raise PredictionError(f"line {line}: expected a JSON object, got {type(obj).__name__}")
    tid = obj.get("id")
    if not isinstance(tid, str):
        raise PredictionError(f"line {line}: missing or non-string 'id'")
    where = f"line {line} (id {shown(tid)})"
    extra = set(obj) - _KEYS
    if extra:
        raise PredictionError(f"{where}: unexpected keys {sorted(extra)}")
    swapped = None
    if "swapped" in obj:
        s = obj["swapped"]
        if not isinstance(s, dict) or set(s) - _SWAP_KEYS:
            raise PredictionError(f"{where}: 'swapped' must be an object with mask1, mask2 and optional outcome")
        swapped = _pair(s, shape, f"{where}: swapped")
    return Prediction(tid, line, _pair(obj, shape, where), swapped)


class PredictionReader:
    """Stream a predictions file: iterate for ``Prediction``s; ``sha256`` is the file's hash once exhausted."""

    def __init__(self, path: str | Path, shape: tuple[int, int]):
        self.path = Path(path)
        self.shape = shape
        self._hash = hashlib.sha256()
        self.sha256: str | None = None
        problem = file_problem(self.path)
        if problem:
            raise PredictionError(f"predictions file {self.path} {problem}; pass a .jsonl file")

    def __iter__(self) -> Iterator[Prediction]:
        n = 0
        try:
            f = open(self.path, "rb")
        except OSError as exc:
            raise PredictionError(f"predictions file {self.path} cannot be read ({exc.strerror}); check its "
                                  "permissions") from None
        with f:
            for i, raw in enumerate(f, start=1):
                self._hash.update(raw)
                if not raw.strip():
                    continue
                n += 1
                yield parse_line(raw, i, self.shape)
        if n == 0:
            raise PredictionError(f"predictions file {self.path} is empty (expected one JSON object per line)")
        self.sha256 = self._hash.hexdigest()
