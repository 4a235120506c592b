"""Steps 5–6 of the NoIR method and the method on a recording.

Per still pose (:func:`observe_pose`): the NoIR image's three points, the thermal outline, the scan's three
3D edge points (laser frame, metres) paired left to right (:class:`NoirPose`); all poses' points mapped
into the thermal image (:func:`map_pose`) and one PnP over all pairs (:func:`solve_noir`:
:class:`NoirResult`). :func:`calibrate_noir` runs it on a recording (scans, thermal frames, NoIR images)
and returns an :class:`lasertherm.calibration.extrinsics.ExtrinsicsResult` like the target method.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.extrinsics import ExtrinsicsResult, PoseData
from lasertherm.calibration.laser_features import (
    VObservation,
    detect_v,
)
from lasertherm.calibration.noir.config import Mapping, NoirConfig
from lasertherm.calibration.noir.image import NoirImageObservation, observe_noir_image
from lasertherm.calibration.noir.lines import _to_uv, _to_xy
from lasertherm.calibration.noir.mapping import (
    RigGeometry,
    affine_map_half,
    apply_homography,
    match_outlines,
    plane_homography,
    refine_rig,
    rig_geometry,
)
from lasertherm.calibration.pnp import PnPResult, solve_pnp
from lasertherm.calibration.still_poses import StillPose, find_still_poses
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import (
    ThermalObservation,
    detect_target,
)
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import Image, LaserScan, ThermalFrame

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class NoirPose:
    """One still pose of the NoIR method.

    Attributes:
        label: pose name (``pose<k>``).
        noir: the NoIR image observation.
        thermal: the thermal outline.
        perm: thermal corner index of each NoIR corner (:func:`match_outlines`).
        v: the laser-side V.
        p_laser: (3, 3) laser edge points in left-to-right image order (laser frame, metres).
        uv_thermal: (3, 2) their thermal pixels (after the mapping); NaN rows where dropped.
        stamp_ns: header stamp of the pose's (averaged) scan, integer ns.
    """

    label: str
    noir: NoirImageObservation
    thermal: ThermalObservation
    perm: npt.NDArray[np.int64]
    v: VObservation
    p_laser: Array
    uv_thermal: Array = field(default_factory=lambda: np.full((3, 2), np.nan))
    stamp_ns: int = 0


def laser_points_left_to_right(v: VObservation, guess: RigidTransform) -> Array:
    """(3, 3) first/apex/last edge points ordered left to right as the camera sees them (by the sign of the
    camera x of the points under the rough mount ``guess``)."""
    pts = v.edge_points_laser
    xc = guess.apply(pts)
    x = xc[:, 0] / np.maximum(xc[:, 2], 1e-6)
    ends = [0, 2] if x[0] <= x[2] else [2, 0]
    return np.stack([pts[ends[0]], pts[1], pts[ends[1]]])


def observe_pose(
    label: str,
    scan: LaserScan,
    thermal_c: Array,
    noir_gray: Array,
    target: Target,
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    config: NoirConfig | None = None,
) -> NoirPose:
    """Steps 1–3 and 5 for one still pose; raises :class:`CalibrationError` with the reason to reject it."""
    cfg = config or NoirConfig()
    v = detect_v(scan, target, thermal_camera, cfg.T_camera_laser_guess, cfg.laser)
    if v is None:
        raise CalibrationError("no V target in the scan")
    th = detect_target(thermal_c, thermal_camera, target, cfg.thermal)
    if th is None:
        raise CalibrationError("target not found in the thermal image")
    nobs = observe_noir_image(noir_gray, noir_camera, cfg)
    perm = match_outlines(_to_xy(noir_camera, nobs.corners_uv), _to_xy(thermal_camera, th.corners_uv))
    return NoirPose(
        label,
        nobs,
        th,
        perm,
        v,
        laser_points_left_to_right(v, cfg.T_camera_laser_guess),
        stamp_ns=scan.stamp_ns,
    )


def map_pose(
    pose: NoirPose,
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    mapping: Mapping,
    rig: RigGeometry | None = None,
) -> Array:
    """(3, 2) thermal pixels of the pose's three NoIR crossings (NaN where dropped)."""
    nob = pose.noir
    n_uv = nob.corners_uv
    t_uv = pose.thermal.corners_uv[pose.perm]
    n_xy = _to_xy(noir_camera, n_uv)
    t_xy = _to_xy(thermal_camera, t_uv)
    out = np.full((3, 2), np.nan)
    for i in range(3):
        xy = nob.crossings_xy[i]
        if not np.all(np.isfinite(xy)):
            continue
        h_list = [0, 1] if nob.crossing_half[i] < 0 else [int(nob.crossing_half[i])]
        ests = []
        for h in h_list:
            idx = list(nob.halves[h])
            if mapping == "affine":
                uv_n = _to_uv(noir_camera, xy[None])
                ests.append(affine_map_half(n_uv[idx], t_uv[idx], uv_n)[0])
            else:
                if rig is None:
                    raise ValueError("homography mapping needs the rig geometry")
                H = plane_homography(rig, n_xy[idx], t_xy[idx])
                ests.append(_to_uv(thermal_camera, apply_homography(H, xy[None]))[0])
        out[i] = np.mean(ests, axis=0)
    return out


