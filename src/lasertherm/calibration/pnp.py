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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from scipy.stats import f as f_dist

from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Fewest pairs :func:`solve_pnp` accepts (a pose has 6 parameters, each pair gives 2 equations; with 3
#: the problem has up to 4 solutions).
MIN_PAIRS = 4
#: Cauchy weight constant (95 % efficiency for Gaussian residuals).
_CAUCHY_C = 2.385
#: The median of a χ²(2) variable: ``2 ln 2``.
_CHI2_2_MEDIAN = 2.0 * math.log(2.0)
#: Effective degrees of freedom of a median-based scale per residual degree of freedom (its efficiency).
_MEDIAN_EFFICIENCY = 0.37


@dataclass(frozen=True)
class PnPConfig:
    """Settings of :func:`solve_pnp` (module docstring for the steps).

    Attributes:
        outlier_px: if set, a fixed outlier threshold on a pair's reprojection error (pixels) instead of the
            one from the residuals' scale.
        outlier_alpha: chance per set of Gaussian pairs that a good pair is called an outlier.
        min_outlier_k: a pair is never an outlier below this many σ (real clicks have heavier tails than
            Gaussian ones: Student t with 4 degrees of freedom reaches 6 σ in sets of 30).
        ransac_below: RANSAC is tried when the all-points start leaves fewer than this fraction of the pairs
            inliers.
        ransac_iterations: minimal sets drawn by the RANSAC fallback (deterministic, ``seed``).
        seed: seed of the RANSAC fallback's random sets.
        min_inliers: fewest inliers accepted (at least :data:`MIN_PAIRS`).
        min_inlier_fraction: a pose that fewer than this fraction of the pairs agree with is refused: when
            most pairs disagree the camera model or the pairs are wrong, and the inliers' σ would hide it.
        max_rmse_fraction: the inliers' RMSE above this fraction of the image diagonal is implausible for
            hand-picked pairs (a wrong camera file or pairs): refused.
        min_off_line: laser points whose RMS distance from their best-fit line is below this fraction of
            their RMS spread along it are refused as collinear (degenerate).
        max_sigma_deg, max_sigma_m: a solution whose largest rotation / translation σ exceeds these is
            refused as degenerate geometry.
        max_range_m: laser points whose median range exceeds this are taken for millimetres/centimetres.
        max_offset_m: a camera farther than this from the laser origin is refused (wrong units or pairs).
    """

    outlier_px: float | None = None
    outlier_alpha: float = 0.001
    min_outlier_k: float = 10.0
    ransac_below: float = 0.8
    ransac_iterations: int = 400
    seed: int = 0
    min_inliers: int = MIN_PAIRS
    min_inlier_fraction: float = 0.6
    max_rmse_fraction: float = 0.03
    min_off_line: float = 0.005
    max_sigma_deg: float = 5.0
    max_sigma_m: float = 0.5
    max_range_m: float = 100.0
    max_offset_m: float = 10.0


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
        sigma_px: the residuals' robust scale, pixels per image axis (leverage-corrected, median-based).
        threshold_px: outlier threshold on a pair's error at zero leverage, pixels (``k σ`` or
            ``outlier_px``).
        loo_errors_px: (N,) leave-one-out error of every pair (linearised; outliers: their error), pixels.
        start: which start won: ``ippe``, ``ippe-2``, ``sqpnp``, ``iterative``, ``epnp``, ``guess`` or
            ``ransac``.
    """

    T_camera_laser: RigidTransform
    errors_px: Array
    inliers: BoolArray
    rmse_px: float
    covariance: Array
    sigma: Array
    uv_projected: Array
    sigma_px: float = float("nan")
    threshold_px: float = float("nan")
    loo_errors_px: Array | None = None
    start: str = ""

    @property
    def n_pairs(self) -> int:
        return int(self.errors_px.size)

    @property
    def n_inliers(self) -> int:
        return int(np.count_nonzero(self.inliers))

    @property
    def loo_rmse_px(self) -> float:
        """RMS of the leave-one-out errors over the inliers, pixels (what a new pair's error would be)."""
        if self.loo_errors_px is None:
            return float("nan")
        return float(np.sqrt(np.mean(self.loo_errors_px[self.inliers] ** 2)))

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
    return _pixels_Rt(
        camera, T_camera_laser.R, T_camera_laser.t, np.asarray(p_laser, np.float64), undistorted
    )


def _exp_so3(w: Array) -> Array:
    """Rotation matrix of the rotation vector ``w`` (Rodrigues' formula; fast path of the inner loops)."""
    th = math.sqrt(float(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]))
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-8:
        return np.asarray(np.eye(3) + W + 0.5 * W @ W, dtype=np.float64)
    return np.asarray(
        np.eye(3) + (math.sin(th) / th) * W + ((1.0 - math.cos(th)) / th**2) * (W @ W), dtype=np.float64
    )


