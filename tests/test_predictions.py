"""Predictions lines: any input either parses to masks of the right size or raises a PredictionError naming the line."""

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scod_bench.evaluation.predictions import PredictionError, parse_line

json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
                           lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=8), kids,
                                                                                      max_size=4), max_leaves=12)


@given(st.dictionaries(st.sampled_from(["id", "mask1", "mask2", "outcome", "swapped", "extra"]), json_values,
                       max_size=5))
@settings(max_examples=300, deadline=None)
def test_any_json_object_line_parses_or_raises_a_prediction_error(obj):
    try:
        p = parse_line(json.dumps(obj), 1, (4, 4))
    except PredictionError as exc:
        assert str(exc).startswith("line 1")
        return
    assert p.pair.mask1.shape == (4, 4) and p.pair.mask2.shape == (4, 4)


@given(st.binary(max_size=60))
@settings(max_examples=300, deadline=None)
def test_any_bytes_line_parses_or_raises_a_prediction_error(raw):
    try:
        parse_line(raw, 3, (4, 4))
    except PredictionError as exc:
        assert str(exc).startswith("line 3")


@pytest.mark.parametrize("line, says", [("[" * 100_000 + "]" * 100_000, "nested too deeply"),
                                        ('{"id": ' + "1" * 5000 + "}", "not valid JSON")])
def test_a_hostile_predictions_line_is_a_prediction_error(line, says):
    with pytest.raises(PredictionError, match=says):
        parse_line(line, 1, (128, 128))
