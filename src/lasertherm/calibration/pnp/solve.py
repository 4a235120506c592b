"""The whole PnP solve (:func:`solve_pnp`): validate, start, refine, covariance, and the refusals."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.pnp.covariance import pose_covariance
from lasertherm.calibration.pnp.problem import MIN_PAIRS, PnPConfig, PnPProblem, PnPResult, project_pixels
from lasertherm.calibration.pnp.refine import find_outliers
from lasertherm.calibration.pnp.start import start_pose
from lasertherm.calibration.pnp.validate import validate_pairs
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def _rows(idx: npt.NDArray[np.intp], e: Array, limit: int = 5) -> str:
    worst = idx[np.argsort(-e[idx], kind="stable")][:limit]
    return ", ".join(
        f"{i + 1} ({e[i]:.3g} px)" if np.isfinite(e[i]) else f"{i + 1} (behind the camera)" for i in worst
    )


def solve_pnp(
    p_laser: npt.ArrayLike,
    uv: npt.ArrayLike,
    camera: CameraModel,
    *,
    undistorted: bool = False,
    config: PnPConfig | None = None,
    T_camera_laser_guess: RigidTransform | None = None,
) -> PnPResult:
    """``T_camera_laser`` from laser points and their pixels, robust to outlier pairs (module docstring).

    Args:
        p_laser: (N, 3) or (N, 2) laser points, metres, laser frame (``z = 0`` if 2 columns).
        uv: (N, 2) pixels ``(u, v)`` of the same points: raw distorted image pixels, or ideal pinhole pixels
            if ``undistorted``.
        camera: the camera model (plumb_bob, rational_polynomial or equidistant).
        undistorted: the pixels are already undistorted (pinhole with ``camera.K``).
        config: outlier and refusal settings.
        T_camera_laser_guess: optional initial pose (one more start).
    Returns:
        A :class:`PnPResult`.
    Raises:
        InputError: shapes wrong, fewer than :data:`MIN_PAIRS` pairs, non-finite values, wrong units.
        CalibrationError: too few pairs agree with one pose; residuals implausible for the image; degenerate
            geometry (the laser points all one point or on one line, or a σ above ``max_sigma_deg`` /
            ``max_sigma_m``); an implausible mount.
    """
    cfg = config or PnPConfig()
    problem = validate_pairs(p_laser, uv, camera, undistorted, cfg)  # 1. validate
    start, T0, _ = start_pose(problem, cfg, T_camera_laser_guess)  # 2. start
    T, inl, sigma_px, thr = find_outliers(problem, T0, cfg)  # 3.-4. refine, outliers
    err = problem.errors(T)
    rmse = _refuse_bad_fit(problem, camera, cfg, T, inl=inl, err=err, sigma_px=sigma_px, thr=thr)
    cov, loo = pose_covariance(problem, T, inl)  # 5. covariance
    sigma = _refuse_undetermined(cov, cfg)
    return PnPResult(
        T_camera_laser=T,
        errors_px=err,
        inliers=np.asarray(inl, dtype=np.bool_),
        rmse_px=rmse,
        covariance=cov,
        sigma=sigma,
        uv_projected=project_pixels(camera, T, problem.P, undistorted),
        sigma_px=float(sigma_px),
        threshold_px=float(thr),
        loo_errors_px=loo,
        start=start,
    )


def _refuse_bad_fit(
    problem: PnPProblem,
    camera: CameraModel,
    cfg: PnPConfig,
    T: RigidTransform,
    *,
    inl: BoolArray,
    err: Array,
    sigma_px: float,
    thr: float,
) -> float:
    """The inliers' RMSE (px) of the refined pose, or :class:`CalibrationError` when the pairs do not agree
    with one pose (RMSE or scale implausible for the image; too few inliers), inliers lie behind the camera
    or the camera is implausibly far from the laser."""
    n = problem.n
    n_in = int(np.count_nonzero(inl))
    out_idx = np.flatnonzero(~inl)
    rmse = float(np.sqrt(np.mean(err[inl] ** 2))) if n_in else float("inf")
    limit = cfg.max_rmse_fraction * problem.diagonal_px
    if not (rmse <= limit and (not math.isfinite(sigma_px) or sigma_px <= limit)):
        what = (
            f"reprojection RMSE {rmse:.3g} px is"
            if math.isfinite(rmse)
            else "it puts pairs behind the camera,"
        )
        raise CalibrationError(
            f"the pairs do not agree with one pose: {what} implausible for a {camera.width}x{camera.height} "
            f"image (limit {limit:.3g} px, {cfg.max_rmse_fraction:.0%} of its diagonal); worst rows "
            f"{_rows(np.arange(n), err)}; check the camera file, the u, v columns and that each row pairs "
            "the same physical point"
        )
    if n_in < max(cfg.min_inliers, MIN_PAIRS) or n_in < cfg.min_inlier_fraction * n:
        raise CalibrationError(
            f"only {n_in} of {n} point pairs ({n_in / n:.0%}) agree with one pose (errors within "
            f"{thr:.3g} px); the others (rows {_rows(out_idx, err)}) disagree: with this many, the camera "
            "file (intrinsics, distortion, image size) or the pairs are wrong — check them"
        )
    if not np.all(T.apply(problem.P[inl])[:, 2] > 0):
        raise CalibrationError("the pose puts inlier points behind the camera; check the point pairs")
    offset = float(np.linalg.norm(T.inverse().t))
    if offset > cfg.max_offset_m:
        raise CalibrationError(
            f"the pose puts the camera {offset:.3g} m from the laser (limit {cfg.max_offset_m:g} m): check "
            "the units (laser metres, pixels) and the pairs"
        )
    return rmse


def _refuse_undetermined(cov: Array, cfg: PnPConfig) -> Array:
    """σ (6,) of ``(δω [rad], δt [m])`` from the covariance, or :class:`CalibrationError` when the pose is
    undetermined (σ above ``max_sigma_deg`` / ``max_sigma_m``, or not finite)."""
    sigma = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    s_rot = float(np.rad2deg(np.max(sigma[:3])))
    s_trans = float(np.max(sigma[3:]))
    if (
        not (np.isfinite(s_rot) and np.isfinite(s_trans))
        or s_rot > cfg.max_sigma_deg
        or s_trans > cfg.max_sigma_m
    ):
        raise CalibrationError(
            f"degenerate geometry: the pairs leave the pose undetermined (σ rotation {s_rot:.3g}°, "
            f"translation {1000 * s_trans:.3g} mm); spread the laser points in range and across the image"
        )
    return sigma
