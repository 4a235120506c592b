"""Intrinsic camera calibration from views of a planar grid: view selection, solve, outlier rejection.

Pipeline (:func:`calibrate_from_frames`):

1. Detect the grid in every frame (:func:`lasertherm.calibration.patterns.detect_grid`); frames of another
   size than the first are an error. A stream of a moving board holds hundreds of near-identical frames:
   a detection whose points lie on average within ``duplicate_fraction`` × the grid spacing of an already
   kept view's points replaces it only if it is sharper (memory stays bounded by the distinct views).
2. Reject blurred views: sharpness below ``blur_ratio`` × the median sharpness.
3. Select at most ``max_views`` views for coverage by farthest-point sampling in the space of the coverage
   parameters ``(x, y, size, skew)`` (the bars of ROS camera_calibration), starting from the view nearest
   to their median. Deterministic (ties broken by frame order).
4. Solve with ``cv2.calibrateCameraExtended`` (σ of every parameter) and reject outliers at the level of
   points, not views: the residual scale ``σ = median(|r|) / 1.1774`` (the median of a 2-D Gaussian's
   residual length is 1.1774 σ) over every used point; a point whose residual exceeds
   ``max(min_outlier_px, point_outlier_sigma · σ)`` is left out and the solve repeated until no point
   changes. Only gross errors go (a point 5 σ off has odds of 4e-6 under Gaussian noise): the views that reach
   the image corners, where the residuals are largest, stay in and keep the distortion determined. A view
   with more than ``max_outlier_fraction`` of its points out is a wrong detection (a row read backwards,
   a shifted grid) and is rejected whole; one such view otherwise pulls the focal length by several per
   cent. (``equidistant``: the rejection runs with ``plumb_bob``, as ``cv2.fisheye`` diverges on a grossly
   wrong view; the final solve is fisheye.)
5. Choose the distortion terms by held-out error, not fit RMS (``select_distortion``): ``plumb_bob`` with
   ``k3`` fixed at 0 or free (``auto`` also: ``rational_polynomial``) are each scored by k-fold
   cross-validation over the used views (calibrate on the others, pose every held-out view by ``solvePnP``
   under the model, RMS of its inlier points); the model with fewer terms wins unless the richer one
   predicts the held-out views better by more than ``select_margin``. A richer model always fits better;
   only held-out views show whether it also predicts better.

Coverage parameters of a view (all in [0, 1]): ``x``, ``y`` = mean point position over the image width and
height; ``size`` = sqrt(area of the outer quad / image area); ``skew`` = ``min(1, 2 |π/2 − angle|)`` of the
angle at the quad's first corner (ROS camera_calibration's definition).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.patterns import (
    DetectorConfig,
    GridDetection,
    PatternSpec,
    detect_grid,
    normalize_frame,
)
from lasertherm.errors import CalibrationError, DetectionError, InputError
from lasertherm.geometry.camera import CameraModel, DistortionModel

Array = npt.NDArray[np.float64]
_cv: Any = cv2  # OpenCV's stubs are strict about array dtypes
ViewStatus = Literal["used", "rejected", "unselected", "blurred"]
ModelChoice = Literal["plumb_bob", "rational_polynomial", "equidistant", "auto"]
PARAM_NAMES: dict[str, tuple[str, ...]] = {
    "plumb_bob": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"),
    "rational_polynomial": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
    "equidistant": ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"),
}


@dataclass(frozen=True)
class IntrinsicsConfig:
    """Settings of the intrinsic calibration.

    Attributes:
        distortion_model: ``plumb_bob`` (k1 k2 p1 p2 k3), ``rational_polynomial``, ``equidistant``, or
            ``auto`` (``plumb_bob`` or ``rational_polynomial``, whichever predicts held-out views better).
        fix_aspect_ratio: keep ``fx / fy = 1`` (OpenCV ``CALIB_FIX_ASPECT_RATIO``).
        max_views: at most this many views enter the solver (coverage selection beyond it).
        min_views: fewer good views than this is an error.
        duplicate_fraction: views whose points are on average closer than this fraction of the grid spacing
            (px) to another view's points count as the same view.
        blur_ratio: views with sharpness below this fraction of the median are rejected as blurred.
        point_outlier_sigma, min_outlier_px: a point whose residual exceeds
            ``max(min_outlier_px, point_outlier_sigma · σ)`` is an outlier (module doc, step 4).
        max_outlier_fraction: a view with more outlier points than this fraction is rejected whole.
        max_rejections: at most this many views are rejected; 0 turns outlier rejection off (points too).
        select_distortion: choose the distortion terms by held-out error (module doc, step 5).
        select_folds: folds of that cross-validation. select_margin: the relative improvement of the
            held-out RMS a model with more terms must bring to be chosen.
        refine_rounds: rounds of control-point refinement on fronto-parallel undistorted views
            (:mod:`lasertherm.calibration.control_points`; needs the frames: :func:`calibrate_from_frames`,
            :func:`calibrate_views_refined`); 0 = off.
    """

    distortion_model: ModelChoice = "plumb_bob"
    fix_aspect_ratio: bool = False
    max_views: int = 40
    min_views: int = 5
    duplicate_fraction: float = 0.25
    blur_ratio: float = 0.5
    point_outlier_sigma: float = 5.0
    min_outlier_px: float = 1.0
    max_outlier_fraction: float = 0.1
    max_rejections: int = 20
    select_distortion: bool = True
    select_folds: int = 5
    select_margin: float = 0.01
    refine_rounds: int = 0

    def __post_init__(self) -> None:
        if self.distortion_model not in (*PARAM_NAMES, "auto"):
            raise InputError(
                f"unknown distortion model {self.distortion_model!r}; use one of {', '.join(PARAM_NAMES)} "
                "or auto"
            )
        if self.max_views < self.min_views or self.min_views < 3:
            raise InputError(f"max_views ({self.max_views}) must be >= min_views ({self.min_views}) >= 3")


@dataclass(frozen=True)
class ViewRecord:
    """One detected view and what became of it.

    Attributes:
        index: frame number in the input order. name: file name or ``topic@stamp``.
        status: ``used``, ``rejected`` (reprojection outlier), ``unselected`` (coverage selection) or
            ``blurred``.
        reason: why it is not used (empty if used).
        error_px: RMS reprojection error (px) under the final model, over the inlier points of a used view
            and over all points of a rejected one (NaN if not evaluated).
        coverage: ``(x, y, size, skew)`` in [0, 1].
        sharpness: see :func:`lasertherm.calibration.patterns.board_sharpness`.
        uv: (N, 2) detected points, pixels.
        outlier_points: indices of the view's points left out as outliers (step 4 of the module doc).
    """

    index: int
    name: str
    status: ViewStatus
    reason: str
    error_px: float
    coverage: tuple[float, float, float, float]
    sharpness: float
    uv: Array = field(repr=False)
    outlier_points: tuple[int, ...] = ()


@dataclass(frozen=True)
class IntrinsicsResult:
    """The calibration and its evidence.

    Attributes:
        camera: the calibrated camera (ROS ``P = [K | 0]``, ``R = I``).
        rms: overall RMS reprojection error of the used views, px.
        sigma: standard deviation of each estimated parameter (``fx fy cx cy k1 ...``); for a fixed aspect
            ratio ``σ_fx = σ_fy · fx / fy``; NaN where OpenCV gives none (``equidistant``).
        views: every detected view (kept after de-duplication), in frame order.
        n_frames: frames read. n_found: frames with a complete grid (before de-duplication).
        image_size: ``(width, height)``. pattern, config: what was used.
        frames: 8-bit frames of the used and rejected views, by view index (for figures; may be empty).
        model_scores: held-out (cross-validated) RMS, px, of each distortion model tried (step 5; empty if
            none was chosen). model_choice: the chosen one (``plumb_bob k3=0``, ``plumb_bob``, ...).
        outlier_threshold_px: the point-outlier threshold of the last rejection round (NaN if off).
    """

    camera: CameraModel
    rms: float
    sigma: dict[str, float]
    views: list[ViewRecord]
    n_frames: int
    n_found: int
    image_size: tuple[int, int]
    pattern: PatternSpec
    config: IntrinsicsConfig
    frames: dict[int, npt.NDArray[np.uint8]] = field(default_factory=dict, repr=False)
    model_scores: dict[str, float] = field(default_factory=dict)
    model_choice: str = ""
    outlier_threshold_px: float = float("nan")

    @property
    def used(self) -> list[ViewRecord]:
        return [v for v in self.views if v.status == "used"]

    @property
    def rejected(self) -> list[ViewRecord]:
        return [v for v in self.views if v.status == "rejected"]

    def summary(self) -> str:
        """A short human report (what the CLI prints)."""
        c, s = self.camera, self.sigma
        errs = np.array([v.error_px for v in self.used])
        n_blur = sum(v.status == "blurred" for v in self.views)
        n_unsel = sum(v.status == "unselected" for v in self.views)
        lines = [
            f"frames read: {self.n_frames}, grid found: {self.n_found}, distinct views: {len(self.views)}",
            (
                f"views used: {len(self.used)}, rejected as outliers: {len(self.rejected)}, "
                f"blurred: {n_blur}, not selected (coverage): {n_unsel}"
            ),
            f"RMS reprojection error: {self.rms:.3f} px ({c.distortion_model}, {c.width}x{c.height})",
            (
                f"fx = {c.fx:.2f} ± {s['fx']:.2f}   fy = {c.fy:.2f} ± {s['fy']:.2f}   "
                f"cx = {c.cx:.2f} ± {s['cx']:.2f}   cy = {c.cy:.2f} ± {s['cy']:.2f}   (px, 1σ)"
            ),
            "D = [" + ", ".join(f"{d:.5f}" for d in c.D) + "]",
        ]
        if errs.size:
            worst = max(self.used, key=lambda v: v.error_px)
            lines.append(
                f"per-view RMS: median {np.median(errs):.3f} px, max {worst.error_px:.3f} px ({worst.name})"
            )
        n_out = sum(len(v.outlier_points) for v in self.used)
        if n_out:
            n_views = sum(bool(v.outlier_points) for v in self.used)
            lines.append(
                f"outlier points left out: {n_out} in {n_views} views (residual > "
                f"{self.outlier_threshold_px:.2f} px)"
            )
        if self.model_scores:
            tried = ", ".join(f"{k} {v:.4f} px" for k, v in self.model_scores.items())
            lines.append(f"distortion terms by held-out RMS ({tried}): {self.model_choice}")
        lines.extend(f"rejected {v.name}: {v.reason}" for v in self.rejected)
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON/YAML-able summary (numbers the report shows); NaN (not evaluated) becomes None."""
        c = self.camera
        return {
            "image_size": list(self.image_size),
            "pattern": {
                "kind": self.pattern.kind,
                "rows": self.pattern.rows,
                "cols": self.pattern.cols,
                "spacing": self.pattern.spacing,
            },
            "distortion_model": c.distortion_model,
            "K": c.K.tolist(),
            "D": c.D.tolist(),
            "rms_px": self.rms,
            "sigma": {k: _finite_or_none(v) for k, v in self.sigma.items()},
            "n_frames": self.n_frames,
            "n_found": self.n_found,
            "views": [
                {
                    "index": v.index,
                    "name": v.name,
                    "status": v.status,
                    "reason": v.reason,
                    "error_px": _finite_or_none(v.error_px),
                    "coverage": list(v.coverage),
                    "sharpness": _finite_or_none(v.sharpness),
                    "outlier_points": list(v.outlier_points),
                }
                for v in self.views
            ],
            "model_choice": self.model_choice,
            "heldout_rms_px": {k: _finite_or_none(v) for k, v in self.model_scores.items()},
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


# ---- coverage and selection ---------------------------------------------------------------------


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


# ---- solving --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Solution:
    K: Array
    D: Array
    rms: float
    per_view: Array
    sigma: dict[str, float]
    rvecs: list[Array]
    tvecs: list[Array]


def _solve(
    obj: Array,
    views: Sequence[Array],
    image_size: tuple[int, int],
    cfg: IntrinsicsConfig,
    model: DistortionModel,
    masks: Sequence[npt.NDArray[np.bool_]] | None = None,
    fix_k3: bool = False,
    fast: bool = False,
) -> _Solution:
    """Calibrate ``model`` from the views' points (only those in ``masks``, if given). ``fast`` (for the
    cross-validation folds): plain ``cv2.calibrateCamera`` to a relative change of 1e-9, no σ, no per-view
    errors."""
    sel = [np.ones(obj.shape[0], bool) for _ in views] if masks is None else list(masks)
    objs = [obj[m].astype(np.float32) for m in sel]
    imgs = [v[m].astype(np.float32).reshape(-1, 1, 2) for v, m in zip(views, sel, strict=True)]
    names = PARAM_NAMES[model]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        if model == "equidistant":
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            # cv2.fisheye wants float64 (1, N, 3) / (1, N, 2) arrays
            objs64 = [o.reshape(1, -1, 3).astype(np.float64) for o in objs]
            imgs64 = [v.reshape(1, -1, 2).astype(np.float64) for v in imgs]
            # initial K from a pinhole solve (OpenCV's default guess fails on narrow lenses)
            K_init = np.asarray(_cv.calibrateCamera(objs, imgs, image_size, None, None)[1], dtype=np.float64)
            flags |= cv2.fisheye.CALIB_USE_INTRINSIC_GUESS
            rms, K, D, rvecs, tvecs = _cv.fisheye.calibrate(
                objs64, imgs64, image_size, K_init, np.zeros(4), flags=flags, criteria=crit
            )
            per: list[float] = []
            for o, im, r, t in zip(objs64, imgs64, rvecs, tvecs, strict=True):
                pr, _ = cv2.fisheye.projectPoints(o, r, t, K, D)
                per.append(math.sqrt(float(np.mean(np.sum((pr - im).reshape(-1, 2) ** 2, axis=1)))))
            sigma = dict.fromkeys(names, float("nan"))
            return _Solution(
                np.asarray(K, float),
                np.asarray(D, float).ravel(),
                float(rms),
                np.array(per),
                sigma,
                [np.asarray(r, float).ravel() for r in rvecs],
                [np.asarray(t, float).ravel() for t in tvecs],
            )
        flags = 0
        K0 = np.eye(3)
        if cfg.fix_aspect_ratio:
            flags |= cv2.CALIB_FIX_ASPECT_RATIO
        if model == "rational_polynomial":
            flags |= cv2.CALIB_RATIONAL_MODEL
        elif fix_k3:
            flags |= cv2.CALIB_FIX_K3
        if fast:
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-9)
            rms, K, D, rvecs, tvecs = _cv.calibrateCamera(
                objs, imgs, image_size, K0, None, flags=flags, criteria=crit
            )
            n_coef = {"plumb_bob": 5, "rational_polynomial": 8}[model]
            return _Solution(
                np.asarray(K, float), np.asarray(D, float).ravel()[:n_coef], float(rms), np.zeros(0), {},
                [np.asarray(r, float).ravel() for r in rvecs], [np.asarray(t, float).ravel() for t in tvecs],
            )  # fmt: skip
        out = _cv.calibrateCameraExtended(objs, imgs, image_size, K0, None, flags=flags, criteria=crit)
    except cv2.error as err:
        raise CalibrationError(
            f"the solver failed on {len(views)} views ({str(err).strip().splitlines()[-1]}); "
            "record views with more tilt and distance variety"
        ) from err
    rms, K, D = float(out[0]), np.asarray(out[1], float), np.asarray(out[2], float).ravel()
    std = np.asarray(out[5], float).ravel()
    per_view = np.asarray(out[7], dtype=np.float64).ravel()
    sigma = {n: float(std[i]) if i < std.size else float("nan") for i, n in enumerate(names)}
    if cfg.fix_aspect_ratio:
        sigma["fx"] = sigma["fy"] * K[0, 0] / K[1, 1]
    n_coef = {"plumb_bob": 5, "rational_polynomial": 8}[model]
    rvecs = [np.asarray(r, float).ravel() for r in out[3]]
    tvecs = [np.asarray(t, float).ravel() for t in out[4]]
    return _Solution(K, D[:n_coef], rms, per_view, sigma, rvecs, tvecs)