def _pixels_Rt(camera: CameraModel, R: Array, t: Array, p_laser: Array, undistorted: bool) -> Array:
    """:func:`project_pixels` for a rotation matrix and translation (no :class:`RigidTransform`)."""
    p_camera = p_laser @ R.T + t
    if not undistorted:
        uv, _ = camera.project(p_camera)
        return uv
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(p_camera[:, 2] > 1e-9, p_camera[:, 2], np.nan)
        xy = p_camera[:, :2] / z[:, None]
    return np.stack([camera.fx * xy[:, 0] + camera.cx, camera.fy * xy[:, 1] + camera.cy], axis=1)


def perturb(T: RigidTransform, x: Array) -> RigidTransform:
    """Left perturbation ``(exp([x[:3]]×) R, t + x[3:])``: rotation about the camera axes (rad), then a
    translation in the camera frame (m) — the parametrisation of :attr:`PnPResult.covariance`."""
    return RigidTransform(Rotation.from_rotvec(x[:3]).as_matrix() @ T.R, T.t + x[3:])


@dataclass(frozen=True)
class PnPProblem:
    """Validated pairs and what every step needs.

    Attributes:
        P: (N, 3) laser points, metres. UV: (N, 2) pixels. camera, undistorted: the pixel space.
        xy: (N, 2) normalised undistorted image coordinates ``(X/Z, Y/Z)`` of the pixels.
        planar: the laser points are coplanar (a 2D scanner: all ``z = 0``).
        diagonal_px: the image diagonal, pixels (the scale of every pixel tolerance).
    """

    P: Array
    UV: Array
    camera: CameraModel
    undistorted: bool
    xy: Array
    planar: bool
    diagonal_px: float

    @property
    def n(self) -> int:
        return int(self.P.shape[0])

    def residuals(self, T: RigidTransform, mask: BoolArray | None = None) -> Array:
        """(N, 2) projected minus given pixels (NaN behind the camera); rows of ``mask`` only if given."""
        P = self.P if mask is None else self.P[mask]
        UV = self.UV if mask is None else self.UV[mask]
        return np.asarray(project_pixels(self.camera, T, P, self.undistorted) - UV, dtype=np.float64)

    def errors(self, T: RigidTransform) -> Array:
        """(N,) reprojection error of every pair, pixels (+Inf behind the camera)."""
        e = np.linalg.norm(self.residuals(T), axis=1)
        return np.asarray(np.where(np.isfinite(e), e, np.inf), dtype=np.float64)

    def jacobian(self, T: RigidTransform, step: float = 1e-7) -> Array:
        """(N, 2, 6) derivative of the projected pixels by the left perturbation ``(δω, δt)`` (central
        differences)."""
        cols = []
        for k in range(6):
            dp = np.zeros(6)
            dp[k] = step
            up = _pixels_Rt(self.camera, _exp_so3(dp[:3]) @ T.R, T.t + dp[3:], self.P, self.undistorted)
            dn = _pixels_Rt(self.camera, _exp_so3(-dp[:3]) @ T.R, T.t - dp[3:], self.P, self.undistorted)
            cols.append((up - dn) / (2 * step))
        return np.stack(cols, axis=2)


