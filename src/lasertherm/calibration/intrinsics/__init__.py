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

Modules: :mod:`.config`, :mod:`.result`, :mod:`.frames` (steps 1–2, the whole pipeline),
:mod:`.selection` (3), :mod:`.solve` (4: one solve), :mod:`.models` (4–5: outliers, model selection). The
public names are importable from this package.
"""

from __future__ import annotations

from lasertherm.calibration.intrinsics.config import PARAM_NAMES, IntrinsicsConfig, ModelChoice, ViewStatus
from lasertherm.calibration.intrinsics.frames import calibrate_from_frames
from lasertherm.calibration.intrinsics.models import (
    View,
    calibrate_views,
    calibrate_views_refined,
    heldout_rms,
)
from lasertherm.calibration.intrinsics.result import IntrinsicsResult, ViewRecord
from lasertherm.calibration.intrinsics.selection import coverage_params, select_views
from lasertherm.calibration.intrinsics.solve import point_threshold

__all__ = [
    "PARAM_NAMES",
    "IntrinsicsConfig",
    "IntrinsicsResult",
    "ModelChoice",
    "View",
    "ViewRecord",
    "ViewStatus",
    "calibrate_from_frames",
    "calibrate_views",
    "calibrate_views_refined",
    "coverage_params",
    "heldout_rms",
    "point_threshold",
    "select_views",
]
