"""Calibration grid detection for thermal and ordinary images: circle grids and chessboards.

Thermal images are low-resolution, low-contrast and blurred, and come as 16-bit counts, °C floats or 8-bit.
Every frame is first brought to 8 bits by a robust per-frame percentile stretch (:func:`normalize_frame`),
then the grid is searched with OpenCV:

- ``circles`` (symmetric) and ``acircles`` (asymmetric) grids: ``cv2.findCirclesGrid`` fed by a
  ``SimpleBlobDetector`` tuned for small, blurred blobs, on a frame upscaled so that the blobs span several
  pixels; both polarities (hot circles on a cooler board and cold circles on a warmer board) are tried.
  Centres are refined to sub-pixel accuracy by an intensity-weighted centroid above the local half level
  (:func:`refine_blob_centres`).
- ``chessboard``: ``cv2.findChessboardCorners`` + ``cv2.cornerSubPix`` (as OpenCV's calibration sample), with
  ``cv2.findChessboardCornersSB`` as fallback.

A found grid is accepted only if it is complete and consistent (:func:`check_grid`): every point inside the
image by a margin (a board cut by the image edge is rejected even if extra blobs completed it), and the
points lie on a smooth (cubic polynomial) map of the pattern to within a fraction of the grid spacing (a
blob too many or a wrongly ordered row fails this; perspective and lens distortion pass).

Pixel convention (docs/conventions.md): ``(u, v)``, pixel (0, 0) is the centre of the top-left pixel.
Pattern size follows OpenCV: ``pattern_size = (cols, rows)`` = (points per row, points per column).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError

Array = npt.NDArray[np.float64]
U8 = npt.NDArray[np.uint8]
_cv: Any = cv2  # OpenCV's stubs lack SimpleBlobDetector_Params and are strict about array dtypes
PatternKind = Literal["circles", "acircles", "chessboard"]
Polarity = Literal["hot", "cold"]
PATTERN_KINDS: tuple[str, ...] = ("circles", "acircles", "chessboard")


@dataclass(frozen=True)
class PatternSpec:
    """A planar calibration pattern.

    Attributes:
        kind: ``circles`` (symmetric circle grid), ``acircles`` (asymmetric circle grid) or ``chessboard``.
        rows: points per column (OpenCV ``pattern_size.height``; chessboard: inner corners).
        cols: points per row (OpenCV ``pattern_size.width``).
        spacing: metres. ``circles``: centre distance of neighbours; ``chessboard``: square side;
            ``acircles``: OpenCV's/ROS's square size, i.e. the distance between rows (neighbours within one
            row are ``2 * spacing`` apart).
    """

    kind: PatternKind
    rows: int
    cols: int
    spacing: float

    def __post_init__(self) -> None:
        if self.kind not in PATTERN_KINDS:
            raise InputError(f"unknown pattern {self.kind!r}; use one of {', '.join(PATTERN_KINDS)}")
        if int(self.rows) != self.rows or int(self.cols) != self.cols or self.rows < 2 or self.cols < 2:
            raise InputError(f"pattern needs at least 2 rows and 2 columns, got {self.rows}x{self.cols}")
        if self.rows * self.cols < 6:
            raise InputError(f"pattern of {self.rows}x{self.cols} points is too small to calibrate")
        if not (np.isfinite(self.spacing) and 0 < self.spacing < 10):
            raise InputError(f"pattern spacing must be in metres (0 < spacing < 10), got {self.spacing}")

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV's ``(points per row, points per column)`` = ``(cols, rows)``."""
        return (int(self.cols), int(self.rows))

    @property
    def n_points(self) -> int:
        return int(self.rows) * int(self.cols)

    def object_points(self) -> Array:
        """(N, 3) pattern points in the pattern frame (x along a row, y down the columns, z = 0), metres.

        Point ``k = i * cols + j`` (row ``i``, column ``j``) is OpenCV's ordering:
        ``circles``/``chessboard``: ``(j s, i s, 0)``; ``acircles``: ``((2 j + i mod 2) s, i s, 0)``.
        """
        i, j = np.divmod(np.arange(self.n_points), int(self.cols))
        s = float(self.spacing)
        x = (2 * j + i % 2) * s if self.kind == "acircles" else j * s
        return np.stack([x, i * s, np.zeros(self.n_points)], axis=1).astype(np.float64)

    def outer_corner_indices(self) -> tuple[int, int, int, int]:
        """Indices of the four outer points: first row start/end, last row end/start (a closed quad)."""
        c, n = int(self.cols), self.n_points
        return (0, c - 1, n - 1, n - c)

    def neighbour_spacing(self) -> float:
        """Smallest distance between two pattern points, metres."""
        return float(self.spacing * (np.sqrt(2.0) if self.kind == "acircles" else 1.0))