# ---- 1. validation --------------------------------------------------------------------------------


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


def _check_units(P: Array, UV: Array, camera: CameraModel, cfg: PnPConfig) -> None:
    """Laser points in millimetres or centimetres, pixels that are normalised coordinates: refused."""
    rng = float(np.median(np.linalg.norm(P, axis=1)))
    if rng > cfg.max_range_m:
        raise InputError(
            f"the laser points' median range is {rng:.4g}, which in metres is beyond any calibration target "
            f"(limit {cfg.max_range_m:g} m): the pairs look like millimetres; divide x, y (and z) by 1000 "
            "(by 100 if they are centimetres): solve-pnp wants metres"
        )
    if max(camera.width, camera.height) >= 64 and float(np.max(np.abs(UV))) < 2.0:
        raise InputError(
            f"all pixels lie within ±2 of (0, 0) in a {camera.width}x{camera.height} image: these are "
            "normalised coordinates, not pixels; give u, v in pixels"
        )


def validate_pairs(
    p_laser: npt.ArrayLike,
    uv: npt.ArrayLike,
    camera: CameraModel,
    undistorted: bool = False,
    config: PnPConfig | None = None,
) -> PnPProblem:
    """Step 1: check the pairs (shapes, finite, count, spread, units) and set up the problem.

    Raises:
        InputError: shapes wrong, fewer than :data:`MIN_PAIRS` pairs, non-finite values, units wrong.
        CalibrationError: degenerate geometry (all one point, or on one line).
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
    _check_units(P, UV, camera, cfg)
    _check_spread(P, cfg)
    if undistorted:
        xy = np.stack([(UV[:, 0] - camera.cx) / camera.fx, (UV[:, 1] - camera.cy) / camera.fy], axis=1)
    else:
        xy = camera.undistort_pixels(UV)
    c = P - P.mean(axis=0)
    sv = np.linalg.svd(c, compute_uv=False)
    planar = bool(sv[2] <= 1e-9 * max(float(sv[0]), 1e-12))
    return PnPProblem(
        P=P,
        UV=UV,
        camera=camera,
        undistorted=undistorted,
        xy=np.ascontiguousarray(xy, dtype=np.float64),
        planar=planar,
        diagonal_px=float(math.hypot(camera.width, camera.height)),
    )


# ---- 2. start -------------------------------------------------------------------------------------


def _opencv_poses(P: Array, xy: Array, flags: int) -> list[tuple[Array, Array]]:
    """Poses from ``cv2.solvePnPGeneric`` in normalised coordinates (K = I, no distortion)."""
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            np.ascontiguousarray(P.reshape(-1, 1, 3)),
            np.ascontiguousarray(xy.reshape(-1, 1, 2)),
            np.eye(3),
            None,
            flags=flags,
        )
    except cv2.error:
        return []
    out = []
    for k in range(int(n)):
        r = np.asarray(rvecs[k], np.float64).ravel()
        t = np.asarray(tvecs[k], np.float64).ravel()
        if np.all(np.isfinite(r)) and np.all(np.isfinite(t)):
            out.append((r, t))
    return out


def initial_poses(
    problem: PnPProblem, guess: RigidTransform | None = None
) -> list[tuple[str, RigidTransform]]:
    """All-points candidate poses: IPPE's two solutions (coplanar points), SQPnP, OpenCV's iterative
    solver, EPnP (non-coplanar, 6+ points), and the caller's guess."""
    P, xy = problem.P, problem.xy
    methods: list[tuple[str, int]] = []
    if problem.planar:
        methods.append(("ippe", cv2.SOLVEPNP_IPPE))
    methods.append(("sqpnp", cv2.SOLVEPNP_SQPNP))
    methods.append(("iterative", cv2.SOLVEPNP_ITERATIVE))
    if not problem.planar and problem.n >= 6:
        methods.append(("epnp", cv2.SOLVEPNP_EPNP))
    out: list[tuple[str, RigidTransform]] = []
    for name, flag in methods:
        for k, (r, t) in enumerate(_opencv_poses(P, xy, flag)):
            out.append((name if k == 0 else f"{name}-{k + 1}", RigidTransform.from_rvec_tvec(r, t)))
    if guess is not None:
        out.append(("guess", guess))
    return out


