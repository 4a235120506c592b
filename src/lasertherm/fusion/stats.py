"""Order statistics of small 1-D arrays, equal bit for bit to numpy's, without numpy's per-call overhead.

``np.median`` and ``np.percentile`` cost 20–40 µs per call in argument handling before any work; the fusion
calls them dozens of times per frame on arrays of tens to a few thousand values. :func:`median` and
:func:`percentile` do the same partition and the same arithmetic (numpy 2's ``linear`` method: the
virtual index ``(n - 1) q``, the interpolation ``a + (b - a) γ`` or ``b - (b - a)(1 - γ)`` for ``γ ≥ 0.5``,
in the array's dtype; a median of an even count is the mean of the two middle values in the array's dtype;
NaN anywhere gives NaN), so results are identical (tests/fusion/test_stats.py compares them with numpy's on
random arrays). Empty arrays are refused (numpy warns and returns NaN). ``finite=True`` is a promise of the
caller that the array holds no NaN (a NaN-filled image, its pixel azimuths): the partition is then made only
at the order statistics used, without the last one that finds a NaN (about half the cost on a thousand
values; the order statistics are the same values).

:func:`sum_` and :func:`slope` do the same for the sums of a few dozen Python floats (a track's history):
numpy's pairwise summation (a plain running sum below 8 values, eight running sums up to 128, then numpy
itself), so ``sum_(v) == float(np.sum(np.array(v)))`` bit for bit, at ≈ 1 µs where a numpy call costs
≈ 5–10 µs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

__all__ = ["median", "percentile", "slope", "sum_", "unwrap"]


def _partition(a: npt.NDArray[np.floating], kth: int | Sequence[int]) -> npt.NDArray[np.floating]:
    """``np.partition(a, kth)`` of a 1-D array: a copy partitioned in place (what np.partition does), without
    its Python wrapper."""
    part = a.copy()
    part.partition(kth)
    return part


def median(a: npt.NDArray[np.floating], *, finite: bool = False) -> float:
    """``float(np.median(a))`` of a non-empty 1-D float array (``finite``: module docstring)."""
    n = a.size
    if n == 0:
        raise ValueError("median of an empty array")
    h = n // 2
    if finite:
        if n % 2:
            return float(_partition(a, h)[h]) if n > 1 else float(a[0])
        part = _partition(a, (h - 1, h))
        return float((part[h - 1] + part[h]) / 2)
    if n % 2:
        part = _partition(a, (h, n - 1)) if n > 1 else a
        if math.isnan(part[-1]):
            return math.nan
        return float(part[h])
    part = _partition(a, (h - 1, h, n - 1))
    if math.isnan(part[-1]):
        return math.nan
    # np.mean of the two: their sum in the array's dtype, halved (exact)
    return float((part[h - 1] + part[h]) / 2)


def percentile(a: npt.NDArray[np.floating], q: float, *, finite: bool = False) -> float:
    """``float(np.percentile(a, q))`` (method ``linear``, ``q`` a Python number in [0, 100]) of a non-empty
    1-D float array (``finite``: module docstring)."""
    n = a.size
    if n == 0:
        raise ValueError("percentile of an empty array")
    if not 0 <= q <= 100:
        raise ValueError(f"percentile {q} outside [0, 100]")
    v = (n - 1) * (q / 100)
    if v >= n - 1:
        lo = hi = n - 1
        gamma = v + 1.0  # numpy's previous index is -1 here
    else:
        lo = math.floor(v)
        hi = lo + 1
        gamma = v - lo
    part = _partition(a, sorted({lo, hi} if finite else {0, n - 1, lo, hi}))
    if not finite and math.isnan(part[-1]):
        return math.nan
    prev, nxt = part[lo], part[hi]
    diff = nxt - prev
    if gamma >= 0.5:
        return float(nxt - diff * (1 - gamma))
    return float(prev + diff * gamma)


#: Up to this many values :func:`sum_` adds as numpy's pairwise summation does (its block size), beyond it
#: calls numpy.
_PAIRWISE_BLOCK = 128


def sum_(values: Sequence[float]) -> float:
    """``float(np.sum(np.array(values, np.float64)))`` of a sequence of floats, bit for bit (module
    docstring): below 8 values a running sum from ``0.0``; up to 128 eight running sums over the values
    in strides of 8, added as ``((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))``, then the rest one by
    one."""
    n = len(values)
    if n < 8:
        res = 0.0
        for v in values:
            res += v
        return res
    if n > _PAIRWISE_BLOCK:
        return float(np.sum(np.asarray(values, dtype=np.float64)))
    r0, r1, r2, r3, r4, r5, r6, r7 = values[:8]
    end = n - n % 8
    for i in range(8, end, 8):
        r0 += values[i]
        r1 += values[i + 1]
        r2 += values[i + 2]
        r3 += values[i + 3]
        r4 += values[i + 4]
        r5 += values[i + 5]
        r6 += values[i + 6]
        r7 += values[i + 7]
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(end, n):
        res += values[i]
    return 0.0 + res  # numpy adds to its identity, 0.0: a sum of -0.0s is 0.0


def slope(x: Sequence[float], y: Sequence[float]) -> float:
    """The least-squares slope of ``y`` over ``x`` (two sequences of floats of one length ≥ 1), as numpy
    computes ``xc = x - x.mean(); np.sum(xc * (y - y.mean())) / np.sum(xc * xc)``, bit for bit (NaN where
    all ``x`` are equal, as numpy's ``0 / 0``)."""
    n = len(x)
    mx, my = sum_(x) / n, sum_(y) / n
    xc = [v - mx for v in x]
    num = sum_([a * (b - my) for a, b in zip(xc, y, strict=True)])
    den = sum_([a * a for a in xc])
    if den == 0:  # numpy's x / 0: NaN, or an infinity of the numerator's sign
        return math.nan if num == 0 or math.isnan(num) else math.copysign(math.inf, num)
    return num / den


def unwrap(angles: Sequence[float]) -> list[float]:
    """``np.unwrap(angles).tolist()`` of a sequence of angles (rad), bit for bit: each step ``d`` of at
    least π is replaced by ``((d + π) mod 2π) - π`` (``π`` where that is ``-π`` and ``d > 0``), and the
    corrections are summed along the sequence."""
    if not angles:
        return []
    period = 2 * math.pi
    half = period / 2
    out = [float(angles[0])]
    correction = 0.0
    for i in range(1, len(angles)):
        d = angles[i] - angles[i - 1]
        fix = 0.0
        if not abs(d) < half:
            dm = (d + half) % period - half
            if dm == -half and d > 0:
                dm = half
            fix = dm - d
        correction = fix if i == 1 else correction + fix
        out.append(angles[i] + correction)
    return out
