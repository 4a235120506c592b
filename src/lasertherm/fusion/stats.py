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
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

__all__ = ["median", "percentile"]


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