def _median_error(problem: PnPProblem, T: RigidTransform) -> float:
    return float(np.median(problem.errors(T)))


def ransac_pose(problem: PnPProblem, cfg: PnPConfig) -> RigidTransform | None:
    """Fallback: the pose of minimal sets (4 points by IPPE if coplanar, else 6 by SQPnP) with the smallest
    median pixel error over all pairs (least median of squares: no threshold). Deterministic (``seed``)."""
    m = 4 if problem.planar else 6
    if problem.n <= m:
        return None
    rng = np.random.default_rng(cfg.seed)
    flag = cv2.SOLVEPNP_IPPE if problem.planar else cv2.SOLVEPNP_SQPNP
    best: tuple[float, RigidTransform] | None = None
    for _ in range(cfg.ransac_iterations):
        idx = rng.choice(problem.n, size=m, replace=False)
        for r, t in _opencv_poses(problem.P[idx], problem.xy[idx], flag):
            T = RigidTransform.from_rvec_tvec(r, t)
            score = _median_error(problem, T)
            if np.isfinite(score) and (best is None or score < best[0]):
                best = (score, T)
    return None if best is None else best[1]


# ---- 3. robust refinement ---------------------------------------------------------------------------


def _lm(
    problem: PnPProblem,
    T0: RigidTransform,
    mask: BoolArray | None = None,
    weights: Array | None = None,
    tight: bool = True,
) -> RigidTransform:
    """Levenberg–Marquardt on the (weighted) pixel residuals of the pairs in ``mask``, in the left
    perturbation about ``T0``; ``tight``: converged to machine precision (else to 1e-10)."""
    P = problem.P if mask is None else problem.P[mask]
    UV = problem.UV if mask is None else problem.UV[mask]
    sw = None if weights is None else np.sqrt(weights if mask is None else weights[mask])[:, None]
    R0, t0 = T0.R, T0.t

    def fun(x: Array) -> Array:
        r = _pixels_Rt(problem.camera, _exp_so3(x[:3]) @ R0, t0 + x[3:], P, problem.undistorted) - UV
        if sw is not None:
            r = r * sw
        return np.asarray(np.nan_to_num(r, nan=1e6).ravel(), dtype=np.float64)

    if P.shape[0] * 2 < 6:
        return T0
    tol = 1e-15 if tight else 1e-10
    sol = least_squares(fun, np.zeros(6), method="lm", xtol=tol, ftol=tol, gtol=tol, max_nfev=2000)
    return perturb(T0, np.asarray(sol.x, dtype=np.float64))


def _leverage_q(problem: PnPProblem, T: RigidTransform, fitted: BoolArray) -> tuple[Array, Array]:
    """``(q, H)``: leverage-corrected squared residuals ``q_i = r_iᵀ (I ∓ H_ii)⁻¹ r_i`` (− for pairs in the
    fit, + for pairs outside it: their prediction variance), pixels², and the (N, 2, 2) blocks ``H_ii``."""
    J = np.nan_to_num(problem.jacobian(T))
    Jf = J[fitted].reshape(-1, 6)
    try:
        A = np.linalg.inv(Jf.T @ Jf)
    except np.linalg.LinAlgError:
        A = np.linalg.pinv(Jf.T @ Jf)
    H = np.einsum("nak,kl,nbl->nab", J, A, J)
    eye = np.eye(2)[None]
    M = np.where(fitted[:, None, None], eye - H, eye + H)
    r = np.nan_to_num(problem.residuals(T), nan=1e6)
    # guard pairs of leverage ~1 (a pair that alone fixes a direction): their residual says nothing
    det = np.linalg.det(M)
    M = np.where((det > 1e-6)[:, None, None], M, eye[0] * 1e-6)
    z = np.linalg.solve(M, r[:, :, None])[:, :, 0]
    q = np.einsum("na,na->n", r, z)
    return np.asarray(np.maximum(q, 0.0), dtype=np.float64), np.asarray(H, dtype=np.float64)