def _project(obj: Array, rvec: Array, tvec: Array, K: Array, D: Array, model: str) -> Array:
    o = obj.astype(np.float64).reshape(-1, 1, 3)
    if model == "equidistant":
        pr, _ = cv2.fisheye.projectPoints(o.reshape(1, -1, 3), rvec, tvec, K, D.reshape(1, 4))
    else:
        pr, _ = cv2.projectPoints(o, rvec, tvec, K, D)
    return np.asarray(pr, np.float64).reshape(-1, 2)


def _pose(obj: Array, uv: Array, K: Array, D: Array, model: str) -> tuple[Array, Array] | None:
    """Pose of a view under a fixed model (``solvePnP`` + LM refinement), or None."""
    img = uv.astype(np.float64).reshape(-1, 1, 2)
    o = obj.astype(np.float64).reshape(-1, 1, 3)
    if model == "equidistant":
        und = cv2.fisheye.undistortPoints(img, K, D.reshape(1, 4))
        ok, r, t = cv2.solvePnP(o, und, np.eye(3), None)
    else:
        ok, r, t = cv2.solvePnP(o, img, K, D)
        if ok:
            r, t = cv2.solvePnPRefineLM(o, img, K, D, r, t)
    if not ok:
        return None
    return np.asarray(r, np.float64), np.asarray(t, np.float64)


