"""Tuple directories: PNG + JSON, 1-bit masks, atomic writes."""

import json

import cv2
import numpy as np
import pytest

from scod_bench.core.errors import ScodError
from scod_bench.core.tuples import SCTuple
from scod_bench.generation.tuple_io import read_tuple_dir, write_tuple_dir


def _tuple():
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 255, (16, 16, 3), dtype=np.uint8)
    m = np.zeros((16, 16), bool)
    m[3:7, 4:9] = True
    return SCTuple(obs, obs[::-1].copy(), m, m.T.copy(), "moved", {"seed": 1})


def test_round_trip_preserves_arrays_and_outcome(tmp_path):
    t = _tuple()
    out = write_tuple_dir(t, tmp_path / "t")
    r = read_tuple_dir(out)
    assert np.array_equal(r.obs1, t.obs1) and np.array_equal(r.obs2, t.obs2)
    assert np.array_equal(r.mask1, t.mask1) and np.array_equal(r.mask2, t.mask2)
    assert r.outcome == "moved" and json.loads((out / "meta.json").read_text())["outcome"] == "moved"


def test_masks_are_written_as_one_bit_pngs(tmp_path):
    out = write_tuple_dir(_tuple(), tmp_path / "t")
    data = (out / "mask1.png").read_bytes()
    assert data[24] == 1  # IHDR bit depth
    assert cv2.imread(str(out / "mask1.png"), cv2.IMREAD_UNCHANGED).dtype == np.uint8


def test_existing_directory_is_refused_and_left_untouched(tmp_path):
    d = tmp_path / "t"
    d.mkdir()
    (d / "keep.txt").write_text("x")
    with pytest.raises(ScodError, match="already exists"):
        write_tuple_dir(_tuple(), d)
    assert (d / "keep.txt").read_text() == "x"


def test_failed_write_leaves_no_partial_directory(tmp_path):
    bad = _tuple()
    bad.meta["oops"] = object()  # not JSON-serialisable: fails after the PNGs are written
    with pytest.raises(TypeError):
        write_tuple_dir(bad, tmp_path / "t")
    assert list(tmp_path.iterdir()) == []