@dataclass(frozen=True)
class DetectorConfig:
    """Knobs of the grid detector (defaults work for 160x120 .. 1920x1080 frames).

    Attributes:
        low_percentile, high_percentile: the per-frame stretch maps these percentiles to 0 and 255. They
            must lie outside the circles' share of the frame (54 circles of 3 px radius are 1.4 % of a
            382x288 frame): with 1/99 the blob tops clip flat and 7 of 16 low-contrast boards were missed.
        polarity: ``auto`` (try hot circles, then cold), ``hot`` or ``cold``.
        min_working_size: frames whose longer side is shorter are upscaled (bicubic) before blob detection.
        max_upscale: upper bound of that factor.
        refine: refine circle centres by :func:`refine_blob_centres` (off by default: on blurred synthetic
            thermal frames the blob detector's multi-threshold centres on the upscaled frame are more
            accurate, 0.023 px vs 0.034 px RMS; see docs/intrinsics.md).
        max_grid_residual: reject a grid whose points deviate from a smooth (cubic) map of the pattern by
            more than this fraction of the smallest neighbour distance (in pixels) + 0.5 px.
        edge_margin: reject a grid with a point closer than this fraction of the neighbour distance (pixels,
            at least 2 px) to the image border (partial / cut boards).
        corner_window: chessboard ``cornerSubPix`` half window, px; None = ``min(11, 0.4 × smallest corner
            distance)`` (the fixed 11 of OpenCV's calibration sample lets a window reach the next corner on
            small, tilted squares).
        max_blob_factor: a frame with more than this many blobs per pattern point is skipped for that
            polarity (OpenCV's grid search explodes combinatorially on cluttered or noisy frames: minutes
            on a noise frame with thousands of blobs).
    """

    low_percentile: float = 0.1
    high_percentile: float = 99.9
    polarity: Literal["auto", "hot", "cold"] = "auto"
    min_working_size: int = 800
    max_upscale: int = 4
    refine: bool = False
    max_grid_residual: float = 0.2
    edge_margin: float = 0.4
    corner_window: int | None = None
    max_blob_factor: float = 3.0


@dataclass(frozen=True)
class GridDetection:
    """A complete, consistent grid found in one frame.

    Attributes:
        uv: (N, 2) pixel coordinates of the pattern points, OpenCV order (see :class:`PatternSpec`).
        polarity: ``hot``/``cold`` for circle grids, ``dark-light`` for chessboards.
        sharpness: mean gradient of the strongest edges over the contrast on the board, 1/px (about the
            inverse edge width; higher is sharper).
        homography_error: RMS deviation (px) of the points from the best pattern-to-image homography.
        spacing_px: median distance between grid neighbours, pixels.
    """

    uv: Array
    polarity: str
    sharpness: float
    homography_error: float
    spacing_px: float


# ---- normalisation --------------------------------------------------------------------------------


def normalize_frame(pixels: npt.ArrayLike, low_percentile: float = 0.1, high_percentile: float = 99.9) -> U8:
    """Robust 8-bit version of any single-channel frame (counts, °C, 8-bit; colour is converted to grey).

    ``out = clip(255 (x - p_low) / (p_high - p_low), 0, 255)`` with the frame's own percentiles over its
    finite pixels; NaN pixels become 0. A constant frame gives all zeros.

    Args:
        pixels: (H, W) or (H, W, 3) array of any numeric dtype.
    Returns:
        (H, W) uint8.
    """
    a = np.asarray(pixels)
    if a.ndim not in (2, 3) or 0 in a.shape[:2] or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)):
        raise InputError(f"a frame must be (H, W) or (H, W, 1|3|4) with H, W >= 1, got shape {a.shape}")
    if a.ndim == 3:
        if a.shape[2] == 1:
            a = a[:, :, 0]
        else:
            if a.dtype not in (np.uint8, np.uint16):
                a = a.astype(np.float32)
            a = np.asarray(_cv.cvtColor(a[:, :, :3], cv2.COLOR_BGR2GRAY))
    if a.ndim != 2:
        raise InputError(f"a frame must be (H, W) or (H, W, 3), got shape {a.shape}")
    x = a.astype(np.float32)
    finite = np.isfinite(x)
    if not finite.any():
        return np.zeros(x.shape, np.uint8)
    lo, hi = np.percentile(x[finite], [low_percentile, high_percentile])
    if not hi > lo:
        lo, hi = float(np.min(x[finite])), float(np.max(x[finite]))
        if not hi > lo:
            return np.zeros(x.shape, np.uint8)
    y = (np.where(finite, x, lo) - lo) * (255.0 / (hi - lo))
    out: U8 = np.clip(np.rint(y), 0, 255).astype(np.uint8)
    return out