def _view_error(obj: Array, uv: Array, K: Array, D: Array, model: str) -> float:
    """RMS reprojection error (px) of one view under a fixed model (pose by PnP)."""
    pose = _pose(obj, uv, K, D, model)
    if pose is None:
        return float("nan")
    pr = _project(obj, pose[0], pose[1], K, D, model)
    return math.sqrt(float(np.mean(np.sum((pr - uv) ** 2, axis=1))))


def point_threshold(residuals: Array, cfg: IntrinsicsConfig) -> float:
    """``max(min_outlier_px, point_outlier_sigma · median(residuals) / 1.1774)``, px (``residuals``: the
    lengths of the 2-D reprojection residuals of the inlier points)."""
    sigma = float(np.median(residuals)) / 1.1774
    return max(cfg.min_outlier_px, cfg.point_outlier_sigma * sigma)


@dataclass(frozen=True)
class View:
    """Input of :func:`calibrate_views`: a named set of detected points (N, 2) px, OpenCV order."""

    name: str
    uv: Array
    sharpness: float = float("nan")


# (model, k3 fixed, label), simplest first
_Candidate = tuple[DistortionModel, bool, str]


def _candidates(cfg: IntrinsicsConfig) -> list[_Candidate]:
    if cfg.distortion_model == "equidistant":
        return [("equidistant", False, "equidistant")]
    if cfg.distortion_model == "rational_polynomial":
        return [("rational_polynomial", False, "rational_polynomial")]
    out: list[_Candidate] = [("plumb_bob", False, "plumb_bob")]
    if cfg.select_distortion:
        out.insert(0, ("plumb_bob", True, "plumb_bob k3=0"))
    if cfg.distortion_model == "auto":
        out.append(("rational_polynomial", False, "rational_polynomial"))
    return out


