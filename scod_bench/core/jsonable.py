"""One helper that turns config and diagnostics values into plain JSON values."""

from __future__ import annotations

import math
import os
from typing import Any


def to_jsonable(x: Any) -> Any:
    """``x`` with tuples as lists, paths as strings and infinities as strings (``"inf"``; strict
    JSON has none); dict keys and every other value are left as they are."""
    if isinstance(x, dict):
        return {k: to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, float) and math.isinf(x):
        return str(x)
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return x
