"""Still poses in an extrinsic-calibration recording: the target held still, then carried to the next pose.

A scan is *still* when, compared with the scan ``lag_s`` earlier, almost no beam inside the camera's field of
view changed by more than ``max(min_change, k * sigma)`` (``sigma`` = the recording's range noise, estimated
from consecutive scans with the median absolute difference). A thermal frame is still likewise (pixels,
``sigma`` = the frame noise). A still pose is a run of still scans of at least ``min_duration_s`` during which
the thermal frames are still too; the scans and frames of the run (from ``lag_s`` before its first still scan)
are averaged: :func:`lasertherm.calibration.laser_features.average_scans` and
:func:`lasertherm.calibration.thermal_target.average_frames`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.laser_features import NOMINAL_T_CAMERA_LASER, average_scans, fov_mask
from lasertherm.calibration.thermal_target import average_frames
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class StillPoseConfig:
    """Thresholds for the still-pose search (seconds, metres, kelvin, fractions)."""

    lag_s: float = 0.2
    min_duration_s: float = 0.4
    k_sigma: float = 5.0
    min_range_change: float = 0.02
    max_changed_beams: float = 0.02
    min_temperature_change: float = 0.4
    max_changed_pixels: float = 0.002
    max_scans_per_pose: int = 200
    max_frames_per_pose: int = 30


@dataclass(frozen=True)
class StillPose:
    """One still pose: the time interval and the averaged scan and image.

    Attributes:
        index: 0-based pose number in the recording.
        start_ns, end_ns: interval (scan stamps).
        scan: the robust per-beam mean of the scans in the interval.
        image_c: (H, W) mean temperature of the frames in the interval, °C.
        n_scans, n_frames: how many were averaged.
    """

    index: int
    start_ns: int
    end_ns: int
    scan: LaserScan
    image_c: Array
    n_scans: int
    n_frames: int


def _noise(diffs: Array) -> float:
    d = diffs[np.isfinite(diffs)]
    if d.size == 0:
        return 0.0
    return float(np.median(np.abs(d)) / (0.6745 * np.sqrt(2.0)))


def scan_motion(
    scans: Sequence[LaserScan],
    camera: CameraModel | None = None,
    T_camera_laser_guess: RigidTransform | None = NOMINAL_T_CAMERA_LASER,
    config: StillPoseConfig | None = None,
) -> tuple[Array, float]:
    """(N,) fraction of FOV beams that changed against the scan ``lag_s`` earlier (NaN for the first ones),
    and the estimated range noise (m)."""
    cfg = config or StillPoseConfig()
    n = len(scans)
    if n == 0:
        return np.zeros(0), 0.0
    same = [s.n_beams == scans[0].n_beams for s in scans]
    mask = fov_mask(scans[0], camera, T_camera_laser_guess, 5.0)
    R = np.full((n, int(mask.sum())), np.nan)
    for i, s in enumerate(scans):
        if same[i]:
            R[i] = np.where(s.valid, s.ranges, np.nan)[mask]
    sigma = _noise(np.diff(R[: min(n, 400)], axis=0).ravel()) if n > 1 else 0.0
    thr = max(cfg.min_range_change, cfg.k_sigma * sigma)
    stamps = np.array([s.stamp_ns for s in scans], dtype=np.int64)
    lag_ns = int(cfg.lag_s * 1e9)
    j = np.searchsorted(stamps, stamps - lag_ns, side="right") - 1
    frac = np.full(n, np.nan)
    idx = np.flatnonzero((j >= 0) & (j < np.arange(n)))
    if idx.size:
        a, b = R[idx], R[j[idx]]
        fa, fb = np.isfinite(a), np.isfinite(b)
        both = fa & fb
        either = fa | fb
        with np.errstate(invalid="ignore"):
            changed = (both & (np.abs(a - b) > thr)) | (either & ~both)
        n_either = either.sum(axis=1)
        frac[idx] = np.where(n_either > 0, changed.sum(axis=1) / np.maximum(n_either, 1), 0.0)
    return frac, sigma


def frame_motion(
    frames: Sequence[ThermalFrame], config: StillPoseConfig | None = None
) -> tuple[Array, float]:
    """(M,) fraction of pixels that changed against the frame ``lag_s`` earlier, and the noise (K).

    Only pixels finite in both frames count (dead pixels, NaN, are neither changed nor unchanged)."""
    cfg = config or StillPoseConfig()
    m = len(frames)
    if m == 0:
        return np.zeros(0), 0.0
    sub = [np.asarray(f.temperature_c[::2, ::2], dtype=np.float64) for f in frames]
    netd = _noise((sub[1] - sub[0]).ravel()) if m > 1 and sub[0].shape == sub[1].shape else 0.0
    if m > 2 and sub[2].shape == sub[1].shape:
        netd = min(netd, _noise((sub[2] - sub[1]).ravel()))
    thr = max(cfg.min_temperature_change, cfg.k_sigma * netd)
    stamps = np.array([f.stamp_ns for f in frames], dtype=np.int64)
    j = np.searchsorted(stamps, stamps - int(cfg.lag_s * 1e9), side="right") - 1
    frac = np.full(m, np.nan)
    for i in range(m):
        if j[i] < 0 or j[i] >= i or sub[i].shape != sub[j[i]].shape:
            continue
        d = np.abs(sub[i] - sub[j[i]])
        both = np.isfinite(d)
        n_both = int(np.count_nonzero(both))
        frac[i] = float(np.count_nonzero(d[both] > thr)) / n_both if n_both else 1.0
    return frac, netd


def find_still_poses(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    camera: CameraModel | None = None,
    T_camera_laser_guess: RigidTransform | None = NOMINAL_T_CAMERA_LASER,
    config: StillPoseConfig | None = None,
) -> list[StillPose]:
    """The still poses of a recording (scans and frames sorted by stamp), averaged; see the module doc."""
    cfg = config or StillPoseConfig()
    scans = sorted(scans, key=lambda s: s.stamp_ns)
    frames = sorted(frames, key=lambda f: f.stamp_ns)
    if len(scans) < 2 or not frames:
        return []
    sfrac, _ = scan_motion(scans, camera, T_camera_laser_guess, cfg)
    ffrac, _ = frame_motion(frames, cfg)
    sst = np.array([s.stamp_ns for s in scans], dtype=np.int64)
    fst = np.array([f.stamp_ns for f in frames], dtype=np.int64)
    with np.errstate(invalid="ignore"):
        frame_still = ffrac <= cfg.max_changed_pixels
    # a scan is still if its own measure is low and the latest frame at or before it (and after it) is still
    k = np.clip(np.searchsorted(fst, sst, side="right") - 1, 0, len(frames) - 1)
    k2 = np.clip(k + 1, 0, len(frames) - 1)
    with np.errstate(invalid="ignore"):
        still = (sfrac <= cfg.max_changed_beams) & frame_still[k] & frame_still[k2]
    lag_ns = int(cfg.lag_s * 1e9)
    poses: list[StillPose] = []
    i = 0
    n = len(scans)
    while i < n:
        if not still[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and still[j + 1]:
            j += 1
        start_ns = int(sst[i] - lag_ns)
        end_ns = int(sst[j])
        if (end_ns - start_ns) * 1e-9 >= cfg.min_duration_s:
            sel = [s for s in scans[max(0, i - 1) : j + 1] if start_ns <= s.stamp_ns <= end_ns]
            fsel = [f for f in frames if start_ns <= f.stamp_ns <= end_ns]
            if len(sel) > cfg.max_scans_per_pose:
                step = len(sel) / cfg.max_scans_per_pose
                sel = [sel[int(q * step)] for q in range(cfg.max_scans_per_pose)]
            if len(fsel) > cfg.max_frames_per_pose:
                step = len(fsel) / cfg.max_frames_per_pose
                fsel = [fsel[int(q * step)] for q in range(cfg.max_frames_per_pose)]
            shapes = {f.temperature_c.shape for f in fsel}
            if sel and fsel and len(shapes) == 1:
                poses.append(
                    StillPose(
                        index=len(poses),
                        start_ns=start_ns,
                        end_ns=end_ns,
                        scan=average_scans(list(sel)),
                        image_c=average_frames([f.temperature_c for f in fsel]),
                        n_scans=len(sel),
                        n_frames=len(fsel),
                    )
                )
        i = j + 1
    return poses
