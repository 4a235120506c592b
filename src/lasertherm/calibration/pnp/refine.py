"""Steps 3–4 of :func:`lasertherm.calibration.pnp.solve_pnp`: robust refinement and outliers.

:func:`refine_robust`: iteratively reweighted Levenberg–Marquardt on the pixel residuals with Cauchy weights
``1 / (1 + (e / (c σ))²)``, the scale ``σ`` (px per axis) from the leverage-corrected squared residuals
``q_i = r_iᵀ (I − H_ii)⁻¹ r_i``. :func:`find_outliers`: a pair is an outlier when ``q_i / σ²`` exceeds ``k²``
(:func:`outlier_k2`); plain least squares over the inliers, repeated until the decision stops changing.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.stats import f as f_dist

from lasertherm.calibration.pnp.problem import MIN_PAIRS, PnPConfig, PnPProblem, _exp_so3, _pixels_Rt, perturb
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
#: Cauchy weight constant (95 % efficiency for Gaussian residuals).
_CAUCHY_C = 2.385
#: The median of a χ²(2) variable: ``2 ln 2``.
_CHI2_2_MEDIAN = 2.0 * math.log(2.0)
#: Effective degrees of freedom of a median-based scale per residual degree of freedom (its efficiency).
_MEDIAN_EFFICIENCY = 0.37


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
