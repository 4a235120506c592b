"""Step 2 of :func:`lasertherm.calibration.pnp.solve_pnp`: the starting pose (:func:`start_pose`).

All-points starts in normalised coordinates (IPPE both solutions when coplanar, SQPnP, OpenCV's iterative
solver, the caller's guess), each refined robustly, the smallest median pixel error wins; a RANSAC over
minimal sets (:func:`ransac_pose`) only when that pose does not explain most pairs.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.pnp.problem import PnPConfig, PnPProblem
from lasertherm.calibration.pnp.refine import _leverage_q, outlier_k2, refine_robust
from lasertherm.errors import CalibrationError
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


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
