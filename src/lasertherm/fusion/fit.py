"""Least-squares parabolas for the small 1-D arrays of the surface search (a body's range profile in bearing).

:func:`fit_parabola` / :func:`parabola_residuals`: closed form, the 3x3 normal equations with ``x`` scaled to
``[-1, 1]`` solved by Cramer's rule (a dozen numpy reductions; the nearest point's fit and the surface
rule's profile residuals). Over a body's profile (tens to hundreds of beams, ``x`` a few degrees about its
mean) the system is well conditioned: the residuals agree with ``np.polyfit``'s to about 1e-15 m
(tests/fusion/test_fit.py), so the rule's thresholds on them decide as before.

:func:`polyfit2` / :func:`polyval2`: ``np.polyfit(x, y, 2)`` and ``np.polyval`` without numpy's per-call
argument handling: the same Vandermonde matrix, column scaling, ``np.linalg.lstsq`` (an SVD) and Horner
steps, bit for bit numpy's; :func:`parabola_residuals` falls back to them where the normal equations are
singular (fewer than three distinct ``x``)."""

from __future__ import annotations

import warnings

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
_EPS = float(np.finfo(np.float64).eps)


def polyfit2(x: FloatArray, y: FloatArray, *, warn: bool = True) -> FloatArray:
    """Coefficients (highest power first) of the least-squares parabola, as ``np.polyfit(x, y, 2)``
    (with ``warn``, its ``RankWarning`` where the system is rank-deficient). Where every ``x`` is 0 (a
    profile over one bearing, centred) numpy divides its zero columns by zero and LAPACK fails on the NaN
    ("SVD did not converge"); here those columns keep scale 1: the minimum-norm solution, the mean."""
    n = x.size
    lhs = np.empty((n, 3))
    lhs[:, 2] = 1.0
    lhs[:, 1] = x
    lhs[:, 0] = x * x
    scale = np.sqrt((lhs * lhs).sum(axis=0))
    if not scale.all():
        scale[scale == 0] = 1.0
    lhs /= scale
    c, _res, rank, _s = np.linalg.lstsq(lhs, y, n * _EPS)
    if rank != 3 and warn:
        warnings.warn("Polyfit may be poorly conditioned", np.exceptions.RankWarning, stacklevel=2)
    return np.asarray(c / scale, dtype=np.float64)


def polyval2(c: FloatArray, x: FloatArray) -> FloatArray:
    """``np.polyval(c, x)`` for three coefficients (Horner's steps from zero, as numpy)."""
    return np.asarray((c[0] * x + c[1]) * x + c[2], dtype=np.float64)


def _solve_parabola(x: FloatArray, y: FloatArray) -> tuple[float, float, float] | None:
    """``(c0, c1, c2)`` of the least-squares ``y = c0 + c1 x + c2 x²`` via the 3x3 normal equations (``x``
    scaled to [-1, 1]); None where the system is singular."""
    scale = float(np.abs(x).max()) or 1.0
    xs = x / scale
    x2 = xs * xs
    n = float(xs.size)
    s1, s2, s3, s4 = float(xs.sum()), float(x2.sum()), float(x2 @ xs), float(x2 @ x2)
    b0, b1, b2 = float(y.sum()), float(y @ xs), float(y @ x2)
    # Cramer's rule on the symmetric 3x3 system [[n, s1, s2], [s1, s2, s3], [s2, s3, s4]] c = b
    det = n * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2)
    if abs(det) < 1e-12 * max(1.0, n * s4 * s2):
        return None
    c0 = (b0 * (s2 * s4 - s3 * s3) - s1 * (b1 * s4 - s3 * b2) + s2 * (b1 * s3 - s2 * b2)) / det
    c1 = (n * (b1 * s4 - s3 * b2) - b0 * (s1 * s4 - s3 * s2) + s2 * (s1 * b2 - b1 * s2)) / det
    c2 = (n * (s2 * b2 - b1 * s3) - s1 * (s1 * b2 - b1 * s2) + b0 * (s1 * s3 - s2 * s2)) / det
    return c0, c1 / scale, c2 / (scale * scale)


def fit_parabola(x: FloatArray, y: FloatArray) -> tuple[float, float, float]:
    """Least-squares ``y = c0 + c1 x + c2 x²`` via the 3x3 normal equations (x scaled to [-1, 1]); a singular
    system (fewer than three distinct x) gives the mean, ``(mean(y), 0, 0)``."""
    c = _solve_parabola(x, y)
    return c if c is not None else (float(y.sum()) / float(x.size), 0.0, 0.0)


def parabola_residuals(x: FloatArray, y: FloatArray) -> FloatArray:
    """(N,) ``y`` minus its least-squares parabola in ``x`` (N,) (closed form, module docstring; where the
    normal equations are singular: ``y - np.polyval(np.polyfit(x, y, 2), x)``, numpy's minimum-norm
    solution, without numpy's ``RankWarning``: a profile over two distinct bearings, a leg's two beams in
    the frame's scans at leg height, is an expected input, not a user's problem)."""
    c = _solve_parabola(x, y)
    if c is None:
        return np.asarray(y - polyval2(polyfit2(x, y, warn=False), x), dtype=np.float64)
    c0, c1, c2 = c
    return np.asarray(y - ((c2 * x + c1) * x + c0), dtype=np.float64)
