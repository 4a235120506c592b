"""Settings of the intrinsic calibration (:class:`IntrinsicsConfig`) and the distortion parameters' names."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from lasertherm.errors import InputError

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
