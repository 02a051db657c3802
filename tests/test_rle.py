"""COCO RLE encode/validate/decode: round trips, pycocotools compatibility, malformed input rejected."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pycocotools import mask as coco

from scod_bench.evaluation import rle

masks = st.tuples(st.integers(1, 24), st.integers(1, 24)).flatmap(
    lambda hw: arrays(np.bool_, hw, elements=st.booleans()))


@given(masks)
@settings(max_examples=200, deadline=None)
def test_encode_decode_round_trips_any_mask(m):
    r = rle.encode(m)
    assert r["size"] == list(m.shape) and isinstance(r["counts"], str)
    assert np.array_equal(rle.decode(r, m.shape), m)


@given(masks)
@settings(max_examples=200, deadline=None)
def test_parse_counts_gives_column_major_runs_starting_with_background(m):
    runs = rle.parse_counts(rle.encode(m)["counts"])
    flat = np.concatenate([np.full(n, k % 2, bool) for k, n in enumerate(runs)])
    assert np.array_equal(flat, m.ravel(order="F"))


@given(st.text(max_size=40))
@settings(max_examples=300, deadline=None)
def test_arbitrary_counts_text_is_rejected_or_decodes_to_the_right_size(text):
    obj = {"size": [4, 5], "counts": text}
    try:
        m = rle.decode(obj, (4, 5))
    except rle.RLEError:
        return
    assert m.shape == (4, 5)


def test_pycocotools_output_is_accepted():
    m = np.zeros((128, 128), np.uint8)
    m[10:40, 20:30] = 1
    r = coco.encode(np.asfortranarray(m))
    obj = {"size": list(map(int, r["size"])), "counts": r["counts"].decode("ascii")}
    assert rle.decode(obj, (128, 128)).sum() == 300


@pytest.mark.parametrize("obj, problem", [
    ({"size": [4, 4], "counts": "0"}, "cover 0 pixels"),
    ({"size": [4, 4], "counts": "8" * 3}, "cover"),
    ({"size": [4, 4], "counts": "~~"}, "outside the COCO RLE alphabet"),
    ({"size": [4, 4], "counts": "P"}, "truncated"),
    ({"size": [4, 4], "counts": "@"}, "negative run length"),
    ({"size": [4], "counts": "`0"}, "'size' must be [H, W]"),
    ({"size": [4, 4.0], "counts": "`0"}, "'size' must be [H, W]"),
    ({"size": [4, 4], "counts": b"`0"}, "'counts' must be a string"),
    ({"size": [4, 4]}, "'counts' must be a string"),
    ({"size": [4, 4], "counts": "`0", "extra": 1}, "unexpected RLE keys"),
    ([4, 4], "must be an object"),
])
def test_malformed_rle_names_the_problem(obj, problem):
    with pytest.raises(rle.RLEError, match=problem.replace("[", r"\[").replace("]", r"\]")):
        rle.decode(obj, (4, 4))


def test_rle_of_the_wrong_size_is_rejected():
    r = rle.encode(np.zeros((64, 64), bool))
    with pytest.raises(rle.RLEError, match="64x64 does not match the image size 128x128"):
        rle.decode(r, (128, 128))



def test_uncompressed_counts_decode_to_the_same_mask_as_pycocotools():
    from pycocotools import mask as coco

    rng = np.random.default_rng(3)
    m = rng.random((16, 12)) > 0.7
    obj = coco.frPyObjects({"size": [16, 12], "counts": _runs(m)}, 16, 12)
    assert np.array_equal(rle.decode({"size": [16, 12], "counts": _runs(m)}), m)
    assert np.array_equal(coco.decode(obj).astype(bool), m)


def test_uncompressed_counts_must_be_non_negative_integers_covering_the_image():
    with pytest.raises(rle.RLEError, match="non-negative integers"):
        rle.decode({"size": [2, 2], "counts": [1, -1, 4]})
    with pytest.raises(rle.RLEError, match="cover 3 pixels"):
        rle.decode({"size": [2, 2], "counts": [1, 2]})


def _runs(m: np.ndarray) -> list[int]:
    """Column-major run lengths, first run of zeros (COCO's uncompressed RLE)."""
    flat = m.T.ravel().astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flat, [1 - flat[-1]]])))
    return np.diff(np.concatenate([[0], edges])).tolist()