def heldout_rms(
    obj: Array,
    views: Sequence[Array],
    masks: Sequence[npt.NDArray[np.bool_]],
    image_size: tuple[int, int],
    cfg: IntrinsicsConfig,
    model: DistortionModel,
    fix_k3: bool = False,
    folds: int = 5,
) -> float:
    """k-fold cross-validated reprojection RMS (px): view ``i`` is in fold ``i mod k``; each fold is
    calibrated from the others and its views are posed by ``solvePnP`` under that model; RMS over their
    ``masks`` points. ``inf`` if a fold cannot be calibrated."""
    n = len(views)
    k = max(2, min(folds, n))
    sq: list[Array] = []
    for f in range(k):
        train = [i for i in range(n) if i % k != f]
        try:
            sol = _solve(
                obj,
                [views[i] for i in train],
                image_size,
                cfg,
                model,
                [masks[i] for i in train],
                fix_k3,
                True,
            )
        except CalibrationError:
            return float("inf")
        for i in range(f, n, k):
            m = masks[i]
            pose = _pose(obj[m], views[i][m], sol.K, sol.D, model)
            if pose is None:
                return float("inf")
            pr = _project(obj[m], pose[0], pose[1], sol.K, sol.D, model)
            sq.append(np.sum((pr - views[i][m]) ** 2, axis=1))
    return math.sqrt(float(np.mean(np.concatenate(sq))))


