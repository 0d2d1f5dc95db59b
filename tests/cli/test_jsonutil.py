"""``--json`` output keeps full floats: nothing positive prints as 0.0, nothing is rounded."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from symform._jsonutil import dumps

TINY = [5e-324, 2.2250738585072014e-308, 1e-300, 1e-17, 1.0000000000000002,
        0.1 + 0.2, 123456789.123456789, 1.7976931348623157e308]


@pytest.mark.parametrize("value", TINY)
def test_floats_round_trip_exactly(value):
    for obj in (value, np.float64(value), -value):
        back = json.loads(dumps({"x": obj}))["x"]
        assert back == float(obj) and math.copysign(1.0, back) == math.copysign(1.0, obj)


def test_no_positive_value_becomes_zero():
    values = np.array(TINY)
    back = json.loads(dumps({"a": values, "c": values * 1j + values,
                             "f32": np.float32(1e-45)}))
    assert all(v > 0 for v in back["a"])
    assert all(re > 0 and im > 0 for re, im in back["c"])
    assert back["f32"] > 0 and back["f32"] == float(np.float32(1e-45))


def test_negative_zero_and_non_finite():
    back = json.loads(dumps([-0.0, complex(-0.0, -0.0), float("nan"), np.inf]))
    assert back == [0.0, [0.0, 0.0], None, None]
    assert math.copysign(1.0, back[0]) == 1.0
