"""Step 3 of the intrinsic calibration: view coverage and selection.

:func:`coverage_params` gives a view's ``(x, y, size, skew)`` in [0, 1] (ROS camera_calibration's bars:
mean point position over the image width and height, sqrt of the outer quad's area over the image's, the
quad's corner angle); :func:`select_views` picks at most ``max_views`` by farthest-point sampling in that
space, starting from the view nearest the median (deterministic).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.patterns import (
    PatternSpec,
)

Array = npt.NDArray[np.float64]


def coverage_params(
    uv: Array, pattern: PatternSpec, image_size: tuple[int, int]
) -> tuple[float, float, float, float]:
    """``(x, y, size, skew)`` of a view, each in [0, 1] (module docstring)."""
    w, h = image_size
    a, b, c, d = (uv[i] for i in pattern.outer_corner_indices())
    x = float(np.clip(np.mean(uv[:, 0]) / w, 0, 1))
    y = float(np.clip(np.mean(uv[:, 1]) / h, 0, 1))
    quad = np.array([a, b, c, d], dtype=np.float32)
    area = abs(float(cv2.contourArea(quad)))
    size = float(np.clip(math.sqrt(area / (w * h)), 0, 1))
    v1, v2 = b - a, d - a
    cosang = float(np.dot(v1, v2) / max(1e-12, np.linalg.norm(v1) * np.linalg.norm(v2)))
    angle = math.acos(float(np.clip(cosang, -1, 1)))
    skew = float(min(1.0, 2.0 * abs(math.pi / 2 - angle)))
    return (x, y, size, skew)


def select_views(coverage: Array, max_views: int) -> list[int]:
    """Indices (sorted) of at most ``max_views`` rows of ``coverage`` (M, 4) spread over coverage space.

    Farthest-point sampling (Euclidean), first the row nearest the median; ties go to the lower index.
    """
    m = coverage.shape[0]
    if m <= max_views:
        return list(range(m))
    med = np.median(coverage, axis=0)
    first = int(np.argmin(np.linalg.norm(coverage - med, axis=1)))
    chosen = [first]
    dmin = np.linalg.norm(coverage - coverage[first], axis=1)
    while len(chosen) < max_views:
        nxt = int(np.argmax(dmin))
        chosen.append(nxt)
        dmin = np.minimum(dmin, np.linalg.norm(coverage - coverage[nxt], axis=1))
    return sorted(chosen)
