"""Step 5 of :func:`lasertherm.calibration.pnp.solve_pnp`: covariance and leave-one-out errors.

:func:`pose_covariance`: ``Σ = s² (JᵀJ)⁻¹`` (6, 6) of the left perturbation ``(δω [rad], δt [m])`` about the
camera's axes, ``s² = Σ r² / (2 n_inliers − 6)``; and per pair (N,) px the linearised leave-one-out error
``|(I − H_ii)⁻¹ r_i|`` (inliers) or ``|r_i|`` (outliers).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.pnp.problem import PnPProblem
from lasertherm.calibration.pnp.refine import _leverage_q
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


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
