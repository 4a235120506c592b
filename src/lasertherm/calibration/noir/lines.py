"""2D helpers of the NoIR method in undistorted normalised coordinates ``xy = (X/Z, Y/Z)``.

Pixel ↔ normalised conversion of a camera (``uv`` distorted pixels (N, 2) ↔ ``xy`` (N, 2)), a RANSAC +
total-least-squares line fit (point (2,), unit direction (2,), inlier mask), line intersection with its
angle, point-in-polygon with a margin, point-to-segment distance.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lasertherm.geometry.camera import CameraModel

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def _to_xy(camera: CameraModel, uv: Array) -> Array:
    # contiguous: OpenCV's fisheye bindings misread strided arrays
    return (
        camera.undistort_pixels(np.ascontiguousarray(uv, dtype=np.float64))
        if uv.shape[0]
        else np.zeros((0, 2))
    )


def _to_uv(camera: CameraModel, xy: Array) -> Array:
    uv, _ = camera.project(np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1))
    return uv


def fit_line_ransac(
    xy: Array, threshold: float, rng: np.random.Generator, iterations: int = 200
) -> tuple[Array, Array, BoolArray]:
    """Robust 2D line: RANSAC (two-point samples, inlier distance ``threshold``), then total least squares on
    the inliers, repeated once with the refined line. Returns ``(point, unit direction, inlier mask)``."""
    n = xy.shape[0]
    best = np.zeros(n, dtype=np.bool_)
    for _ in range(iterations):
        i, j = rng.choice(n, 2, replace=False)
        d = xy[j] - xy[i]
        ln = float(np.hypot(*d))
        if ln < 1e-12:
            continue
        nrm = np.array([-d[1], d[0]]) / ln
        inl = np.abs((xy - xy[i]) @ nrm) <= threshold
        if inl.sum() > best.sum():
            best = inl
    if best.sum() < 2:
        best = np.ones(n, dtype=np.bool_)
    c = xy.mean(axis=0)
    direction = np.array([1.0, 0.0])
    for _ in range(2):
        c = xy[best].mean(axis=0)
        _, _, vt = np.linalg.svd(xy[best] - c, full_matrices=False)
        direction = vt[0]
        nrm = np.array([-direction[1], direction[0]])
        new = np.abs((xy - c) @ nrm) <= threshold
        if new.sum() < 2 or np.array_equal(new, best):
            break
        best = new
    if direction[0] < 0:
        direction = -direction
    return c, direction, best


def _intersect(c0: Array, d0: Array, c1: Array, d1: Array) -> tuple[Array, float] | None:
    """Intersection of ``c0 + s d0`` and ``c1 + t d1``: ``(point, t)``; None if parallel."""
    A = np.array([[d0[0], -d1[0]], [d0[1], -d1[1]]])
    if abs(np.linalg.det(A)) < 1e-12:
        return None
    s, t = np.linalg.solve(A, c1 - c0)
    return c0 + s * d0, float(t)


def _angle(d0: Array, d1: Array) -> float:
    c = abs(float(d0 @ d1)) / (np.linalg.norm(d0) * np.linalg.norm(d1))
    return float(np.arccos(np.clip(c, 0.0, 1.0)))


def _inside_polygon(xy: Array, poly: Array, margin: float) -> BoolArray:
    """Points inside a convex polygon (any orientation), at least ``margin`` from every side."""
    n = poly.shape[0]
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    sgn = 1.0 if area > 0 else -1.0
    ok = np.ones(xy.shape[0], dtype=np.bool_)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        e = b - a
        cross = (e[0] * (xy[:, 1] - a[1]) - e[1] * (xy[:, 0] - a[0])) * sgn / np.hypot(*e)
        ok &= cross >= margin
    return ok


def _segment_distance(p: Array, a: Array, b: Array) -> Array:
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + t[:, None] * ab), axis=1), dtype=np.float64)
