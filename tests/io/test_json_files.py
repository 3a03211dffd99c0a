"""Strict JSON: non-finite values become null and are listed; anything but a dict at the top is refused."""

import json

import numpy as np
import pytest

from aligncore.io import json_files


def test_non_finite_values_are_null_and_listed_with_their_paths():
    text = json_files.dumps({"a": [1.0, float("inf")], "b": {"c": (np.float64("nan"),)}, "d": "nan"})
    out = json.loads(text)
    assert out["a"] == [1.0, None] and out["b"] == {"c": [None]} and out["d"] == "nan"
    assert out["non_finite_values"] == [{"path": "/a[1]", "value": "inf"}, {"path": "/b/c[0]", "value": "nan"}]
    assert json_files.dumps({"a": 1}) == '{"a": 1}'


@pytest.mark.parametrize(
    "obj, error, message",
    [
        ([float("nan")], TypeError, "expected a dict .* got list"),
        ("x", TypeError, "got str"),
        ({"non_finite_values": []}, ValueError, "already has it"),
    ],
)
def test_what_is_not_a_result_dict_is_refused(obj, error, message):
    with pytest.raises(error, match=message):
        json_files.dumps(obj)
