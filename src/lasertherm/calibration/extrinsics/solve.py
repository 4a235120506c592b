"""The target method on a recording: features per still pose, then the steps in order.

:func:`calibrate_extrinsics_from_target` (scans + thermal frames + camera + target → ``ExtrinsicsResult``):
still poses (:mod:`lasertherm.calibration.still_poses`), features per pose (:func:`extract_pose`), then
:func:`solve_extrinsics`: initial estimates (:mod:`.start`), joint solve with outlier-pose rejection from
each (:func:`_solve_from`, :mod:`.joint`), the ambiguity check between rival solutions, the model check,
honest covariance and degeneracy check (:mod:`.check`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from lasertherm.calibration.extrinsics.check import (
    _misfit_message,
    _residual_stats,
    degeneracy_check,
    honest_covariance,
)
from lasertherm.calibration.extrinsics.data import ExtrinsicsConfig, ExtrinsicsResult, PoseData
from lasertherm.calibration.extrinsics.joint import _Solution, _solve, _type_rms
from lasertherm.calibration.extrinsics.model import _Pose, _Problem, _wing_points, keep_plate_points
from lasertherm.calibration.extrinsics.start import choose_hypotheses, initial_estimates
from lasertherm.calibration.laser_features import detect_v
from lasertherm.calibration.still_poses import StillPose, find_still_poses
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import OutlineModel, outline_model, plate_pose_candidates
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame


def extract_pose(
    pose: StillPose,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    config: ExtrinsicsConfig,
    label: str | None = None,
) -> PoseData | str:
    """Features of one still pose, or the reason why it cannot be used."""
    name = label or f"pose {pose.index}"
    v = detect_v(pose.scan, target, camera, config.T_camera_laser_guess, config.laser)
    if v is None:
        return "scan side: no V target in the scan (no two straight wings at the target's opening angle)"
    cands = plate_pose_candidates(pose.image_c, camera, target, outline, config.thermal)
    if isinstance(cands, str):
        return f"image side: {cands}"
    return PoseData(name, pose.scan.stamp_ns, v, None, tuple(cands))


def _consistent_hypotheses(
    poses: Sequence[PoseData],
    T_camera_laser_init: RigidTransform,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    *,
    cfg: ExtrinsicsConfig,
    rej: list[tuple[str, str]],
) -> list[_Pose]:
    """Per pose the best hypothesis at ``T_camera_laser_init`` (:func:`choose_hypotheses`); poses that fit
    far worse than the others (``max_initial_rms``, ``outlier_factor``) are appended to ``rej``."""
    work: list[_Pose] = []
    chosen = choose_hypotheses(poses, T_camera_laser_init, camera, target, outline, cfg)
    med = float(np.median([r for _, r in chosen])) if chosen else 0.0
    for P, rms in chosen:
        if rms > max(cfg.max_initial_rms, cfg.outlier_factor * 2 * med):
            rej.append((P.data.label, f"laser and image disagree with the other poses (RMS {rms:.0f} σ)"))
        else:
            work.append(P)
    return work


def _refilter_plate_points(
    work: list[_Pose],
    sol: _Solution,
    T_camera_laser_init: RigidTransform,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    *,
    cfg: ExtrinsicsConfig,
) -> tuple[_Solution, RigidTransform]:
    """The plate points again, at the joint solution ``sol`` (the initial estimate can be a centimetre off);
    if that changes any pose's points, solve again from ``sol``. Returns the solution and its start."""
    before = [sum(q.shape[0] for q in P.pts) for P in work]
    for k, P in enumerate(work):
        P.pts = [_wing_points(P.data.v, w, cfg.end_trim_beams) for w in range(2)]
        keep_plate_points(P, sol.T_camera_laser, sol.T_camera_target[k], target, cfg)
    if before != [sum(q.shape[0] for q in P.pts) for P in work]:
        for k in range(len(work)):
            work[k].T_camera_target_init = sol.T_camera_target[k]
        T_camera_laser_init = sol.T_camera_laser
        problem = _Problem(work, target, outline, camera)
        sol = _solve(problem, T_camera_laser_init, [p.T_camera_target_init for p in work], cfg)
    return sol, T_camera_laser_init


def _worst_outlier_pose(sol: _Solution, cfg: ExtrinsicsConfig) -> tuple[int, float] | None:
    """The pose whose normalised RMS residual is the largest above ``max(outlier_min_rms, outlier_factor ·
    median)``, with that RMS; None if no pose is above."""
    pose_rms = np.array([np.sqrt(np.mean(np.concatenate(list(r.values())) ** 2)) for r in sol.per_pose])
    limit = max(cfg.outlier_min_rms, cfg.outlier_factor * float(np.median(pose_rms)))
    bad = np.flatnonzero(pose_rms > limit)
    if bad.size == 0:
        return None
    worst = int(bad[np.argmax(pose_rms[bad])])
    return worst, float(pose_rms[worst])