# ---- circle grids ---------------------------------------------------------------------------------


def make_blob_detector(
    polarity: Polarity, scale: float, image_area_px: float, n_points: int
) -> cv2.Feature2D:
    """A ``SimpleBlobDetector`` for small, blurred, possibly elliptical blobs.

    Args:
        polarity: ``hot`` finds bright blobs, ``cold`` dark blobs.
        scale: the upscale factor applied to the frame (blob areas scale with its square).
        image_area_px: area of the (upscaled) frame, px².
        n_points: number of pattern points (bounds the largest plausible blob).
    """
    p = _cv.SimpleBlobDetector_Params()
    p.minThreshold = 20
    p.maxThreshold = 235
    p.thresholdStep = 10
    p.minRepeatability = 2
    p.minDistBetweenBlobs = max(1.0, 1.5 * scale)
    p.filterByColor = True
    p.blobColor = 255 if polarity == "hot" else 0
    p.filterByArea = True
    p.minArea = 2.0 * scale * scale
    p.maxArea = max(p.minArea * 4, image_area_px / (2.0 * n_points))
    p.filterByCircularity = True
    p.minCircularity = 0.4
    p.filterByConvexity = True
    p.minConvexity = 0.85  # two neighbours merged at a low threshold form a non-convex peanut
    p.filterByInertia = True
    p.minInertiaRatio = 0.05
    return _cv.SimpleBlobDetector_create(p)  # type: ignore[no-any-return]


def refine_blob_centres(image: npt.ArrayLike, uv: Array, polarity: Polarity, radius: float) -> Array:
    """Sub-pixel blob centres: intensity-weighted centroid above the local half level, iterated.

    For each centre, over the pixels within ``radius`` of it: ``b`` = local background (5th percentile),
    ``p`` = local peak (max); weights ``w = max(I - (b + p) / 2, 0)`` (``I`` inverted for cold blobs);
    the new centre is ``Σ w·(u, v) / Σ w``. Three iterations; a centre that moves more than ``radius / 2``
    in total keeps its input value.

    Args:
        image: (H, W) frame (any dtype; used as float).
        uv: (N, 2) initial centres, pixels.
        polarity: ``hot`` (bright blobs) or ``cold`` (dark blobs).
        radius: window radius, pixels (about half the neighbour distance).
    Returns:
        (N, 2) refined centres, pixels.
    """
    img = np.asarray(image, dtype=np.float64)
    if polarity == "cold":
        img = -img
    h, w = img.shape
    r = max(1.5, float(radius))
    out = np.array(uv, dtype=np.float64, copy=True)
    ri = int(np.ceil(r))
    for k in range(out.shape[0]):
        c = out[k].copy()
        for _ in range(3):
            u0, v0 = round(float(c[0])), round(float(c[1]))
            us = np.arange(max(0, u0 - ri), min(w, u0 + ri + 1))
            vs = np.arange(max(0, v0 - ri), min(h, v0 + ri + 1))
            if us.size < 2 or vs.size < 2:
                break
            U, V = np.meshgrid(us, vs)
            mask = (U - c[0]) ** 2 + (V - c[1]) ** 2 <= r * r
            vals = img[V, U]
            local = vals[mask]
            if local.size < 4:
                break
            b, p = np.percentile(local, 5), local.max()
            wts = np.where(mask, np.maximum(vals - 0.5 * (b + p), 0.0), 0.0)
            s = wts.sum()
            if not s > 0:
                break
            c = np.array([(wts * U).sum() / s, (wts * V).sum() / s])
        if np.hypot(*(c - uv[k])) <= r / 2:
            out[k] = c
    return out


def _upscale_factor(shape: tuple[int, ...], config: DetectorConfig) -> int:
    longer = max(shape[0], shape[1])
    return int(np.clip(np.ceil(config.min_working_size / longer), 1, config.max_upscale))


