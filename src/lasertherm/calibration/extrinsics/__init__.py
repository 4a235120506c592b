"""Laser–thermal extrinsic calibration with the V target (issue 6, paper §3.3, after Dong & Isler 2016).

Unknowns: ``T_camera_laser`` and, for every still pose ``k``, ``T_camera_target_k``. Observations per pose
(:class:`PoseData`): the two wings of the V in the (averaged) scan, their outer end points, and the sub-pixel
edge points of the target's four outline sides in the (averaged) thermal image.

1. Initial estimate (closed form per pose, consensus over poses): for every image pose hypothesis (PnP of the
   outline corners: labellings × fold flips, :func:`thermal_target.pose_candidates`) and every wing→triangle
   assignment, the scan's apex and end points are placed on the hinge and on the outer edges by their mutual
   distances (three unknown edge parameters), which gives ``T_target_laser`` by Kabsch and so a candidate
   ``T_camera_laser = T_camera_target T_target_laser``. The candidate agreed on by most poses wins (this also
   resolves the half-turn ambiguity with the laser and the image together); its agreeing candidates are
   averaged. Per pose, the hypothesis that fits best with it (the target pose refined with the extrinsic
   held fixed) is kept. A rival cluster agreed on by almost as many poses is solved too; if it fits about
   as well, the recording is refused as ambiguous (all poses at one tilt).
2. One joint robust nonlinear least squares (``scipy.optimize.least_squares``, soft-L1) over
   ``T_camera_laser`` and all ``T_camera_target_k`` (bundle-adjustment style), every residual divided by its
   noise:

   - laser point to its triangle's plane: ``(n_c · (R_cl p + t_cl) - d_c) / σ_wing`` (σ from the wing's fit);
   - scan end point to the triangle's outer edge, along the scan line: the offset ``s`` from the observed end
     to where the scan line crosses the edge, ``/ σ_end`` (one beam's footprint, uniform: ``/√12``);
   - image edge point to the projected outline edge: ``f · (l · (x, y, 1)) / |l_xy| / σ_edge`` with
     ``l = A_c × B_c`` (undistorted normalised coordinates, f = fx).

   Poses whose normalised RMS residual is far above the others are dropped and the problem is solved again.
3. Covariance ``(JᵀJ)⁻¹ · max(1, χ²/dof)`` at the solution (plain residuals, grouped central differences).
   ``T_camera_laser`` is perturbed on the left, ``R = exp([δω]×) R₀``, ``t = t₀ + δt``: the σ of the rotation
   is about the camera's axes (degrees), of the translation along them (mm). A set of poses whose σ exceeds
   the limits is refused with the motion that is missing (eigenvector of the marginal covariance).
   :func:`cramer_rao_bound` evaluates the same information at the truth.

Modules (in the order of the method): :mod:`.data` (settings, per-pose features, result),
:mod:`.model` (the residuals of the joint problem), :mod:`.start` (step 1), :mod:`.joint` (step 2),
:mod:`.check` (step 3: covariance, degeneracy and model check, Cramér–Rao bound), :mod:`.solve` (the
method on a recording). The public names are importable from this package.
"""

from __future__ import annotations

import warnings
from typing import Any

from lasertherm.calibration.extrinsics.check import cramer_rao_bound, degeneracy_check, honest_covariance
from lasertherm.calibration.extrinsics.data import ExtrinsicsConfig, ExtrinsicsResult, PoseData
from lasertherm.calibration.extrinsics.model import keep_plate_points, plate_point_mask
from lasertherm.calibration.extrinsics.solve import (
    calibrate_extrinsics_from_target,
    extract_pose,
    match_truth_poses,
    solve_extrinsics,
)
from lasertherm.calibration.extrinsics.start import choose_hypotheses, initial_estimate, initial_estimates

__all__ = [
    "ExtrinsicsConfig",
    "ExtrinsicsResult",
    "PoseData",
    "calibrate_extrinsics_from_target",
    "choose_hypotheses",
    "cramer_rao_bound",
    "degeneracy_check",
    "extract_pose",
    "honest_covariance",
    "initial_estimate",
    "initial_estimates",
    "keep_plate_points",
    "match_truth_poses",
    "plate_point_mask",
    "solve_extrinsics",
]


#: Deprecated names of this package: old name -> new name.
_DEPRECATED = {"calibrate_target": "calibrate_extrinsics_from_target"}


def __getattr__(name: str) -> Any:
    """``calibrate_target``: deprecated alias of :func:`calibrate_extrinsics_from_target` (it computes
    ``T_camera_laser`` by the target method, not a target); warns when the name is looked up."""
    if name in _DEPRECATED:
        new = _DEPRECATED[name]
        warnings.warn(
            f"lasertherm.calibration.extrinsics.{name} is deprecated: use {new} (same arguments)",
            DeprecationWarning,
            stacklevel=2,
        )
        return globals()[new]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
