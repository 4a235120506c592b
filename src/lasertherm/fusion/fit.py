"""``np.polyfit(x, y, 2)`` and ``np.polyval`` for the small 1-D arrays of the surface search, without numpy's
per-call argument handling (tens of µs per call, some 6 fits per frame): the same Vandermonde matrix, the
same column scaling, the same ``np.linalg.lstsq`` and the same Horner steps, so the results are bit for bit
numpy's (tests/fusion/test_fit.py compares them)."""

from __future__ import annotations

import warnings

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
_EPS = float(np.finfo(np.float64).eps)


def polyfit2(x: FloatArray, y: FloatArray) -> FloatArray:
    """Coefficients (highest power first) of the least-squares parabola, as ``np.polyfit(x, y, 2)``."""
    n = x.size
    lhs = np.empty((n, 3))
    lhs[:, 2] = 1.0
    lhs[:, 1] = x
    lhs[:, 0] = x * x
    scale = np.sqrt((lhs * lhs).sum(axis=0))
    lhs /= scale
    c, _res, rank, _s = np.linalg.lstsq(lhs, y, n * _EPS)
    if rank != 3:
        warnings.warn("Polyfit may be poorly conditioned", np.exceptions.RankWarning, stacklevel=2)
    return np.asarray(c / scale, dtype=np.float64)


def polyval2(c: FloatArray, x: FloatArray) -> FloatArray:
    """``np.polyval(c, x)`` for three coefficients (Horner's steps from zero, as numpy)."""
    return np.asarray((c[0] * x + c[1]) * x + c[2], dtype=np.float64)