def _solve_from(
    T_camera_laser_init: RigidTransform,
    poses: Sequence[PoseData],
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    cfg: ExtrinsicsConfig,
    rej: list[tuple[str, str]],
) -> tuple[_Solution, list[_Pose], list[tuple[str, str]]]:
    """Hypotheses per pose, joint solve and outlier-pose rejection from one initial ``T_camera_laser``."""
    work = _consistent_hypotheses(poses, T_camera_laser_init, camera, target, outline, cfg=cfg, rej=rej)
    sol: _Solution | None = None
    refiltered = False
    for _ in range(4):
        if len(work) < cfg.min_poses:
            raise CalibrationError(
                f"only {len(work)} consistent still pose(s) remain (need at least {cfg.min_poses}); "
                "record more poses with the whole target in the image and in the scan"
            )
        problem = _Problem(work, target, outline, camera)
        sol = _solve(problem, T_camera_laser_init, [p.T_camera_target_init for p in work], cfg)
        if not refiltered:
            refiltered = True
            sol, T_camera_laser_init = _refilter_plate_points(
                work, sol, T_camera_laser_init, camera, target, outline, cfg=cfg
            )
        outlier = _worst_outlier_pose(sol, cfg)
        if outlier is None:
            break
        worst, rms = outlier
        rej.append((work[worst].data.label, f"outlier (normalised RMS residual {rms:.1f})"))
        T_camera_laser_init = sol.T_camera_laser
        for k in range(len(work)):
            work[k].T_camera_target_init = sol.T_camera_target[k]
        del work[worst]
        sol = None
    if sol is None:
        problem = _Problem(work, target, outline, camera)
        sol = _solve(problem, T_camera_laser_init, [p.T_camera_target_init for p in work], cfg)
    return sol, work, rej


def _runs_from_seeds(
    poses: Sequence[PoseData],
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    cfg: ExtrinsicsConfig,
    rejected: Sequence[tuple[str, str]],
) -> list[tuple[_Solution, list[_Pose], list[tuple[str, str]]]]:
    """:func:`_solve_from` every initial estimate (:func:`initial_estimates`), best fit (χ²/dof) first; a
    start that fails is skipped unless it is the only one."""
    seeds = initial_estimates(poses, target, outline, cfg)
    runs = []
    for T_seed, _ in seeds:
        try:
            runs.append(_solve_from(T_seed, poses, camera, target, outline, cfg, list(rejected)))
        except CalibrationError:
            if len(seeds) == 1:
                raise
    if not runs:
        raise CalibrationError(
            "no consistent solution: the poses' laser and image features disagree; check the target file"
        )
    runs.sort(key=lambda r: r[0].chi2 / r[0].dof)
    return runs


def _refuse_ambiguous(sol: _Solution, other: _Solution, cfg: ExtrinsicsConfig) -> None:
    """:class:`CalibrationError` if the rival solution ``other`` is far from ``sol`` (0.5°, 1 cm) and fits
    almost as well (χ²/dof within ``ambiguity_ratio``): the poses do not decide between them."""
    far = (
        sol.T_camera_laser.rotation_angle_to(other.T_camera_laser) > np.deg2rad(0.5)
        or sol.T_camera_laser.translation_distance_to(other.T_camera_laser) > 0.01
    )
    if far and other.chi2 / other.dof < cfg.ambiguity_ratio * sol.chi2 / sol.dof:
        dz = float(np.linalg.norm(sol.T_camera_laser.t - other.T_camera_laser.t) * 1000.0)
        raise CalibrationError(
            "the poses fit two different extrinsics equally well (they differ by "
            f"{np.rad2deg(sol.T_camera_laser.rotation_angle_to(other.T_camera_laser)):.2f}° and "
            f"{dz:.0f} mm: the scan height "
            "above or below the target's middle is ambiguous when all poses are at one tilt); tilt the "
            "target about its horizontal axis (lean it towards and away from the sensors) at some poses"
        )


