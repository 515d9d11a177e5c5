"""json_numbers: large float arrays as JSON text whose every number reads back bit for bit."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mavplan.json_numbers import SMALL, json_float_array


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def test_random_bit_patterns_and_every_power_of_two_read_back() -> None:
    rng = np.random.default_rng(11)
    raw = rng.integers(0, 2**64, 300_000, dtype=np.uint64).view(np.float64)
    values = np.concatenate([
        raw[np.isfinite(raw)],                                   # any exponent, subnormals
        2.0 ** np.arange(-1074, 1024), -(2.0 ** np.arange(-1074, 1024)),
        np.nextafter(2.0 ** np.arange(-1000, 1000), 0.0),        # just below powers of two
        10.0 ** np.arange(-300, 300), rng.normal(size=50_000) * 1e3,
        [0.0, -0.0, 0.1, 0.3, 1 / 3, 5e-324, 2.2250738585072014e-308,
         1.7976931348623157e308, 9007199254740993.0, 123456789012345678.0]])
    text = json_float_array(values)
    back = json.loads(text)
    assert all(type(v) is float for v in back)                   # never an int
    np.testing.assert_array_equal(_bits(np.array(back)), _bits(values))


@pytest.mark.parametrize("shape", [(SMALL,), (1000, 1), (6, 517, 3), (2, 3, 4, 50)])
def test_nested_shapes_are_the_lists_json_writes(shape: tuple[int, ...]) -> None:
    values = np.random.default_rng(3).normal(size=shape) * 10.0 ** np.random.default_rng(
        4).integers(-20, 20, size=shape)
    parsed = json.loads(json_float_array(values))
    assert np.array(parsed).shape == shape
    np.testing.assert_array_equal(_bits(np.array(parsed)), _bits(values))
    assert parsed == json.loads(json.dumps(values.tolist()))


def test_nice_numbers_stay_short_and_specials_are_refused() -> None:
    values = np.array([0.5, 20.0, 1.0, 0.0, -0.0, 123.25, -7e-3] * 10)
    text = json_float_array(values)
    assert text.startswith("[0.5,20.0,1.0,0.0,-0.0,123.25,-0.0070000000000000001,0.5,")
    assert json.loads(json_float_array(np.arange(3.0))) == [0.0, 1.0, 2.0]   # small: json's
    with pytest.raises(ValueError):
        json_float_array(np.r_[np.zeros(100), np.nan])
    with pytest.raises(ValueError):
        json_float_array(np.r_[np.zeros(100), -np.inf])
    # integers in exponent form stay floats too
    assert json.loads(json_float_array(np.full(100, 1e22)))[0] == 1e22
    assert json_float_array(np.full(100, 1e22)).startswith("[1e+22,")


@pytest.mark.parametrize("alike", [True, False])
def test_json_objects_are_the_objects_json_writes(alike: bool) -> None:
    from mavplan.json_numbers import NAN_NULL, json_objects, number_codes
    rng = np.random.default_rng(8)
    floats = rng.normal(size=(200, 2)) * 1e3
    if not alike:
        floats[::7, 0] = np.trunc(floats[::7, 0])      # whole numbers: another code
        floats[3, 1], floats[4, 1], floats[5, 0] = np.nan, -np.inf, -0.0
    codes = np.empty((200, 3), dtype="S16")
    codes[:, 0] = b"%d"
    codes[:, 1] = number_codes(floats[:, 0])
    codes[:, 2] = number_codes(floats[:, 1], NAN_NULL)
    assert (codes == codes[:1]).all() == alike
    values = [v for k, (a, b) in enumerate(floats.tolist()) for v in (k, a, b)]
    text = json_objects(("seq", "a", "b"), codes, values)
    parsed = json.loads(text)
    expected = [{"seq": k, "a": a, "b": None if math.isnan(b) else ("-inf" if b == -np.inf
                                                                      else b)}
                for k, (a, b) in enumerate(floats.tolist())]
    assert [(d["seq"], repr(d["a"]), repr(d["b"])) for d in parsed] == \
        [(d["seq"], repr(d["a"]), repr(d["b"])) for d in expected]
    with pytest.raises(ValueError):
        json_objects(("seq", "a"), codes, values)       # 3 codes a row, 2 keys
