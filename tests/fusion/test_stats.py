"""fusion.stats: median and percentile equal numpy's bit for bit (random arrays: sizes, ties, NaN, dtypes;
with finite=True on the arrays without NaN)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertherm.fusion.stats import median, percentile, slope, sum_, unwrap


def _same(x: float, y: float) -> bool:
    return (math.isnan(x) and math.isnan(y)) or (x == y and math.copysign(1, x) == math.copysign(1, y))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_equal_to_numpy_bit_for_bit(dtype: type) -> None:
    rng = np.random.default_rng(7)
    for trial in range(600):
        n = int(rng.integers(1, 12)) if trial % 3 == 0 else int(rng.integers(1, 2500))
        kind = trial % 4
        if kind == 0:
            a = rng.normal(30.0, 3.0, n)
        elif kind == 1:
            a = rng.integers(0, 4, n).astype(float)  # many ties
        elif kind == 2:
            a = rng.uniform(-1e-3, 1e-3, n)
        else:
            a = rng.standard_cauchy(n)
        a = a.astype(dtype)
        if trial % 50 == 0:
            a[rng.integers(0, n)] = np.nan
        before = a.copy()
        finite = not np.isnan(a).any()  # finite=True: the caller's promise of no NaN
        assert _same(median(a), float(np.median(a))), (n, dtype)
        if finite:
            assert _same(median(a, finite=True), float(np.median(a))), (n, dtype)
        for q in (0, 5, 20.0, 25, 33.3, 50, 80, 90, 99.9, 100):
            assert _same(percentile(a, q), float(np.percentile(a, q))), (n, dtype, q)
            if finite:
                assert _same(percentile(a, q, finite=True), float(np.percentile(a, q))), (n, dtype, q)
        np.testing.assert_array_equal(a, before)  # the input is not reordered


def test_refuses_empty_and_out_of_range() -> None:
    with pytest.raises(ValueError, match="empty"):
        median(np.zeros(0))
    with pytest.raises(ValueError, match="empty"):
        percentile(np.zeros(0), 50)
    with pytest.raises(ValueError, match="outside"):
        percentile(np.ones(3), 101)


def _np_slope(x: list[float], y: list[float]) -> float:
    xa, ya = np.array(x), np.array(y)
    xc = xa - xa.mean()
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.sum(xc * (ya - ya.mean())) / np.sum(xc * xc))


def test_sum_slope_unwrap_equal_to_numpy_bit_for_bit() -> None:
    """sum_ (every length 0-300: the running sum, the eight sums, numpy beyond 128), slope and unwrap on
    random values of many magnitudes, ties, NaN, and angles that wrap (steps beyond ±π, exactly ±π)."""
    rng = np.random.default_rng(11)
    for trial in range(3000):
        n = trial % 301 if trial < 903 else int(rng.integers(1, 60))
        scale = 10.0 ** rng.uniform(-9, 4)
        v = (rng.standard_normal(n) * scale).tolist()
        if trial % 97 == 5 and n:
            v[int(rng.integers(0, n))] = math.nan
        if trial % 89 == 3:
            v = [-0.0] * n
        assert _same(sum_(v), float(np.sum(np.array(v, dtype=np.float64)))), n
        if n:
            y = (rng.standard_normal(n) + 0.3 * np.arange(n)).tolist()
            x = (rng.uniform(-1, 0, n) if trial % 5 else rng.integers(-3, 1, n) * 0.04).tolist()
            assert _same(slope(x, y), _np_slope(x, y)), n
            steps = np.cumsum(rng.uniform(-2, 2, n)) * rng.choice([1.0, 3.0])
            angles = (steps % (2 * np.pi) - np.pi).tolist()
            if trial % 7 == 0 and n > 2:
                angles[1] = angles[0] + math.pi  # a step of exactly π, and of -π
                angles[2] = angles[1] - math.pi
            got, want = unwrap(angles), np.unwrap(np.array(angles)).tolist()
            assert all(_same(a, b) for a, b in zip(got, want, strict=True)), n
    assert _same(slope([1.0, 1.0], [2.0, 3.0]), _np_slope([1.0, 1.0], [2.0, 3.0]))  # 0 / 0
    assert unwrap([]) == []
