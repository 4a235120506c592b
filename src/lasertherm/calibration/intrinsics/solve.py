"""Step 4 of the intrinsic calibration: one solve, projections and the point outlier threshold.

:func:`_solve` runs ``cv2.calibrateCameraExtended`` (or ``cv2.fisheye.calibrate``) on the views' object
points (N, 3) metres, grid frame, and image points (N, 2) px; residuals per view, σ of every parameter.
:func:`point_threshold`: ``max(min_outlier_px, point_outlier_sigma · σ)`` with
``σ = median(|r|) / 1.1774``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.intrinsics.config import PARAM_NAMES, IntrinsicsConfig
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import DistortionModel

Array = npt.NDArray[np.float64]
_cv: Any = cv2  # OpenCV's stubs are strict about array dtypes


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