def _find_circles(img8: U8, pattern: PatternSpec, polarity: Polarity, config: DetectorConfig) -> Array | None:
    f = _upscale_factor(img8.shape, config)
    work = img8 if f == 1 else cv2.resize(img8, None, fx=f, fy=f, interpolation=cv2.INTER_CUBIC)
    det = make_blob_detector(polarity, f, float(work.shape[0] * work.shape[1]), pattern.n_points)
    n_blobs = len(det.detect(work))
    if n_blobs < pattern.n_points or n_blobs > config.max_blob_factor * pattern.n_points:
        return None
    flags = cv2.CALIB_CB_ASYMMETRIC_GRID if pattern.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    # OpenCV >= 5 may raise instead of returning False on degenerate blob sets.
    found, centres = False, None
    for extra in (0, cv2.CALIB_CB_CLUSTERING):
        try:
            found, centres = cv2.findCirclesGrid(work, pattern.pattern_size, None, flags | extra, det)
        except cv2.error:
            found = False
        if found:
            break
    if not found or centres is None:
        return None
    uv = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    if uv.shape[0] != pattern.n_points:
        return None
    # pixel centres: u_src = (u_dst + 0.5) / f - 0.5
    return (uv + 0.5) / f - 0.5


def _find_chessboard(img8: U8, pattern: PatternSpec, corner_window: int | None) -> Array | None:
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    found, corners = cv2.findChessboardCorners(img8, pattern.pattern_size, None, flags)
    if found and corners is not None:
        uv = np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2)
        d = _min_neighbour_distance(uv.reshape(-1, 2).astype(np.float64), pattern)
        win = int(np.clip(round(0.4 * d), 2, 11)) if corner_window is None else int(corner_window)
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-4)
        uv = np.asarray(_cv.cornerSubPix(img8, uv, (win, win), (-1, -1), crit), dtype=np.float32)
        return np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    try:
        found, corners = cv2.findChessboardCornersSB(
            img8, pattern.pattern_size, None, cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY
        )
    except cv2.error:
        return None
    if not found or corners is None:
        return None
    return np.asarray(corners, dtype=np.float64).reshape(-1, 2)


# ---- consistency checks -------------------------------------------------------------------------------


def _grid_neighbour_pairs(pattern: PatternSpec) -> npt.NDArray[np.intp]:
    obj = pattern.object_points()[:, :2]
    d = np.linalg.norm(obj[:, None] - obj[None], axis=2)
    i, j = np.nonzero(np.triu(np.isclose(d, pattern.neighbour_spacing()), 1))
    return np.stack([i, j], axis=1)


def _min_neighbour_distance(uv: Array, pattern: PatternSpec) -> float:
    pairs = _grid_neighbour_pairs(pattern)
    return float(np.min(np.linalg.norm(uv[pairs[:, 0]] - uv[pairs[:, 1]], axis=1)))


def homography_error(uv: Array, pattern: PatternSpec) -> float:
    """RMS distance (px) of ``uv`` from the least-squares pattern-to-image homography's prediction."""
    obj = pattern.object_points()[:, :2]
    H, _ = cv2.findHomography(obj, uv, 0)
    if H is None:
        return float("inf")
    pred = cv2.perspectiveTransform(obj.reshape(-1, 1, 2), H).reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum((pred - uv) ** 2, axis=1))))


def check_grid(
    uv: Array, pattern: PatternSpec, image_size: tuple[int, int], config: DetectorConfig | None = None
) -> str | None:
    """Why a found grid is not acceptable, or None if it is.

    Rejects: wrong point count, non-finite points, points within the edge margin of the border (partial
    boards), collapsed grids, and grids whose largest deviation from a smooth map of the pattern
    (:func:`grid_fit_residual`) exceeds ``max_grid_residual`` × the smallest neighbour distance + 0.5 px
    (wrong order / a blob too many).

    Args:
        uv: (N, 2) pixels. image_size: ``(width, height)``.
    """
    cfg = config or DetectorConfig()
    if uv.shape != (pattern.n_points, 2) or not np.all(np.isfinite(uv)):
        return "wrong number of points"
    d_min = _min_neighbour_distance(uv, pattern)
    if not d_min > 1.0:
        return "grid collapsed (neighbour points closer than 1 px)"
    w, h = image_size
    m = max(2.0, cfg.edge_margin * d_min)
    if np.any(uv[:, 0] < -0.5 + m) or np.any(uv[:, 0] > w - 0.5 - m):
        return "grid touches the image border (partial board)"
    if np.any(uv[:, 1] < -0.5 + m) or np.any(uv[:, 1] > h - 0.5 - m):
        return "grid touches the image border (partial board)"
    worst = grid_fit_residual(uv, pattern)
    if not worst <= cfg.max_grid_residual * d_min + 0.5:
        return (
            f"points deviate {worst:.1f} px from a smooth image of the grid (wrong order or a spurious point)"
        )
    return None