def calibrate_views(
    views: Sequence[View],
    image_size: tuple[int, int],
    pattern: PatternSpec,
    config: IntrinsicsConfig | None = None,
    *,
    n_frames: int | None = None,
    n_found: int | None = None,
    camera_name: str = "camera",
) -> IntrinsicsResult:
    """Select, solve, reject outlier points (and wrong views), choose the distortion terms, solve again
    (steps 2–5 of the module docstring).

    Args:
        views: detected views (each ``uv`` (N, 2) px in the pattern's point order).
        image_size: ``(width, height)`` px.
        pattern: the grid (gives the object points, metres).
        config: settings.
        n_frames, n_found: for the report (default ``len(views)``).
    Raises:
        CalibrationError: fewer than ``min_views`` good views, or the solver fails.
    """
    cfg = config or IntrinsicsConfig()
    obj = pattern.object_points()
    n = len(views)
    for v in views:
        if v.uv.shape != (pattern.n_points, 2):
            raise InputError(f"view {v.name} has {v.uv.shape[0]} points, the pattern has {pattern.n_points}")
    cover = np.array([coverage_params(v.uv, pattern, image_size) for v in views]).reshape(-1, 4)
    status: list[ViewStatus] = ["used"] * n
    reason = [""] * n
    sharp = np.array([v.sharpness for v in views], dtype=np.float64)
    if np.isfinite(sharp).sum() >= 3:
        limit = cfg.blur_ratio * float(np.nanmedian(sharp))
        for i in range(n):
            if np.isfinite(sharp[i]) and sharp[i] < limit:
                status[i], reason[i] = "blurred", f"sharpness {sharp[i]:.3f} < {limit:.3f} (blurred)"
    good = [i for i in range(n) if status[i] == "used"]
    picked = set(np.asarray(good)[select_views(cover[good], cfg.max_views)].tolist()) if good else set()
    for i in good:
        if i not in picked:
            status[i], reason[i] = "unselected", "not needed for coverage (max_views reached)"
    used = sorted(picked)
    hint = "record more views of the whole board at different positions, distances and tilts"
    if len(used) < cfg.min_views:
        raise CalibrationError(
            f"only {len(used)} good views of the {pattern.cols}x{pattern.rows} {pattern.kind} pattern "
            f"(need at least {cfg.min_views}); {hint}"
        )
    # outliers are found with the full model of the family (cv2.fisheye diverges on a grossly wrong view:
    # plumb_bob for equidistant)
    reject_model: DistortionModel = (
        "rational_polynomial" if cfg.distortion_model == "rational_polynomial" else "plumb_bob"
    )
    masks = {i: np.ones(pattern.n_points, bool) for i in used}

    def solve(model: DistortionModel, fix_k3: bool = False, fast: bool = False) -> _Solution:
        uvs = [views[i].uv for i in used]
        return _solve(obj, uvs, image_size, cfg, model, [masks[i] for i in used], fix_k3, fast)

    sol = solve(reject_model, fast=True)  # the rejection rounds need no σ; the final solve gives it
    n_rejected, thr = 0, float("nan")
    for _ in range(pattern.n_points + cfg.max_rejections if cfg.max_rejections > 0 else 0):
        res = {
            i: np.linalg.norm(_project(obj, r, t, sol.K, sol.D, reject_model) - views[i].uv, axis=1)
            for i, r, t in zip(used, sol.rvecs, sol.tvecs, strict=True)
        }
        thr = point_threshold(np.concatenate([res[i][masks[i]] for i in used]), cfg)
        new = {i: res[i] <= thr for i in used}
        frac = {i: 1.0 - float(np.mean(new[i])) for i in used}
        worst = max(used, key=lambda i: (frac[i], float(np.sqrt(np.mean(res[i] ** 2)))))
        if frac[worst] > cfg.max_outlier_fraction and n_rejected < cfg.max_rejections:
            k_out = int(np.sum(~new[worst]))
            if len(used) - 1 < cfg.min_views:
                raise CalibrationError(
                    f"too many inconsistent views: rejecting {views[worst].name} ({k_out} of "
                    f"{pattern.n_points} points off by more than {thr:.2f} px) would leave fewer than "
                    f"{cfg.min_views}; {hint}"
                )
            used.remove(worst)
            masks.pop(worst)
            status[worst] = "rejected"
            reason[worst] = (
                f"{k_out} of {pattern.n_points} points off by more than {thr:.2f} px (5 sigma): "
                "a wrong detection (points out of order or a spurious blob)"
            )
            n_rejected += 1
        elif all(np.array_equal(new[i] & masks[i], masks[i]) for i in used):
            break  # no further point beyond the threshold
        else:
            masks = {i: masks[i] & new[i] for i in used}  # once out, a point stays out: this terminates
        sol = solve(reject_model, fast=True)
    candidates = _candidates(cfg)
    scores: dict[str, float] = {}
    choice = candidates[-1]
    if len(candidates) > 1 and len(used) >= 4:
        scores = {
            label: heldout_rms(
                obj,
                [views[i].uv for i in used],
                [masks[i] for i in used],
                image_size,
                cfg,
                model,
                fix_k3,
                cfg.select_folds,
            )
            for model, fix_k3, label in candidates
        }
        choice = candidates[0]
        for cand in candidates[1:]:
            if scores[cand[2]] < scores[choice[2]] * (1.0 - cfg.select_margin):
                choice = cand
    sol = solve(choice[0], choice[1])
    final_model = choice[0]
    errors = np.full(n, np.nan)
    errors[used] = sol.per_view
    for i in range(n):
        if status[i] == "rejected":
            errors[i] = _view_error(obj, views[i].uv, sol.K, sol.D, final_model)
    K = sol.K.copy()
    K[0, 1] = 0.0
    try:
        camera = CameraModel(image_size[0], image_size[1], K, final_model, sol.D, camera_name)
    except InputError as err:
        raise CalibrationError(f"the calibration is implausible ({err}); {hint}") from err
    records = [
        ViewRecord(
            index=i,
            name=views[i].name,
            status=status[i],
            reason=reason[i],
            error_px=float(errors[i]),
            coverage=(float(cover[i, 0]), float(cover[i, 1]), float(cover[i, 2]), float(cover[i, 3])),
            sharpness=float(sharp[i]),
            uv=views[i].uv,
            outlier_points=tuple(int(k) for k in np.flatnonzero(~masks[i])) if i in masks else (),
        )
        for i in range(n)
    ]
    return IntrinsicsResult(
        camera=camera,
        rms=sol.rms,
        sigma=sol.sigma,
        views=records,
        n_frames=n if n_frames is None else n_frames,
        n_found=n if n_found is None else n_found,
        image_size=image_size,
        pattern=pattern,
        config=cfg,
        model_scores=scores,
        model_choice=choice[2],
        outlier_threshold_px=thr,
    )