@dataclass(frozen=True)
class NoirResult:
    """Result of the NoIR method.

    Attributes:
        T_camera_laser: the extrinsic.
        pnp: the final PnP (errors, inliers, σ) over the pairs of all used poses.
        poses: the used poses (with their thermal pixels).
        poses_rejected: ``(label, reason)``.
        pair_pose: (N,) index into ``poses`` of each PnP pair.
        mapping: the NoIR -> thermal mapping used.
        rig: the NoIR-thermal relative pose (homography mapping only).
    """

    T_camera_laser: RigidTransform
    pnp: PnPResult
    poses: tuple[NoirPose, ...]
    poses_rejected: tuple[tuple[str, str], ...]
    pair_pose: npt.NDArray[np.int64]
    mapping: Mapping
    rig: RigGeometry | None = None
    method: str = "noir"


def solve_noir(
    poses: Sequence[NoirPose],
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    config: NoirConfig | None = None,
    rejected: Sequence[tuple[str, str]] = (),
) -> NoirResult:
    """Steps 4 and 6: map the crossings of all poses into the thermal image and solve PnP over all pairs."""
    cfg = config or NoirConfig()
    poses = list(poses)
    rej = list(rejected)
    if not poses:
        raise CalibrationError("no usable pose for the NoIR method: " + _reasons(rej))
    rig = None
    if cfg.mapping == "homography":
        n_xy = np.concatenate([_to_xy(noir_camera, p.noir.corners_uv) for p in poses])
        t_xy = np.concatenate([_to_xy(thermal_camera, p.thermal.corners_uv[p.perm]) for p in poses])
        rig = rig_geometry(n_xy, t_xy, threshold=3.0 / thermal_camera.fx)
        plates: list[tuple[Array, Array]] = []
        for p in poses:
            pn = _to_xy(noir_camera, p.noir.corners_uv)
            pt = _to_xy(thermal_camera, p.thermal.corners_uv[p.perm])
            plates.extend((pn[list(h)], pt[list(h)]) for h in p.noir.halves)
        rig = refine_rig(rig, plates)
    mapped = []
    P, UV, owner = [], [], []
    for k, p in enumerate(poses):
        uv = map_pose(p, thermal_camera, noir_camera, cfg.mapping, rig)
        mapped.append(NoirPose(p.label, p.noir, p.thermal, p.perm, p.v, p.p_laser, uv))
        ok = np.all(np.isfinite(uv), axis=1)
        P.append(p.p_laser[ok])
        UV.append(uv[ok])
        owner.extend([k] * int(ok.sum()))
    Pa, UVa = np.concatenate(P), np.concatenate(UV)
    if Pa.shape[0] < 6:
        raise CalibrationError(
            f"only {Pa.shape[0]} point pairs from {len(poses)} pose(s); the NoIR method needs 3 poses or more"
        )
    res = solve_pnp(Pa, UVa, thermal_camera, config=cfg.pnp, T_camera_laser_guess=cfg.T_camera_laser_guess)
    return NoirResult(
        T_camera_laser=res.T_camera_laser,
        pnp=res,
        poses=tuple(mapped),
        poses_rejected=tuple(rej),
        pair_pose=np.asarray(owner, dtype=np.int64),
        mapping=cfg.mapping,
        rig=rig,
    )


def _reasons(rej: Sequence[tuple[str, str]]) -> str:
    if not rej:
        return "none found"
    reasons: dict[str, int] = {}
    for _, r in rej:
        reasons[r] = reasons.get(r, 0) + 1
    return "; ".join(f"{r} ({n}x)" for r, n in reasons.items())


def average_images(images: Sequence[Image]) -> Array:
    """(H, W) float mean of the gray images of a still pose."""
    return np.asarray(np.mean(np.stack([np.asarray(i.gray(), dtype=np.float64) for i in images]), axis=0))


