"""Write and read one tuple as a directory of PNG + JSON files (no simulator import).

Layout of ``DIR``: ``obs1.png``, ``obs2.png`` (RGB, 8 bit), ``mask1.png``,
``mask2.png`` (1-bit grey PNG, 1 = differs), ``meta.json`` (UTF-8, sorted keys;
``"outcome"`` in identical|different|moved plus diagnostics). The directory is
written under a temporary name and renamed when complete, so a failure leaves
no partial output.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import cv2

from scod_bench.core.errors import ScodError
from scod_bench.core.png import encode_png
from scod_bench.core.tuples import SCTuple

FILES = ("obs1.png", "obs2.png", "mask1.png", "mask2.png", "meta.json")


def write_tuple_dir(tup: SCTuple, out: Path, overwrite: bool = False) -> Path:
    """Write ``tup`` to directory ``out`` atomically; refuses to replace it unless ``overwrite``."""
    out = Path(out)
    if out.exists() and not overwrite:
        raise ScodError(f"{out} already exists; choose another --out or remove it")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        (tmp / "obs1.png").write_bytes(encode_png(tup.obs1))
        (tmp / "obs2.png").write_bytes(encode_png(tup.obs2))
        (tmp / "mask1.png").write_bytes(encode_png(tup.mask1, bilevel=True))
        (tmp / "mask2.png").write_bytes(encode_png(tup.mask2, bilevel=True))
        meta = dict(tup.meta, outcome=tup.outcome)
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def read_tuple_dir(path: Path) -> SCTuple:
    """Read a directory written by :func:`write_tuple_dir`."""
    path = Path(path)
    missing = [f for f in FILES if not (path / f).exists()]
    if missing:
        raise ScodError(f"{path} is not a tuple directory (missing {', '.join(missing)})")
    obs1 = cv2.cvtColor(cv2.imread(str(path / "obs1.png"), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    obs2 = cv2.cvtColor(cv2.imread(str(path / "obs2.png"), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    m1 = cv2.imread(str(path / "mask1.png"), cv2.IMREAD_GRAYSCALE) > 0
    m2 = cv2.imread(str(path / "mask2.png"), cv2.IMREAD_GRAYSCALE) > 0
    meta = json.loads((path / "meta.json").read_text())
    return SCTuple(obs1, obs2, m1, m2, meta["outcome"], meta)
