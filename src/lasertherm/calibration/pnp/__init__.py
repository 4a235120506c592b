"""Extrinsic calibration from point pairs: laser points ↔ camera pixels (perspective-n-point).

The paper's last step (§3.3.3): laser 3D points ``p_laser`` (metres, laser frame; a 2D scanner gives
``z = 0``) and the pixels ``uv`` where the same physical points appear in the camera image give
``T_camera_laser`` with

    uv = π(K, D, R p_laser + t),      T_camera_laser = [R | t],  R = Rodrigues(rvec).

Hand-picked pairs of a 2D scanner are a hard PnP: all laser points lie in the scan plane, a few cm from the
camera centre, so the image points crowd into a few rows, often nearly on one line; clicks carry 2–13 px of
noise and the odd gross mistake. RANSAC over minimal P3P/EPnP sets with a fixed pixel threshold is fragile
there (it drops good pairs or finds no model). :func:`solve_pnp` therefore works in these steps:

1. :func:`validate_pairs` — shapes, finite values, at least :data:`MIN_PAIRS`, not all one point or one line,
   and units: laser points whose median range exceeds ``max_range_m`` (100 m) are refused as millimetres
   (or centimetres) with the factor to divide by; pixels that all lie within ±2 of the origin are refused as
   normalised coordinates.
2. :func:`start_pose` — all-points starts in normalised coordinates: IPPE (``cv2.solvePnPGeneric``, both
   solutions of the planar ambiguity — the homography's two signs of the plane normal) when the laser
   points are coplanar, SQPnP, OpenCV's iterative solver (homography or DLT start), the caller's guess. Each
   is refined robustly (step 3) and the one with the smallest median pixel error wins (least median of
   squares: no threshold). Only when it does not explain most pairs (fewer than ``ransac_below`` of them
   inliers) is a RANSAC over minimal sets (4 points, IPPE; 6 points, SQPnP, if not coplanar) tried, scored
   by the median error again; the better of the two is kept.
3. :func:`refine_robust` — iteratively reweighted Levenberg–Marquardt on the pixel residuals through the
   full camera model with Cauchy weights ``1 / (1 + (e / (c σ))²)``, ``c = 2.385``; the scale ``σ`` (pixels,
   per axis) comes from the residuals: ``σ² = median(q) / (2 ln 2)`` with the leverage-corrected squared
   residual ``q_i = r_iᵀ (I − H_ii)⁻¹ r_i`` (``H_ii`` the pair's 2×2 block of the hat matrix
   ``J (JᵀJ)⁻¹ Jᵀ``).
4. :func:`find_outliers` — a pair is an outlier when ``q_i / σ²`` exceeds ``k²``, ``k = max(min_outlier_k,
   sqrt(2 F⁻¹(1 − α/N; 2, ν)))`` (``min_outlier_k`` = 10, α = 0.001 per set of N pairs, ν = the scale's
   effective degrees of freedom), or when its error exceeds ``outlier_px`` if that is given. Hand-picked
   clicks have heavier tails than Gaussian noise, and every good pair dropped moves the pose away from the
   least-squares answer over all pairs, so only gross mistakes go: 10 σ is 14–92 px for 2–13 px RMS.
   Then plain least squares (LM) over the inliers; the decision is repeated on the new fit (excluded pairs
   judged by their prediction variance ``(I + H_ii)``; the scale now the larger of the median-based one and
   the inliers' RMS) until it no longer changes. With no outliers the result is the least-squares optimum
   over all pairs.
5. :func:`pose_covariance` — the covariance of the left perturbation ``(δω, δt)`` (rotation about the camera
   axes, translation in the camera frame; as the target method reports it) ``Σ = s² (JᵀJ)⁻¹`` with
   ``s² = Σ r² / (2 n_inliers − 6)``; and the (linearised) leave-one-out error of every pair, ``|(I − H_ii)⁻¹
   r_i|`` for inliers (the error it would have if the pose were fitted without it) and ``|r_i|`` for
   outliers.

Refused (:class:`CalibrationError`, the message names the suspect input and the worst pairs): fewer than
``min_inlier_fraction`` of the pairs agree with one pose; a residual RMSE over the inliers implausible for
the image (above ``max_rmse_fraction`` = 3 % of its diagonal: a wrong camera file, swapped columns, pairs
that do not correspond); an undetermined pose (σ above ``max_sigma_deg`` / ``max_sigma_m``); inliers behind
the camera; a camera farther than ``max_offset_m`` from the laser.

Pixels are raw (distorted) image coordinates, unless ``undistorted=True`` (then they are pixels of the ideal
pinhole camera with the same ``K``). Every step is invariant to the image scale: the same pairs with pixels,
``K`` and image size scaled by 4 give the same pose.

This module is pure: numpy, SciPy, OpenCV, no file IO.

Modules (the steps): :mod:`.problem` (settings, result, model), :mod:`.validate` (1), :mod:`.start` (2),
:mod:`.refine` (3–4), :mod:`.covariance` (5), :mod:`.solve` (:func:`solve_pnp`). The public names are
importable from this package.
"""

from __future__ import annotations

from lasertherm.calibration.pnp.covariance import pose_covariance
from lasertherm.calibration.pnp.problem import (
    MIN_PAIRS,
    PnPConfig,
    PnPProblem,
    PnPResult,
    as_points_laser,
    perturb,
    project_pixels,
)
from lasertherm.calibration.pnp.refine import find_outliers, outlier_k2, refine_robust
from lasertherm.calibration.pnp.solve import solve_pnp
from lasertherm.calibration.pnp.start import initial_poses, ransac_pose, start_pose
from lasertherm.calibration.pnp.validate import validate_pairs

__all__ = [
    "MIN_PAIRS",
    "PnPConfig",
    "PnPProblem",
    "PnPResult",
    "as_points_laser",
    "find_outliers",
    "initial_poses",
    "outlier_k2",
    "perturb",
    "pose_covariance",
    "project_pixels",
    "ransac_pose",
    "refine_robust",
    "solve_pnp",
    "start_pose",
    "validate_pairs",
]
