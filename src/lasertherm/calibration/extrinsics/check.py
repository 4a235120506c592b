"""Step 3 of the target method: the uncertainty and the model check.

:func:`honest_covariance` (noise-model covariance ``(JᵀJ)⁻¹ · max(1, χ²/dof)`` joined with the per-pose
scatter, Student's t for few poses), :func:`degeneracy_check` (σ beyond the limits: names the missing
motion), the misfit message (residuals far beyond their noise: names a target size or focal length that
would explain them), the residual statistics of the result (mm, px, noise units) and the Cramér–Rao bound
at the truth (:func:`cramer_rao_bound`, (6, 6), rad / m).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.extrinsics.data import ExtrinsicsConfig, ExtrinsicsResult, PoseData
from lasertherm.calibration.extrinsics.joint import _Solution, _solve, _type_rms
from lasertherm.calibration.extrinsics.model import _make_pose, _Pose, _Problem
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import OutlineModel, PoseCandidate, outline_model
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


def honest_covariance(sol: _Solution) -> tuple[Array, float]:
    """The reported covariance of ``T_camera_laser`` (6, 6) and its inflation over the noise model.

    ``C_model = (JᵀJ)⁻¹ · max(1, χ²/dof)`` holds the noise the residuals are normalised by; the per-pose
    sandwich ``C_poses`` (see :func:`_solve`) holds errors that are common to the points of one pose but vary
    from pose to pose. Reported: ``C_model + (C_poses - C_model)₊`` (the positive part, eigenvalue by
    eigenvalue): at least either of the two in every direction, times ``(t_0.975(N-1) / z_0.975)²`` because
    the scatter is estimated from only N poses (Student's t: σ × 1.21 for 8 poses, × 1.12 for 12). Returns
    ``(C, factor)`` with ``factor`` the largest ratio over the six axes of the σ (before the t factor) to the
    noise model's σ: how much the data disagree beyond their noise."""
    from scipy.stats import t as student_t

    c_noise = sol.cov
    c_model = c_noise * max(1.0, sol.chi2 / sol.dof)
    if sol.cov_poses is None:
        return c_model, 1.0
    D = sol.cov_poses - c_model
    D = (D + D.T) / 2.0
    w, V = np.linalg.eigh(D)
    C = c_model + (V * np.maximum(w, 0.0)) @ V.T
    ratio = np.sqrt(np.diag(C) / np.maximum(np.diag(c_noise), 1e-30))
    n = max(len(sol.per_pose), 2)
    t_factor = (float(student_t.ppf(0.975, n - 1)) / 1.959964) ** 2
    return np.asarray(C * t_factor, dtype=np.float64), float(np.max(ratio))


_MOTION_ADVICE = {
    "rx": "tilt the target about its horizontal axis (lean it towards and away from the sensors) at some "
    "poses and vary the height at which the scan crosses it",
    "ry": "move the target to the left and right of the image and turn it about its vertical axis",
    "rz": "place the target at the left and right of the image and roll it about the viewing direction",
    "tx": "move the target to the left and right of the image and turn it about its vertical axis",
    "ty": "tilt the target about its horizontal axis at some poses and vary the height at which the scan "
    "crosses it",
    "tz": "vary the distance of the target (near and far poses)",
}


def degeneracy_check(cov: Array, config: ExtrinsicsConfig) -> str | None:
    """None if the marginal covariance of ``T_camera_laser`` (6×6, rad / m) is within the limits, else a
    one-line reason naming the missing motion."""
    sig = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sr = np.rad2deg(sig[:3])
    st = sig[3:] * 1000.0
    if (
        np.all(np.isfinite(sig))
        and sr.max() <= config.max_sigma_rot_deg
        and st.max() <= config.max_sigma_trans_mm
    ):
        return None
    # weakest direction of the scaled covariance (rad·1 m vs m)
    w, V = np.linalg.eigh(np.nan_to_num(cov, nan=1e6, posinf=1e6))
    v = V[:, int(np.argmax(w))]
    names = ["rx", "ry", "rz", "tx", "ty", "tz"]
    key = names[int(np.argmax(np.abs(v)))]
    return (
        f"the poses leave the extrinsic poorly determined (σ rotation up to {sr.max():.2f}°, translation "
        f"up to {st.max():.1f} mm; weakest: {key}); {_MOTION_ADVICE[key]}"
    )


def _rescaled_chi2(
    work: list[_Pose],
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    cfg: ExtrinsicsConfig,
    what: str,
    s: float,
    start: tuple[RigidTransform, list[RigidTransform]],
) -> float:
    """The misfit score (:func:`_misfit_score`) of the joint solve with the target scaled by ``s``
    (``what="target"``) or the image's normalised coordinates scaled by ``s`` (``what="focal"``: the camera
    file's focal length ``s`` times too large), started from ``start`` (``T_camera_laser`` and the poses'
    ``T_camera_target`` at that scale, as :func:`_fit_scale` returns them)."""
    if what == "target":
        tgt = target.scaled(s)
        poses = [replace(P, edges_target=P.edges_target * s) for P in work]
    else:
        tgt = target
        poses = [replace(P, edge_xy=[e * s for e in P.edge_xy]) for P in work]
    prob = _Problem(poses, tgt, outline, camera)
    try:
        got = _solve(prob, start[0], start[1], cfg)
    except (np.linalg.LinAlgError, ValueError):
        return float("inf")
    return _misfit_score(got, cfg)


#: Scales the misfit diagnosis considers (target size or focal length; a fit at a bound explains nothing).
_SCALE_BOUNDS = (0.93, 1.07)


def _fit_scale(
    work: list[_Pose],
    sol: _Solution,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    cfg: ExtrinsicsConfig,
    what: str,
) -> tuple[float, tuple[RigidTransform, list[RigidTransform]]] | None:
    """The scale ``s`` that fits the data best when it is free in the joint problem: the target scaled by
    ``s`` (``what="target"``, :meth:`Target.scaled`) or the image's normalised coordinates (``"focal"``):
    one robust least squares over ``[δ_cl, δ_ct_k..., s - 1]`` from ``sol`` with ``s`` within
    :data:`_SCALE_BOUNDS`, the same loss as the calibration. Returns ``s`` and the transforms at it (a start
    for :func:`_rescaled_chi2`), None if the solve fails."""
    from scipy.optimize import least_squares
    from scipy.sparse import csr_matrix

    prob = _Problem(work, target, outline, camera)
    n = prob.n_params()
    T_cl0, T_ct0 = sol.T_camera_laser, list(sol.T_camera_target)

    def scales(x: Array) -> tuple[float, float]:
        s = 1.0 + float(x[-1])
        return (s, 1.0) if what == "target" else (1.0, s)

    def fun(x: Array) -> Array:
        return prob.residuals(x[:-1], T_cl0, T_ct0, *scales(x))

    def jac(x: Array, *_: object) -> csr_matrix:
        J = prob.jacobian(x[:-1], T_cl0, T_ct0, False, *scales(x))
        h = 1e-7
        xh = x.copy()
        xh[-1] += h
        return csr_matrix(np.column_stack([J, (fun(xh) - fun(x)) / h]))

    lo, hi = _SCALE_BOUNDS
    try:
        res = least_squares(
            fun,
            np.zeros(n + 1),
            jac=jac,
            bounds=(np.r_[np.full(n, -np.inf), lo - 1.0], np.r_[np.full(n, np.inf), hi - 1.0]),
            method="trf",
            tr_solver="lsmr",
            loss=cfg.loss,
            f_scale=cfg.f_scale,
            x_scale="jac",
            xtol=1e-10,
            ftol=1e-10,
            gtol=1e-10,
            max_nfev=60,
        )
    except (np.linalg.LinAlgError, ValueError):
        return None
    return 1.0 + float(res.x[-1]), prob.transforms(res.x[:-1], T_cl0, T_ct0)


def _misfit_score(sol: _Solution, cfg: ExtrinsicsConfig) -> float:
    """Above 1: the model check refuses (a residual kind beyond ``misfit_refuse`` times its noise, or poses
    scattering more than ``max_inflation`` times theirs)."""
    kinds = _type_rms(sol.per_pose)
    _, factor = honest_covariance(sol)
    return max(max(kinds.values()) / cfg.misfit_refuse, factor / cfg.max_inflation)


def _misfit_message(
    work: list[_Pose],
    sol: _Solution,
    kinds: dict[str, float],
    factor: float,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    cfg: ExtrinsicsConfig,
) -> str:
    """One line: how far beyond the noise the data disagree, and which input is suspect (a target scale or a
    focal length that removes most of the misfit is named with its size).

    Per suspect (target size, focal length) the scale that fits best is solved for with the extrinsic and
    the poses (:func:`_fit_scale`), then the misfit score (:func:`_misfit_score`) of the calibration at that
    scale (:func:`_rescaled_chi2`); the suspect whose score is lower is named if its scale is inside
    :data:`_SCALE_BOUNDS`, at least 0.3 % from 1, and its score below 1 and below half the score at the
    files' values."""
    stats = _residual_stats(work, sol)
    head = (
        "the laser and the image disagree far beyond their noise (RMS residuals in noise units: laser plane "
        f"{kinds['plane']:.1f} ({stats['laser_plane_rms_mm']:.1f} mm), scan ends {kinds['end']:.1f} "
        f"({stats['laser_end_rms_mm']:.0f} mm), image edges {kinds['edge']:.1f} "
        f"({stats['image_edge_rms_px']:.2f} px), at most {cfg.misfit_refuse:g} accepted; the poses scatter "
        f"{factor:.1f}x their noise, at most {cfg.max_inflation:g}x accepted)"
    )
    base = _misfit_score(sol, cfg)
    best: tuple[float, str, float] | None = None
    for what in ("target", "focal"):
        fit = _fit_scale(work, sol, camera, target, outline, cfg, what)
        if fit is None:
            continue
        s, start = fit
        score = _rescaled_chi2(work, camera, target, outline, cfg, what, s, start)
        if best is None or score < best[0]:
            best = (score, what, s)
    inside = best is not None and 0.935 < best[2] < 1.065  # an optimum at a bound explains nothing
    if best is not None and inside and best[0] < min(0.5 * base, 1.0) and abs(best[2] - 1.0) > 0.003:
        pct = 100.0 * (best[2] - 1.0)
        if best[1] == "target":
            return (
                f"{head}: the target file's size looks wrong: the data fit a target {best[2]:.3f} times the "
                f"file's ({pct:+.1f} %); measure the target again and fix the target file (metres)"
            )
        return (
            f"{head}: the camera file looks wrong: the data fit a focal length {1 / best[2]:.3f} times the "
            f"file's ({-pct:+.1f} % on fx, fy); use the camera file (intrinsics) of this camera "
            "(calibrate-intrinsics)"
        )
    return (
        f"{head}: the camera file (intrinsics: focal length, principal point, distortion) or the target file "
        "(size, units) does not match the recording; check both"
    )


def _residual_stats(work: list[_Pose], sol: _Solution) -> dict[str, float]:
    plane_m = np.concatenate(
        [
            r["plane"] * np.repeat(p.sig_pts, [q.shape[0] for q in p.pts])
            for p, r in zip(work, sol.per_pose, strict=True)
        ]
    )
    end_m = np.concatenate(
        [r["end"] * np.asarray(p.sig_ends) for p, r in zip(work, sol.per_pose, strict=True)]
    )
    edge_px = np.concatenate(
        [
            r["edge"] * np.repeat(p.sig_edge, [e.shape[0] for e in p.edge_xy])
            for p, r in zip(work, sol.per_pose, strict=True)
        ]
    )

    def rms(a: Array) -> float:
        return float(np.sqrt(np.mean(a * a))) if a.size else 0.0

    return {
        "laser_plane_rms_mm": rms(plane_m) * 1000.0,
        "laser_end_rms_mm": rms(end_m) * 1000.0,
        "image_edge_rms_px": rms(edge_px),
        "chi2_per_dof": sol.chi2 / sol.dof,
        "n_laser_points": int(plane_m.size),
        "n_end_points": int(end_m.size),
        "n_image_edge_points": int(edge_px.size),
        **{f"{k}_rms_noise": v for k, v in _type_rms(sol.per_pose).items()},
    }


def cramer_rao_bound(
    result: ExtrinsicsResult,
    camera: CameraModel,
    target: Target,
    T_camera_laser_true: RigidTransform,
    T_camera_target_true: Sequence[RigidTransform],
    config: ExtrinsicsConfig | None = None,
) -> Array:
    """(6, 6) Cramér–Rao bound of ``T_camera_laser`` (rad / m, left perturbation): the inverse information of
    the joint problem (same observations and noise levels as ``result``) evaluated at the true transforms."""
    cfg = config or ExtrinsicsConfig()
    outline = outline_model(target)
    work = []
    for pd, T_camera_target in zip(result.pose_data, T_camera_target_true, strict=True):
        # the image edges the solution used (pose_data holds the chosen hypothesis first)
        if not pd.candidates or pd.candidates[0].edges is None:
            raise CalibrationError("the result holds no image edges for a pose (not a target-method result)")
        cand = PoseCandidate(T_camera_target, pd.candidates[0].labels, 0.0, pd.candidates[0].edges)
        assign = _assignment_at(pd, T_camera_target, T_camera_laser_true, target)
        work.append(_make_pose(pd, cand, assign, cfg))
    problem = _Problem(work, target, outline, camera)
    z = np.zeros(problem.n_params())
    J = problem.jacobian(z, T_camera_laser_true, list(T_camera_target_true))
    return np.asarray(np.linalg.inv(J.T @ J)[:6, :6], dtype=np.float64)


def _assignment_at(
    pd: PoseData, T_camera_target: RigidTransform, T_camera_laser: RigidTransform, target: Target
) -> tuple[int, int]:
    n_c = target.normals() @ T_camera_target.R.T
    d_c = target.plane_offsets() + n_c @ T_camera_target.t
    cost = []
    for assign in ((0, 1), (1, 0)):
        c = 0.0
        for w in range(2):
            pc = T_camera_laser.apply(pd.v.wings[w].points_laser)
            c += float(np.sum((pc @ n_c[assign[w]] - d_c[assign[w]]) ** 2))
        cost.append(c)
    return (0, 1) if cost[0] <= cost[1] else (1, 0)
