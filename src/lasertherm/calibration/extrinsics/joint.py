"""Step 2 of the target method: the joint robust least squares and its linearisation.

:func:`_solve` runs ``scipy.optimize.least_squares`` (soft-L1, sparse Jacobian) over ``T_camera_laser`` and
all ``T_camera_target_k`` from given starts, then re-linearises at the solution: ``(JᵀJ)⁻¹`` of the
extrinsic's (6, 6) block (rad / m, left perturbation), χ², degrees of freedom, the per-pose cluster-robust
(sandwich) covariance, and the normalised residuals per pose and kind (:class:`_Solution`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix

from lasertherm.calibration.extrinsics.data import ExtrinsicsConfig
from lasertherm.calibration.extrinsics.model import _Problem
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


@dataclass
class _Solution:
    T_camera_laser: RigidTransform
    T_camera_target: list[RigidTransform]
    cov: Array  # (6, 6) inverse information (not scaled)
    chi2: float
    dof: int
    per_pose: list[dict[str, Array]]
    cov_poses: Array | None = None  # (6, 6) cluster-robust (per-pose sandwich) covariance


def _type_rms(per_pose: Sequence[dict[str, Array]]) -> dict[str, float]:
    """RMS of the normalised residuals of each kind (1 when the residuals have the noise they should)."""
    out = {}
    for kind in ("plane", "end", "edge"):
        r = np.concatenate([p[kind] for p in per_pose])
        out[kind] = float(np.sqrt(np.mean(r * r))) if r.size else 0.0
    return out


def _solve(
    problem: _Problem,
    T_camera_laser_init: RigidTransform,
    T_camera_target_init: list[RigidTransform],
    config: ExtrinsicsConfig,
) -> _Solution:
    x0 = np.zeros(problem.n_params())
    res = least_squares(
        problem.residuals,
        x0,
        # sparse: each pose's rows touch only the extrinsic's and its own 6 columns (lsmr multiplies faster)
        jac=lambda x, a, b: csr_matrix(problem.jacobian(x, a, b, central=False)),
        method="trf",
        tr_solver="lsmr",
        loss=config.loss,
        f_scale=config.f_scale,
        args=(T_camera_laser_init, T_camera_target_init),
        x_scale="jac",
        xtol=1e-10,
        ftol=1e-10,
        gtol=1e-10,
        max_nfev=60,
    )
    T_camera_laser, T_camera_target = problem.transforms(res.x, T_camera_laser_init, T_camera_target_init)
    # re-linearise at the solution (x = 0 around it) for the covariance
    z = np.zeros(problem.n_params())
    r = problem.residuals(z, T_camera_laser, T_camera_target)
    J = problem.jacobian(z, T_camera_laser, T_camera_target)
    H = J.T @ J
    dof = max(r.size - problem.n_params(), 1)
    chi2 = float(r @ r)
    try:
        cov = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(H)
    # cluster-robust covariance with the poses as clusters: Hinv (sum_k g_k g_k^T) Hinv, g_k = J_k^T r_k.
    # It holds what varies from pose to pose but the noise model does not know (edge-point bias, intrinsics
    # errors, residual misfit); N / (N - 1) is the small-sample correction.
    G = np.zeros_like(H)
    start = 0
    for P in problem.poses:
        m = sum(p.shape[0] for p in P.pts) + 2 + sum(e.shape[0] for e in P.edge_xy)
        g = J[start : start + m].T @ r[start : start + m]
        G += np.outer(g, g)
        start += m
    n_pose = len(problem.poses)
    cov_poses = (cov @ G @ cov)[:6, :6] * n_pose / max(n_pose - 1, 1)
    per_pose = [
        problem.pose_residuals(k, T_camera_laser, T_camera_target[k]) for k in range(len(problem.poses))
    ]
    return _Solution(
        T_camera_laser,
        T_camera_target,
        np.asarray(cov[:6, :6], dtype=np.float64),
        chi2,
        dof,
        per_pose,
        np.asarray(cov_poses, dtype=np.float64),
    )