def calibrate_views_refined(
    views: Sequence[View],
    frames: Sequence[npt.ArrayLike],
    polarities: Sequence[str],
    image_size: tuple[int, int],
    pattern: PatternSpec,
    config: IntrinsicsConfig | None = None,
    **kwargs: Any,
) -> tuple[IntrinsicsResult, list[View]]:
    """:func:`calibrate_views`, then ``config.refine_rounds`` rounds of: measure the control points of every
    used view again on its fronto-parallel undistorted resampling under the current model and pose
    (:func:`lasertherm.calibration.control_points.refine_view`), calibrate again from the refined points.

    Args:
        views: detections; frames: the frame of each view (same order); polarities: ``hot``/``cold``/
            ``dark-light`` per view. Others: as :func:`calibrate_views` (``kwargs`` passed on).
    Returns:
        The last result and the views it was calibrated from (refined points for the used views).
    """
    from lasertherm.calibration.control_points import refine_view

    cfg = config or IntrinsicsConfig()
    res = calibrate_views(views, image_size, pattern, cfg, **kwargs)
    obj = pattern.object_points()
    current = list(views)
    for _ in range(cfg.refine_rounds):
        cam = res.camera
        nxt = list(views)
        for i, rec in enumerate(res.views):
            if rec.status != "used":
                continue
            pose = _pose(obj, current[i].uv, cam.K, cam.D, cam.distortion_model)
            if pose is None:
                continue
            uv = refine_view(
                frames[i], views[i].uv, pattern, cam.K, cam.D, pose[0], pose[1], polarities[i],
                fisheye=cam.distortion_model == "equidistant",
            )  # fmt: skip
            nxt[i] = View(views[i].name, uv, views[i].sharpness)
        current = nxt
        res = calibrate_views(current, image_size, pattern, cfg, **kwargs)
    return res, current