def grid_fit_residual(uv: Array, pattern: PatternSpec) -> float:
    """Largest distance (px) of a point from a smooth map of the pattern onto the image.

    The map is a bivariate polynomial ``(x, y) -> (u, v)`` of degree 3 (grids of ≥ 30 points; degree 2 for
    ≥ 15 points) fitted by least squares, which absorbs perspective and lens distortion; smaller grids use
    the homography. A point in the wrong place or order breaks the smoothness and stands out.
    """
    obj = pattern.object_points()[:, :2]
    n = obj.shape[0]
    if n < 15:
        H, _ = cv2.findHomography(obj, uv, 0)
        if H is None:
            return float("inf")
        pred = cv2.perspectiveTransform(obj.reshape(-1, 1, 2), H).reshape(-1, 2)
    else:
        deg = 3 if n >= 30 else 2
        o = (obj - obj.mean(axis=0)) / max(float(np.ptp(obj, axis=0).max()), 1e-12) * 2.0
        A = np.stack(
            [o[:, 0] ** i * o[:, 1] ** j for i in range(deg + 1) for j in range(deg + 1 - i)], axis=1
        )
        coef, *_ = np.linalg.lstsq(A, uv, rcond=None)
        pred = A @ coef
    return float(np.max(np.linalg.norm(pred - uv, axis=1)))


def board_sharpness(img8: U8, uv: Array) -> float:
    """Edge sharpness on the board: mean of the top 10 % gradient magnitudes in the grid's hull divided by
    the hull's 5–95 % intensity range (≈ 1 / edge width in px)."""
    hull = cv2.convexHull(uv.astype(np.float32).reshape(-1, 1, 2))
    mask = np.zeros(img8.shape, np.uint8)
    cv2.fillConvexPoly(mask, np.rint(hull).astype(np.int32), 255)
    mask = np.asarray(_cv.dilate(mask, np.ones((5, 5), np.uint8)), dtype=np.uint8)
    g = img8.astype(np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    sel = mask > 0
    mag = np.hypot(gx, gy)[sel]
    vals = g[sel]
    if mag.size < 10:
        return 0.0
    lo, hi = np.percentile(vals, [5, 95])
    if not hi > lo:
        return 0.0
    top = np.sort(mag)[-max(1, mag.size // 10) :]
    return float(np.mean(top) / (hi - lo))


def detect_grid(
    frame: npt.ArrayLike,
    pattern: PatternSpec,
    config: DetectorConfig | None = None,
    prefer: Polarity | None = None,
) -> GridDetection | None:
    """Find the complete pattern in one frame.

    Args:
        frame: (H, W) or (H, W, 3) frame: 8-/16-bit counts or °C floats (NaN allowed).
        pattern: what to look for.
        config: detector settings.
        prefer: with ``polarity="auto"``, the polarity to try first (e.g. the one found in the last frame).
    Returns:
        The detection, or None if the pattern is not found completely and consistently.
    """
    cfg = config or DetectorConfig()
    img8 = normalize_frame(frame, cfg.low_percentile, cfg.high_percentile)
    size = (img8.shape[1], img8.shape[0])
    if pattern.kind == "chessboard":
        uv = _find_chessboard(img8, pattern, cfg.corner_window)
        if uv is None or check_grid(uv, pattern, size, cfg) is not None:
            return None
        return _detection(img8, uv, pattern, "dark-light")
    polarities: tuple[Polarity, ...] = ("hot", "cold") if cfg.polarity == "auto" else (cfg.polarity,)
    if prefer == "cold" and cfg.polarity == "auto":
        polarities = ("cold", "hot")
    for pol in polarities:
        uv = _find_circles(img8, pattern, pol, cfg)
        if uv is None or check_grid(uv, pattern, size, cfg) is not None:
            continue
        if cfg.refine:
            d = _min_neighbour_distance(uv, pattern)
            refined = refine_blob_centres(img8, uv, pol, 0.45 * d)
            if check_grid(refined, pattern, size, cfg) is None:
                uv = refined
        return _detection(img8, uv, pattern, pol)
    return None


def _detection(img8: U8, uv: Array, pattern: PatternSpec, polarity: str) -> GridDetection:
    pairs = _grid_neighbour_pairs(pattern)
    spacing_px = float(np.median(np.linalg.norm(uv[pairs[:, 0]] - uv[pairs[:, 1]], axis=1)))
    return GridDetection(
        uv=uv,
        polarity=polarity,
        sharpness=board_sharpness(img8, uv),
        homography_error=homography_error(uv, pattern),
        spacing_px=spacing_px,
    )
