"""Extrinsic calibration from point pairs: laser points ↔ camera pixels (perspective-n-point).

The paper's last step (§3.3.3): laser 3D points ``p_laser`` (metres, laser frame; a 2D scanner gives
``z = 0``) and the pixels ``uv_camera`` where the same physical points appear in the camera image go into
OpenCV's ``solvePnP``; the result is ``T_camera_laser`` with

    uv = π(K, D, R p_laser + t),      T_camera_laser = [R | t],  R = Rodrigues(rvec).

:func:`solve_pnp` does this robustly:

1. Pixels: raw (distorted) image coordinates, unless ``undistorted=True`` (then they are pixels of the
   ideal pinhole camera with the same ``K`` and no distortion). For ``plumb_bob`` / ``rational_polynomial``
   the camera's ``K`` and ``D`` go to OpenCV directly. For ``equidistant`` (fisheye) the pixels are first
   undistorted to normalised coordinates ``(X/Z, Y/Z)`` with ``cv2.fisheye.undistortPoints`` and PnP runs with
   ``K = I`` and no distortion (the RANSAC threshold is scaled by ``1 / fx`` accordingly).
2. ``cv2.solvePnPRansac`` (threshold ``ransac_px``) rejects outlier pairs; if it cannot find a model (e.g.
   very few pairs) the plain ``cv2.solvePnP`` over all pairs is used and the outliers are judged afterwards.
3. ``cv2.solvePnPRefineLM`` on the inliers; inliers are re-evaluated once against the refined pose.
4. Per-pair reprojection errors in pixels (through the full camera model), RMSE over the inliers, and the
   covariance of the left perturbation ``(δω, δt)`` (rotation about the camera axes, translation in the
   camera frame; as the target method reports it) from the Jacobian of the pixel residuals at the
   solution: ``Σ = s² (JᵀJ)⁻¹`` with ``s² = Σ r² / (2 n_inliers − 6)``.

This module is pure: numpy, OpenCV, no file IO.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Fewest pairs :func:`solve_pnp` accepts (a pose has 6 parameters, each pair gives 2 equations; with 3
#: the problem has up to 4 solutions).
MIN_PAIRS = 4


@dataclass(frozen=True)
class PnPConfig:
    """Settings of :func:`solve_pnp`.

    Attributes:
        ransac_px: RANSAC inlier threshold, pixels (reprojection error).
        ransac_iterations: RANSAC iterations.
        confidence: RANSAC confidence.
        refine: run ``cv2.solvePnPRefineLM`` on the inliers.
        min_inliers: fewest inliers accepted (at least :data:`MIN_PAIRS`).
        min_off_line: laser points whose RMS distance from their best-fit line is below this fraction of
            their RMS spread along it are refused as collinear (degenerate).
        max_sigma_deg, max_sigma_m: a solution whose largest rotation / translation σ exceeds these is
            refused as degenerate geometry.
        min_inlier_fraction: a pose that fewer than this fraction of the pairs agree with is refused: when
            most pairs disagree the camera model or the pairs are wrong, and the inliers' σ would hide it.
    """

    ransac_px: float = 3.0
    ransac_iterations: int = 2000
    confidence: float = 0.999
    refine: bool = True
    min_inliers: int = MIN_PAIRS
    min_off_line: float = 0.005
    max_sigma_deg: float = 5.0
    max_sigma_m: float = 0.5
    min_inlier_fraction: float = 0.6


@dataclass(frozen=True)
class PnPResult:
    """The pose found by :func:`solve_pnp`.

    Attributes:
        T_camera_laser: the transform ``p_camera = T_camera_laser @ p_laser``.
        errors_px: (N,) reprojection error of every pair, pixels (in the image the pixels were given in).
        inliers: (N,) mask of the pairs used in the final fit.
        rmse_px: RMS reprojection error over the inliers, pixels.
        covariance: (6, 6) covariance of the left perturbation ``(δω, δt)`` of the result (:func:`perturb`:
            rotation about the camera axes in radians, translation in the camera frame in metres).
        sigma: (6,) standard deviations ``sqrt(diag(covariance))``: rotation (rad), translation (m).
        uv_projected: (N, 2) the laser points projected with the result (same pixel space as the input).
    """

    T_camera_laser: RigidTransform
    errors_px: Array
    inliers: BoolArray
    rmse_px: float
    covariance: Array
    sigma: Array
    uv_projected: Array

    @property
    def n_pairs(self) -> int:
        return int(self.errors_px.size)

    @property
    def n_inliers(self) -> int:
        return int(np.count_nonzero(self.inliers))

    @property
    def sigma_deg_mm(self) -> Array:
        """(6,) :attr:`sigma` in degrees (rotation about the camera axes) and millimetres."""
        return np.concatenate([np.rad2deg(self.sigma[:3]), 1000.0 * self.sigma[3:]])

    @property
    def sigma_rotation_deg(self) -> float:
        """Root-sum-square of the rotation standard deviations, degrees (a scalar rotation uncertainty)."""
        return float(np.rad2deg(np.sqrt(np.sum(self.sigma[:3] ** 2))))

    @property
    def sigma_translation_m(self) -> float:
        """Root-sum-square of the translation standard deviations, metres."""
        return float(np.sqrt(np.sum(self.sigma[3:] ** 2)))


def as_points_laser(p_laser: npt.ArrayLike) -> Array:
    """(N, 2) ``(x, y)`` or (N, 3) ``(x, y, z)`` laser points -> (N, 3) float64 (``z = 0`` if absent)."""
    p = np.asarray(p_laser, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise InputError(f"laser points must have shape (N, 2) or (N, 3), got {p.shape}")
    if p.shape[1] == 2:
        p = np.concatenate([p, np.zeros((p.shape[0], 1))], axis=1)
    return p


def project_pixels(
    camera: CameraModel, T_camera_laser: RigidTransform, p_laser: Array, undistorted: bool = False
) -> Array:
    """(N, 2) pixels of laser points: raw (distorted) image pixels, or ideal pinhole pixels if
    ``undistorted`` (``u = fx X/Z + cx``); NaN behind the camera."""
    p_camera = T_camera_laser.apply(p_laser)
    if not undistorted:
        uv, _ = camera.project(p_camera)
        return uv
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(p_camera[:, 2] > 1e-9, p_camera[:, 2], np.nan)
        xy = p_camera[:, :2] / z[:, None]
    return np.stack([camera.fx * xy[:, 0] + camera.cx, camera.fy * xy[:, 1] + camera.cy], axis=1)


def _opencv_problem(camera: CameraModel, uv: Array, undistorted: bool) -> tuple[Array, Array, Array, float]:
    """Image points, K, D for OpenCV's PnP, and the factor from pixels to those points' units."""
    if undistorted:
        return uv, np.array(camera.K, dtype=np.float64), np.zeros(5), 1.0
    if camera.distortion_model == "equidistant":
        xy = camera.undistort_pixels(uv)
        return xy, np.eye(3), np.zeros(5), 1.0 / camera.fx
    return uv, np.array(camera.K, dtype=np.float64), camera.D.copy(), 1.0


def perturb(T: RigidTransform, x: Array) -> RigidTransform:
    """Left perturbation ``(exp([x[:3]]×) R, t + x[3:])``: rotation about the camera axes (rad), then a
    translation in the camera frame (m) — the parametrisation of :attr:`PnPResult.covariance`."""
    return RigidTransform(Rotation.from_rotvec(x[:3]).as_matrix() @ T.R, T.t + x[3:])


def _jacobian(
    camera: CameraModel, T: RigidTransform, p_laser: Array, undistorted: bool, step: float = 1e-7
) -> Array:
    """(2N, 6) derivative of the projected pixels by the left perturbation ``(δω, δt)`` (central
    differences)."""
    cols = []
    for k in range(6):
        dp = np.zeros(6)
        dp[k] = step
        up = project_pixels(camera, perturb(T, dp), p_laser, undistorted)
        dn = project_pixels(camera, perturb(T, -dp), p_laser, undistorted)
        cols.append(((up - dn) / (2 * step)).ravel())
    return np.stack(cols, axis=1)


def _refine_pixels(camera: CameraModel, rvec: Array, tvec: Array, P: Array, UV: Array) -> tuple[Array, Array]:
    """Levenberg–Marquardt on the pixel residuals through the full camera model (used for fisheye, whose
    OpenCV refinement ran on normalised coordinates)."""

    def fun(x: Array) -> Array:
        uvp = project_pixels(camera, RigidTransform.from_rvec_tvec(x[:3], x[3:]), P)
        return np.asarray(np.nan_to_num(uvp - UV, nan=1e6).ravel(), dtype=np.float64)

    sol = least_squares(fun, np.concatenate([rvec, tvec]), method="lm", x_scale="jac")
    return np.asarray(sol.x[:3], dtype=np.float64), np.asarray(sol.x[3:], dtype=np.float64)


def _check_spread(P: Array, cfg: PnPConfig) -> None:
    """Refuse laser points that are (nearly) all one point or all on one line: the rotation about that line
    is then undetermined. Raises :class:`CalibrationError`."""
    c = P - P.mean(axis=0)
    sv = np.linalg.svd(c, compute_uv=False)
    extent = float(sv[0]) / np.sqrt(P.shape[0])
    if extent < 1e-6:
        raise CalibrationError(
            "degenerate geometry: all laser points are the same point; use pairs of distinct points"
        )
    off_line = float(sv[1]) / np.sqrt(P.shape[0])
    if off_line < cfg.min_off_line * extent:
        raise CalibrationError(
            f"degenerate geometry: the laser points lie on one line (RMS {1000 * off_line:.2g} mm off it "
            f"over {extent:.2g} m); add points off that line (other ranges and bearings)"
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
    """``T_camera_laser`` from laser points and their pixels, robust to outlier pairs.

    Args:
        p_laser: (N, 3) or (N, 2) laser points, metres, laser frame (``z = 0`` if 2 columns).
        uv: (N, 2) pixels ``(u, v)`` of the same points: raw distorted image pixels, or ideal pinhole pixels
            if ``undistorted``.
        camera: the camera model (plumb_bob, rational_polynomial or equidistant).
        undistorted: the pixels are already undistorted (pinhole with ``camera.K``).
        config: RANSAC and refinement settings.
        T_camera_laser_guess: optional initial pose (used by the refinement if RANSAC fails and for the
            all-pairs fallback).
    Returns:
        A :class:`PnPResult`.
    Raises:
        InputError: shapes wrong, fewer than :data:`MIN_PAIRS` pairs, non-finite values.
        CalibrationError: no pose explains enough pairs; degenerate geometry (the laser points all one point
            or on one line, or a solution whose σ exceeds ``max_sigma_deg`` / ``max_sigma_m``).
    """
    cfg = config or PnPConfig()
    # contiguous copies: OpenCV's fisheye bindings misread strided arrays (e.g. columns of a CSV table)
    P = np.ascontiguousarray(as_points_laser(p_laser))
    UV = np.ascontiguousarray(uv, dtype=np.float64)
    if UV.ndim != 2 or UV.shape[1] != 2 or UV.shape[0] != P.shape[0]:
        raise InputError(f"need one (u, v) pixel per laser point: {P.shape[0]} points, pixels {UV.shape}")
    if P.shape[0] < MIN_PAIRS:
        raise InputError(
            f"solve-pnp needs at least {MIN_PAIRS} point pairs, got {P.shape[0]}; add more pairs"
        )
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(UV))):
        raise InputError("point pairs contain NaN or Inf; remove those rows")
    _check_spread(P, cfg)
    img, K, D, scale = _opencv_problem(camera, UV, undistorted)
    obj = P.reshape(-1, 1, 3)
    imgp = img.reshape(-1, 1, 2)
    n = P.shape[0]
    rvec: Array | None = None
    tvec: Array | None = None
    if n >= 5:
        try:
            ok, r0, t0, inl = cv2.solvePnPRansac(
                obj,
                imgp,
                K,
                D,
                iterationsCount=cfg.ransac_iterations,
                reprojectionError=cfg.ransac_px * scale,
                confidence=cfg.confidence,
                flags=cv2.SOLVEPNP_ITERATIVE,
            )
        except cv2.error:
            ok = False
        if ok and inl is not None and len(inl) >= MIN_PAIRS:
            rvec, tvec = np.asarray(r0, np.float64).ravel(), np.asarray(t0, np.float64).ravel()
    if rvec is None or tvec is None:
        try:
            if T_camera_laser_guess is not None:
                r_g, t_g = T_camera_laser_guess.as_rvec_tvec()
                ok, r0, t0 = cv2.solvePnP(
                    obj,
                    imgp,
                    K,
                    D,
                    r_g.reshape(3, 1).copy(),
                    t_g.reshape(3, 1).copy(),
                    useExtrinsicGuess=True,
                    flags=cv2.SOLVEPNP_ITERATIVE,
                )
            else:
                ok, r0, t0 = cv2.solvePnP(obj, imgp, K, D, flags=cv2.SOLVEPNP_ITERATIVE)
        except cv2.error as err:
            raise CalibrationError(
                "solvePnP failed on these point pairs; check that pixels and laser points correspond"
            ) from err
        if not ok:
            raise CalibrationError("solvePnP found no pose; check that pixels and laser points correspond")
        rvec, tvec = np.asarray(r0, np.float64).ravel(), np.asarray(t0, np.float64).ravel()

    def errors(r: Array, t: Array) -> Array:
        uvp = project_pixels(camera, RigidTransform.from_rvec_tvec(r, t), P, undistorted)
        e = np.linalg.norm(uvp - UV, axis=1)
        return np.asarray(np.where(np.isfinite(e), e, np.inf), dtype=np.float64)

    inliers = errors(rvec, tvec) <= cfg.ransac_px
    for _ in range(2):
        if np.count_nonzero(inliers) < max(cfg.min_inliers, MIN_PAIRS):
            raise CalibrationError(
                f"only {int(np.count_nonzero(inliers))} of {n} point pairs agree with one pose within "
                f"{cfg.ransac_px} px; check the pairs or raise --ransac-px"
            )
        if cfg.refine:
            r1, t1 = cv2.solvePnPRefineLM(
                obj[inliers],
                imgp[inliers],
                K,
                D,
                rvec.reshape(3, 1).copy(),
                tvec.reshape(3, 1).copy(),
                criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-12),
            )
            rvec, tvec = np.asarray(r1, np.float64).ravel(), np.asarray(t1, np.float64).ravel()
        if cfg.refine and camera.distortion_model == "equidistant" and not undistorted:
            rvec, tvec = _refine_pixels(camera, rvec, tvec, P[inliers], UV[inliers])
        new = errors(rvec, tvec) <= cfg.ransac_px
        if np.array_equal(new, inliers):
            break
        inliers = new
    if np.count_nonzero(inliers) < max(cfg.min_inliers, MIN_PAIRS):
        raise CalibrationError(
            f"only {int(np.count_nonzero(inliers))} of {n} point pairs agree with one pose within "
            f"{cfg.ransac_px} px; check the pairs or raise --ransac-px"
        )
    n_in = int(np.count_nonzero(inliers))
    if n_in < cfg.min_inlier_fraction * n:
        raise CalibrationError(
            f"only {n_in} of {n} point pairs ({n_in / n:.0%}) agree with one pose within {cfg.ransac_px} px; "
            "with this many outliers the camera file (intrinsics, distortion, image size) or the pairs are "
            "wrong — check them"
        )
    T = RigidTransform.from_rvec_tvec(rvec, tvec)
    if not np.all(T.apply(P[inliers])[:, 2] > 0):
        raise CalibrationError("the pose puts inlier points behind the camera; check the point pairs")
    err_px = errors(rvec, tvec)
    res = err_px[inliers]
    rmse = float(np.sqrt(np.mean(res**2)))
    J = _jacobian(camera, T, P[inliers], undistorted)
    dof = 2 * int(np.count_nonzero(inliers)) - 6
    s2 = float(np.sum(res**2)) / dof if dof > 0 else float("nan")
    try:
        cov = np.asarray(s2 * np.linalg.inv(J.T @ J), dtype=np.float64)
    except np.linalg.LinAlgError:
        cov = np.full((6, 6), np.inf)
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
    return PnPResult(
        T_camera_laser=T,
        errors_px=err_px,
        inliers=np.asarray(inliers, dtype=np.bool_),
        rmse_px=rmse,
        covariance=cov,
        sigma=sigma,
        uv_projected=project_pixels(camera, T, P, undistorted),
    )
