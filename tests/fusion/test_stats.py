"""fusion.stats: median and percentile equal numpy's bit for bit (random arrays: sizes, ties, NaN, dtypes;
with finite=True on the arrays without NaN)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertherm.fusion.stats import median, percentile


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
