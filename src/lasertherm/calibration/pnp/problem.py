"""The PnP problem: settings, result, and the model ``uv = π(K, D, R p_laser + t)``.

:class:`PnPConfig` (outlier and refusal settings), :class:`PnPResult` (``T_camera_laser``, per-pair pixel
errors, inliers, (6, 6) covariance of the left perturbation ``(δω [rad], δt [m])``, σ), :class:`PnPProblem`
(validated pairs: laser points ``P`` (N, 3) metres, laser frame; pixels (N, 2); their undistorted
normalised coordinates; the pixel errors and Jacobian of a pose), :func:`project_pixels`, :func:`perturb`
(``R = exp([δω]×) R₀``, ``t = t₀ + δt``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from lasertherm.errors import InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Fewest pairs :func:`solve_pnp` accepts (a pose has 6 parameters, each pair gives 2 equations; with 3
#: the problem has up to 4 solutions).
MIN_PAIRS = 4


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