def _scale_from(q: Array, problem: PnPProblem) -> float:
    """Robust per-axis scale (pixels) from leverage-corrected squared residuals: ``sqrt(median(q) / 2 ln 2)``,
    floored at 1e-5 of the image diagonal (exact data)."""
    s = math.sqrt(float(np.median(q)) / _CHI2_2_MEDIAN) if q.size else 0.0
    return max(s, 1e-5 * problem.diagonal_px)


def _rms_scale(q: Array) -> float:
    """Per-axis scale from the mean of leverage-corrected squared residuals (each ~ 2 σ²)."""
    return math.sqrt(float(np.mean(q)) / 2.0) if q.size else 0.0


def refine_robust(
    problem: PnPProblem, T0: RigidTransform, iterations: int = 12
) -> tuple[RigidTransform, float]:
    """Step 3: iteratively reweighted LM with Cauchy weights, the scale re-estimated from the residuals at
    every iteration. Returns the pose and the final scale σ (pixels per axis)."""
    T = T0
    allm = np.ones(problem.n, dtype=np.bool_)
    sigma = _scale_from(np.nan_to_num(problem.errors(T), posinf=1e6) ** 2, problem)
    for _ in range(iterations):
        e = np.nan_to_num(problem.errors(T), posinf=1e6)
        w = 1.0 / (1.0 + (e / (_CAUCHY_C * sigma)) ** 2)
        T_new = _lm(problem, T, weights=w, tight=False)
        q, _ = _leverage_q(problem, T_new, allm)
        sigma_new = _scale_from(q, problem)
        moved = T_new.rotation_angle_to(T) + T_new.translation_distance_to(T) / max(
            1.0, float(np.linalg.norm(T.t))
        )
        T, done = T_new, abs(sigma_new - sigma) < 1e-6 * sigma and moved < 1e-10
        sigma = sigma_new
        if done:
            break
    return T, sigma


# ---- 4. outliers -----------------------------------------------------------------------------------


def outlier_k2(n: int, cfg: PnPConfig) -> float:
    """``k²``: the threshold on ``q_i / σ²`` (module docstring, step 4)."""
    nu = max(2.0, _MEDIAN_EFFICIENCY * (2 * n - 6))
    return max(cfg.min_outlier_k**2, float(2.0 * f_dist.ppf(1.0 - cfg.outlier_alpha / max(n, 1), 2, nu)))


def find_outliers(
    problem: PnPProblem, T0: RigidTransform, cfg: PnPConfig, max_rounds: int = 8
) -> tuple[RigidTransform, BoolArray, float, float]:
    """Step 4: alternate the outlier decision and least squares over the inliers until the inlier set is
    stable. Returns ``(pose, inliers, σ px, threshold px at zero leverage)``."""
    n = problem.n
    k2 = outlier_k2(n, cfg)
    inl = np.ones(n, dtype=np.bool_)
    T = T0
    seen: list[bytes] = []
    sigma = float("nan")
    thr = float("nan")
    for _ in range(max_rounds):
        if cfg.outlier_px is not None:
            new = problem.errors(T) <= cfg.outlier_px
            sigma, thr = float("nan"), float(cfg.outlier_px)
        else:
            q, _ = _leverage_q(problem, T, inl)
            sigma = _scale_from(q[inl], problem)
            if seen:  # after a least-squares fit: heavy tails of good clicks widen the scale, not drop them
                sigma = max(sigma, _rms_scale(q[inl]))
            thr = sigma * math.sqrt(k2)
            new = q <= k2 * sigma**2
        if np.count_nonzero(new) < max(cfg.min_inliers, MIN_PAIRS):
            return T, new, sigma, thr
        key = new.tobytes()
        if np.array_equal(new, inl) and seen:
            break
        if key in seen:  # a cycle: keep the larger set
            new = inl | new
        seen.append(key)
        inl = new
        T = _lm(problem, T, mask=inl)
    else:
        T = _lm(problem, T, mask=inl)
    return T, inl, sigma, thr