def solve_extrinsics(
    poses: Sequence[PoseData],
    camera: CameraModel,
    target: Target,
    config: ExtrinsicsConfig | None = None,
    rejected: Sequence[tuple[str, str]] = (),
    check_degeneracy: bool = True,
    check_model: bool = True,
) -> ExtrinsicsResult:
    """Initial estimate, joint robust solve, outlier poses, model check (misfit far beyond the noise:
    refused naming the suspect input), honest covariance (:func:`honest_covariance`), degeneracy check."""
    cfg = config or ExtrinsicsConfig()
    outline = outline_model(target)
    if len(poses) < cfg.min_poses:
        raise CalibrationError(
            f"only {len(poses)} usable still pose(s) with the target seen by laser and camera (need at least "
            f"{cfg.min_poses}); record more poses, holding the target still for a second at each"
        )
    runs = _runs_from_seeds(poses, camera, target, outline, cfg, rejected)
    sol, work, rej = runs[0]
    if len(runs) > 1:
        _refuse_ambiguous(sol, runs[1][0], cfg)
    kinds = _type_rms(sol.per_pose)
    cov, factor = honest_covariance(sol)
    if check_model and (max(kinds.values()) > cfg.misfit_refuse or factor > cfg.max_inflation):
        raise CalibrationError(_misfit_message(work, sol, kinds, factor, camera, target, outline, cfg))
    if check_degeneracy:
        reason = degeneracy_check(sol.cov * max(1.0, sol.chi2 / sol.dof), cfg)
        if reason is not None:
            raise CalibrationError(reason)
    notes: list[str] = []
    if factor > cfg.note_inflation:
        notes.append(
            f"σ inflated up to {factor:.1f}x over the noise model (residual misfit in noise units: laser "
            f"plane {kinds['plane']:.1f}, scan ends {kinds['end']:.1f}, image edges {kinds['edge']:.1f}; "
            "pose-to-pose scatter): the data agree less well than their noise says; a camera file or target "
            "file slightly off does this"
        )
    sig = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sigma = np.concatenate([np.rad2deg(sig[:3]), sig[3:] * 1000.0])
    info_eig = np.linalg.eigvalsh(np.linalg.pinv(sol.cov))
    return ExtrinsicsResult(
        T_camera_laser=sol.T_camera_laser,
        covariance=cov,
        sigma=sigma,
        T_camera_target=tuple(sol.T_camera_target),
        poses_used=tuple(p.data.label for p in work),
        poses_rejected=tuple(rej),
        residuals=_residual_stats(work, sol),
        information_eigen=np.asarray(info_eig, dtype=np.float64),
        pose_data=tuple(
            replace(p.data, candidates=(p.cand,) if p.cand is not None else p.data.candidates) for p in work
        ),
        pose_residuals=tuple(sol.per_pose),
        notes=tuple(notes),
        inflation=factor,
    )


def match_truth_poses(
    result: ExtrinsicsResult, candidates_true: Sequence[RigidTransform], target: Target
) -> list[RigidTransform]:
    """For each used pose, the true ``T_camera_target`` nearest in time order/space (helper for benchmarks):
    ``candidates_true`` are all true poses; the nearest in translation to the solved one is taken."""
    out = []
    for T in result.T_camera_target:
        d = [T.translation_distance_to(Tt) for Tt in candidates_true]
        out.append(candidates_true[int(np.argmin(d))])
    return out


def calibrate_extrinsics_from_target(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    camera: CameraModel,
    target: Target,
    config: ExtrinsicsConfig | None = None,
    progress: Callable[[str], Any] | None = None,
) -> ExtrinsicsResult:
    """``T_camera_laser`` by the target method on a recording: still poses, features, joint solve.

    (Was ``calibrate_target``, which is kept as a deprecated alias.)

    Raises :class:`CalibrationError` (one-line reason) when the recording holds too few usable poses, no
    target, or a degenerate set of poses.
    """
    cfg = config or ExtrinsicsConfig()
    if not scans:
        raise CalibrationError("the recording has no laser scans; check --scan-topic")
    if not frames:
        raise CalibrationError("the recording has no thermal frames; check --thermal-topic")
    h, w = frames[0].temperature_c.shape
    camera.with_size_check(w, h, "the thermal frames")
    outline = outline_model(target)
    still = find_still_poses(scans, frames, camera, cfg.T_camera_laser_guess, cfg.still)
    if progress:
        progress(f"{len(still)} still pose(s) found")
    if not still:
        raise CalibrationError(
            "no still poses in the recording (the scene never stays still for "
            f"{cfg.still.min_duration_s:g} s); hold the target still for a second at each pose"
        )
    data: list[PoseData] = []
    rejected: list[tuple[str, str]] = []
    for sp in still:
        got = extract_pose(sp, camera, target, outline, cfg)
        if isinstance(got, str):
            rejected.append((f"pose {sp.index}", got))
        else:
            data.append(got)
    if not data:
        reasons = sorted({r for _, r in rejected})
        raise CalibrationError(
            f"the target was found in none of the {len(still)} still poses ({'; '.join(reasons)}); check the "
            "target file, that the target is heated and inside the camera's view and the scan"
        )
    return solve_extrinsics(data, camera, target, cfg, rejected)