# ---- from frames --------------------------------------------------------------------------------


def _thumbnail(img8: npt.NDArray[np.uint8], max_side: int = 640) -> npt.NDArray[np.uint8]:
    longer = max(img8.shape[:2])
    if longer <= max_side:
        return img8
    f = max_side / longer
    return np.asarray(cv2.resize(img8, None, fx=f, fy=f, interpolation=cv2.INTER_AREA), dtype=np.uint8)


def calibrate_from_frames(
    frames: Iterable[tuple[str, npt.ArrayLike]],
    pattern: PatternSpec,
    config: IntrinsicsConfig | None = None,
    detector: DetectorConfig | None = None,
    *,
    keep_frames: bool = False,
    camera_name: str = "camera",
    on_frame: Callable[[int, bool], None] | None = None,
) -> IntrinsicsResult:
    """Detect the grid in a stream of frames and calibrate (the whole pipeline, module docstring).

    Args:
        frames: ``(name, pixels)`` pairs; pixels (H, W) or (H, W, 3): 8-/16-bit counts or °C floats.
            Consumed once, streaming: only distinct detections (and, with ``keep_frames``, their 8-bit
            thumbnails, longer side ≤ 640 px) are kept.
        pattern, config, detector: settings.
        keep_frames: keep thumbnails of the used and rejected views in ``result.frames``.
        on_frame: called after each frame with ``(frame_index, found)`` (progress display).
    Raises:
        InputError: frames of different sizes. DetectionError: the grid is never found.
        CalibrationError: too few good views.
    """
    cfg = config or IntrinsicsConfig()
    det_cfg = detector or DetectorConfig()
    size: tuple[int, int] | None = None
    first_name = ""
    kept: list[tuple[int, str, GridDetection, tuple[float, float, float, float]]] = []
    thumbs: dict[int, npt.NDArray[np.uint8]] = {}
    full: dict[int, npt.NDArray[np.uint8]] = {}  # 8-bit frames of the kept views, for the refinement
    n_frames = n_found = 0
    prefer: Any = None
    for idx, (name, pixels) in enumerate(frames):
        arr = np.asarray(pixels)
        n_frames += 1
        if arr.ndim not in (2, 3) or 0 in arr.shape[:2]:
            raise InputError(f"{name} is not an image (array of shape {arr.shape})")
        fsize = (int(arr.shape[1]), int(arr.shape[0]))
        if size is None:
            size, first_name = fsize, name
        elif fsize != size:
            raise InputError(
                f"{name} is {fsize[0]}x{fsize[1]} but {first_name} is {size[0]}x{size[1]}; "
                "calibrate one camera (one image size) at a time"
            )
        det = detect_grid(arr, pattern, det_cfg, prefer=prefer)
        if on_frame is not None:
            on_frame(idx, det is not None)
        if det is None:
            continue
        n_found += 1
        prefer = det.polarity if det.polarity in ("hot", "cold") else None
        cov = coverage_params(det.uv, pattern, size)
        dup = -1
        for k, (_, _, other, _) in enumerate(kept):
            shift = float(np.mean(np.linalg.norm(other.uv - det.uv, axis=1)))
            if shift < cfg.duplicate_fraction * det.spacing_px:
                dup = k
                break
        if dup >= 0:
            if det.sharpness <= kept[dup][2].sharpness:
                continue
            thumbs.pop(kept[dup][0], None)
            full.pop(kept[dup][0], None)
            kept[dup] = (idx, name, det, cov)
        else:
            kept.append((idx, name, det, cov))
        if keep_frames or cfg.refine_rounds > 0:
            img8 = normalize_frame(arr, det_cfg.low_percentile, det_cfg.high_percentile)
            if keep_frames:
                thumbs[idx] = _thumbnail(img8)
            if cfg.refine_rounds > 0:
                full[idx] = img8
    if size is None:
        raise InputError("no frames to calibrate from; check the source path or topic")
    if n_found == 0:
        raise DetectionError(
            f"the {pattern.cols}x{pattern.rows} {pattern.kind} pattern was not found in any of the "
            f"{n_frames} frames; check --pattern, --cols (points per row) and --rows (points per column), "
            "and that the whole board is in view"
        )
    kept.sort(key=lambda k: k[0])
    views = [View(name, det.uv, det.sharpness) for (_, name, det, _) in kept]
    if cfg.refine_rounds > 0:
        res, _ = calibrate_views_refined(
            views, [full[k[0]] for k in kept], [k[2].polarity for k in kept], size, pattern, cfg,
            n_frames=n_frames, n_found=n_found, camera_name=camera_name,
        )  # fmt: skip
    else:
        res = calibrate_views(
            views, size, pattern, cfg, n_frames=n_frames, n_found=n_found, camera_name=camera_name
        )
    # re-index records by frame number; keep thumbnails of used/rejected views only
    records = [replace(r, index=kept[r.index][0]) for r in res.views]
    frames_out = {
        r.index: thumbs[r.index] for r in records if r.status in ("used", "rejected") and r.index in thumbs
    }
    return IntrinsicsResult(
        camera=res.camera,
        rms=res.rms,
        sigma=res.sigma,
        views=records,
        n_frames=n_frames,
        n_found=n_found,
        image_size=size,
        pattern=pattern,
        config=cfg,
        frames=frames_out,
        model_scores=res.model_scores,
        model_choice=res.model_choice,
        outlier_threshold_px=res.outlier_threshold_px,
    )
