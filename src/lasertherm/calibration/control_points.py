"""Control-point refinement on fronto-parallel, undistorted views of the board (Datta, Kim, Kanade 2009).

A blob detector measures the centroid of each circle's *image*, and the image of a circle seen at an angle
through a distorting lens is not a circle: its centroid is not the projection of the circle's centre (the
perspective bias, up to a few tenths of a pixel on large, tilted circles), and a chessboard corner's window
sees sheared, curved edges. Given a calibration and the view's pose, the board can be resampled as if seen
head-on by a distortion-free camera (the *canonical* view): there every circle is a circle and every square a
square, whatever the pose and the lens. The control points are measured there and mapped back into the image
through the same model; calibrating again with them and repeating converges (usually in two rounds).

:func:`refine_view`: one view. Formula: canonical pixel ``c`` ↔ board point ``X = (c - m) / q`` (``q``
canonical px per metre, ``m`` the margin); the canonical image is ``I(project(K, D, T_camera_board, X))``
(bilinear); a measured canonical position ``c'`` gives the image point ``project(K, D, T_camera_board,
(c' - m) / q)``. Circles: mean centroid of the blob's level sets (:func:`level_set_centres`); chessboards:
``cv2.cornerSubPix``.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.patterns import PatternSpec

Array = npt.NDArray[np.float64]
_cv: Any = cv2


def refine_view(
    frame: npt.ArrayLike,
    uv: Array,
    pattern: PatternSpec,
    K: Array,
    D: Array,
    rvec: Array,
    tvec: Array,
    polarity: str,
    *,
    fisheye: bool = False,
    max_shift_fraction: float = 0.2,
) -> Array:
    """Refined image points (N, 2) px of one view (module docstring).

    Args:
        frame: (H, W) frame the points were detected in (any numeric dtype; 8-bit stretched is fine).
        uv: (N, 2) detected points, px, the pattern's order. K, D: the current model (OpenCV order; D of
            ``cv2.projectPoints``, or the 4 fisheye coefficients with ``fisheye``). rvec, tvec: the view's
            pose ``T_camera_board`` (Rodrigues, metres).
        polarity: ``hot`` (bright circles), ``cold`` (dark circles) or ``dark-light`` (chessboard).
        max_shift_fraction: a point that would move more than this fraction of the image grid spacing keeps
            its detected position (a failed measurement).
    Returns:
        (N, 2) px; points whose canonical measurement failed are returned unchanged.
    """
    img = np.asarray(frame, dtype=np.float32)
    obj = pattern.object_points()
    step_m = pattern.neighbour_spacing()
    pairs = np.linalg.norm(np.diff(uv.reshape(int(pattern.rows), int(pattern.cols), 2), axis=1), axis=2)
    spacing_px = float(np.median(pairs)) * (
        step_m / (2 * pattern.spacing) if pattern.kind == "acircles" else 1
    )
    # canonical resolution: at least the image's, and >= 16 px per neighbour distance
    pps = float(np.clip(2.0 * spacing_px, 16.0, 64.0))
    q = pps / step_m
    lo = obj[:, :2].min(axis=0) - step_m
    hi = obj[:, :2].max(axis=0) + step_m
    wc, hc = (int(np.ceil((hi - lo)[i] * q)) + 1 for i in (0, 1))
    xs, ys = np.meshgrid(np.arange(wc, dtype=np.float64), np.arange(hc, dtype=np.float64))
    board = np.stack([xs.ravel() / q + lo[0], ys.ravel() / q + lo[1], np.zeros(xs.size)], axis=1)
    proj = _project(board, rvec, tvec, K, D, fisheye).reshape(hc, wc, 2).astype(np.float32)
    canon = np.asarray(
        cv2.remap(img, proj[..., 0], proj[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE),
        np.float64,
    )
    nominal = (obj[:, :2] - lo) * q
    if polarity == "dark-light":
        c8 = np.asarray(cv2.normalize(canon, None, 0, 255, cv2.NORM_MINMAX), np.float32)
        win = max(2, round(0.3 * pps))
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 1e-4)
        found = np.asarray(
            _cv.cornerSubPix(c8, nominal.astype(np.float32).reshape(-1, 1, 2), (win, win), (-1, -1), crit),
            np.float64,
        ).reshape(-1, 2)
    else:
        found = level_set_centres(-canon if polarity == "cold" else canon, nominal, 0.45 * pps)
    board_new = np.column_stack([found / q + lo, np.zeros(len(found))])
    out = _project(board_new, rvec, tvec, K, D, fisheye)
    bad = ~np.all(np.isfinite(out), axis=1) | (
        np.linalg.norm(out - uv, axis=1) > max_shift_fraction * spacing_px
    )
    out[bad] = uv[bad]
    return out


def level_set_centres(image: Array, uv: Array, radius: float, levels: int = 7) -> Array:
    """Centre of each bright blob as the mean centroid of its level sets (as a blob detector measures it,
    but on the canonical view, where every blob is round).

    For each point: over the pixels within ``radius``, ``b`` = 5th percentile, ``p`` = maximum; for
    ``levels`` thresholds from ``b + 0.3 (p - b)`` to ``b + 0.7 (p - b)`` the connected region above the
    threshold that contains (or is nearest to) the point gives its centroid; the centre is their mean. A
    point without a region keeps its input position.
    """
    h, w = image.shape
    r = int(np.ceil(radius))
    out = np.array(uv, dtype=np.float64, copy=True)
    for k in range(out.shape[0]):
        u0, v0 = round(float(uv[k, 0])), round(float(uv[k, 1]))
        x0, x1, y0, y1 = max(0, u0 - r), min(w, u0 + r + 1), max(0, v0 - r), min(h, v0 + r + 1)
        patch = image[y0:y1, x0:x1]
        yy, xx = np.mgrid[y0:y1, x0:x1]
        inside = (xx - uv[k, 0]) ** 2 + (yy - uv[k, 1]) ** 2 <= radius * radius
        if inside.sum() < 9:
            continue
        b, pk = float(np.percentile(patch[inside], 5)), float(patch[inside].max())
        if not pk > b:
            continue
        cents = []
        for t in np.linspace(0.3, 0.7, levels):
            mask = ((patch > b + t * (pk - b)) & inside).astype(np.uint8)
            n, _lab, stats, cen = cv2.connectedComponentsWithStats(mask, connectivity=8)
            if n < 2:
                continue
            d = np.hypot(cen[1:, 0] + x0 - uv[k, 0], cen[1:, 1] + y0 - uv[k, 1])
            j = 1 + int(np.argmin(d))
            if stats[j, cv2.CC_STAT_AREA] < 4:
                continue
            cents.append(cen[j] + [x0, y0])
        if cents:
            out[k] = np.mean(cents, axis=0)
    return out


def _project(points: Array, rvec: Array, tvec: Array, K: Array, D: Array, fisheye: bool) -> Array:
    o = points.reshape(-1, 1, 3).astype(np.float64)
    if fisheye:
        pr, _ = cv2.fisheye.projectPoints(o.reshape(1, -1, 3), rvec, tvec, K, D.reshape(1, 4))
    else:
        pr, _ = cv2.projectPoints(o, rvec, tvec, K, D)
    return np.asarray(pr, np.float64).reshape(-1, 2)