def observe_recording(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    noir_images: Sequence[Image],
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    target: Target,
    config: NoirConfig | None = None,
    progress: Callable[[str], Any] | None = None,
) -> tuple[list[NoirPose], list[tuple[str, str]]]:
    """Still poses (laser + thermal, :func:`lasertherm.calibration.still_poses.find_still_poses`), the mean
    NoIR frame of each, and the features of every pose: ``(poses, rejected (label, reason))``."""
    cfg = config or NoirConfig()
    if not scans:
        raise CalibrationError("the recording has no laser scans; check --scan-topic")
    if not frames:
        raise CalibrationError("the recording has no thermal frames; check --thermal-topic")
    if not noir_images:
        raise CalibrationError("the recording has no NoIR images; check --noir-topic")
    h, w = frames[0].temperature_c.shape
    thermal_camera.with_size_check(w, h, "the thermal frames")
    noir_camera.with_size_check(noir_images[0].width, noir_images[0].height, "the NoIR images")
    still = find_still_poses(scans, frames, thermal_camera, cfg.T_camera_laser_guess, cfg.still)
    if progress:
        progress(f"{len(still)} still pose(s) found")
    if not still:
        raise CalibrationError(
            "no still poses in the recording; hold the target still for a second at each pose"
        )
    noir_sorted = sorted(noir_images, key=lambda i: i.stamp_ns)
    stamps = np.array([i.stamp_ns for i in noir_sorted], dtype=np.int64)
    poses: list[NoirPose] = []
    rejected: list[tuple[str, str]] = []
    for sp in still:
        label = f"pose{sp.index}"
        try:
            poses.append(
                _observe_still(sp, label, noir_sorted, stamps, target, thermal_camera, noir_camera, cfg)
            )
        except CalibrationError as err:
            rejected.append((label, str(err)))
            if progress:
                progress(f"{label}: rejected: {err}")
    return poses, rejected


def calibrate_noir_detailed(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    noir_images: Sequence[Image],
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    target: Target,
    config: NoirConfig | None = None,
    progress: Callable[[str], Any] | None = None,
) -> NoirResult:
    """The whole NoIR method on a recording (:func:`observe_recording` then :func:`solve_noir`), with every
    intermediate result. Raises :class:`CalibrationError` with a one-line reason."""
    cfg = config or NoirConfig()
    poses, rejected = observe_recording(
        scans, frames, noir_images, thermal_camera, noir_camera, target, cfg, progress
    )
    if len(poses) < 3:
        raise CalibrationError(
            f"only {len(poses)} usable pose(s) for the NoIR method (need 3): " + _reasons(rejected)
        )
    return solve_noir(poses, thermal_camera, noir_camera, cfg, rejected)


def _observe_still(
    sp: StillPose,
    label: str,
    noir_sorted: Sequence[Image],
    stamps: npt.NDArray[np.int64],
    target: Target,
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    cfg: NoirConfig,
) -> NoirPose:
    lo = int(np.searchsorted(stamps, sp.start_ns, side="left"))
    hi = int(np.searchsorted(stamps, sp.end_ns, side="right"))
    sel = list(noir_sorted[lo:hi])
    if not sel:
        raise CalibrationError("no NoIR frame during the still pose")
    return observe_pose(
        label, sp.scan, sp.image_c, average_images(sel), target, thermal_camera, noir_camera, cfg
    )


def to_extrinsics_result(result: NoirResult) -> ExtrinsicsResult:
    """The NoIR result in the form every extrinsic method returns (``method="noir"``; σ in degrees about the
    camera axes and millimetres; residuals of the PnP in pixels)."""
    pnp = result.pnp
    e = pnp.errors_px[pnp.inliers]
    residuals: dict[str, float] = {
        "pnp_rmse_px": float(pnp.rmse_px),
        "pnp_median_px": float(np.median(e)),
        "pnp_max_px": float(np.max(e)),
        "pairs": float(pnp.n_pairs),
        "pairs_inliers": float(pnp.n_inliers),
    }
    try:
        info = np.linalg.eigvalsh(np.linalg.inv(pnp.covariance))
    except np.linalg.LinAlgError:
        info = np.zeros(6)
    rejected = list(result.poses_rejected)
    for k, p in enumerate(result.poses):
        n_out = int(np.count_nonzero(~pnp.inliers[result.pair_pose == k]))
        if n_out:
            rejected.append((p.label, f"{n_out} of its image points are RANSAC outliers (kept the rest)"))
    return ExtrinsicsResult(
        T_camera_laser=result.T_camera_laser,
        covariance=pnp.covariance,
        sigma=pnp.sigma_deg_mm,
        T_camera_target=(),
        poses_used=tuple(p.label for p in result.poses),
        poses_rejected=tuple(rejected),
        residuals=residuals,
        information_eigen=np.asarray(info, dtype=np.float64),
        method="noir",
        # per pose: the laser V (for the scan figures) and the PnP errors of its pairs (pixels)
        pose_data=tuple(PoseData(p.label, p.stamp_ns, p.v, p.thermal, ()) for p in result.poses),
        pose_residuals=tuple(
            {"pnp_px": np.asarray(pnp.errors_px[result.pair_pose == k], dtype=np.float64)}
            for k in range(len(result.poses))
        ),
    )


def calibrate_noir(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    noir_images: Sequence[Image],
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    target: Target,
    config: NoirConfig | None = None,
    progress: Callable[[str], Any] | None = None,
) -> ExtrinsicsResult:
    """The NoIR method as ``calibrate-extrinsics --method noir`` runs it: :func:`calibrate_noir_detailed`
    converted by :func:`to_extrinsics_result`."""
    return to_extrinsics_result(
        calibrate_noir_detailed(
            scans, frames, noir_images, thermal_camera, noir_camera, target, config, progress
        )
    )