# ---- 5. covariance, leave-one-out --------------------------------------------------------------------


def pose_covariance(problem: PnPProblem, T: RigidTransform, inliers: BoolArray) -> tuple[Array, Array]:
    """Step 5: ``(covariance (6, 6), leave-one-out errors (N,))`` (module docstring)."""
    r = problem.residuals(T)
    n_in = int(np.count_nonzero(inliers))
    J = problem.jacobian(T)[inliers].reshape(-1, 6)
    dof = 2 * n_in - 6
    s2 = float(np.sum(r[inliers] ** 2)) / dof if dof > 0 else float("nan")
    try:
        cov = np.asarray(s2 * np.linalg.inv(J.T @ J), dtype=np.float64)
    except np.linalg.LinAlgError:
        cov = np.full((6, 6), np.inf)
    _, H = _leverage_q(problem, T, inliers)
    loo = np.linalg.norm(r, axis=1)
    eye = np.eye(2)
    for i in np.flatnonzero(inliers):
        try:
            loo[i] = float(np.linalg.norm(np.linalg.solve(eye - H[i], r[i])))
        except np.linalg.LinAlgError:
            loo[i] = float("inf")
    return cov, np.asarray(np.where(np.isfinite(loo), loo, np.inf), dtype=np.float64)


# ---- the whole solve ---------------------------------------------------------------------------------


def _rows(idx: npt.NDArray[np.intp], e: Array, limit: int = 5) -> str:
    worst = idx[np.argsort(-e[idx], kind="stable")][:limit]
    return ", ".join(
        f"{i + 1} ({e[i]:.3g} px)" if np.isfinite(e[i]) else f"{i + 1} (behind the camera)" for i in worst
    )


def start_pose(
    problem: PnPProblem, cfg: PnPConfig, guess: RigidTransform | None = None
) -> tuple[str, RigidTransform, float]:
    """Step 2 (with step 3 applied to each candidate): ``(name, pose, σ px)`` of the all-points start with
    the smallest median error; RANSAC only if it leaves fewer than ``ransac_below`` of the pairs inliers."""
    cands: list[tuple[float, str, RigidTransform, float]] = []
    for name, T0 in initial_poses(problem, guess):
        if not np.isfinite(_median_error(problem, T0)):
            continue  # all behind the camera: the planar twin that looks backwards
        T, s = refine_robust(problem, T0, iterations=3)
        med = _median_error(problem, T)
        if np.isfinite(med):
            cands.append((med, name, T, s))
    best = min(cands, key=lambda c: c[0]) if cands else None
    if best is not None:
        T, s = refine_robust(problem, best[2])
        best = (_median_error(problem, T), best[1], T, s)
    if best is not None:
        q, _ = _leverage_q(problem, best[2], np.ones(problem.n, dtype=np.bool_))
        explained = float(np.mean(q <= outlier_k2(problem.n, cfg) * best[3] ** 2))
        if explained >= cfg.ransac_below and best[3] <= cfg.max_rmse_fraction * problem.diagonal_px:
            return best[1], best[2], best[3]
    T_r = ransac_pose(problem, cfg)
    if T_r is not None:
        T, s = refine_robust(problem, T_r)
        med = _median_error(problem, T)
        if np.isfinite(med) and (best is None or med < best[0]):
            return "ransac", T, s
    if best is None:
        raise CalibrationError("no pose puts the laser points in front of the camera; check the point pairs")
    return best[1], best[2], best[3]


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
    problem = validate_pairs(p_laser, uv, camera, undistorted, cfg)
    n = problem.n
    start, T0, _ = start_pose(problem, cfg, T_camera_laser_guess)
    T, inl, sigma_px, thr = find_outliers(problem, T0, cfg)
    err = problem.errors(T)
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
    cov, loo = pose_covariance(problem, T, inl)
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
