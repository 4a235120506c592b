"""Steps 1–3 of the laser side: which beams count, and the mean scan of a still pose.

:func:`fov_mask` (beams inside the camera's horizontal field of view, from the camera model and a rough
``T_camera_laser``), :func:`filtered_ranges` (range and intensity gates: (N,) metres, NaN where invalid),
:func:`remove_mixed_pixels` (beams that agree with neither neighbour), :func:`average_scans` (per-beam robust
mean of the scans of a still pose).
"""

from __future__ import annotations

import warnings

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.laser_features.observation import NOMINAL_T_CAMERA_LASER, LaserFeatureConfig
from lasertherm.errors import InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def fov_mask(
    scan: LaserScan,
    camera: CameraModel | None,
    T_camera_laser_guess: RigidTransform | None = NOMINAL_T_CAMERA_LASER,
    margin_deg: float = 3.0,
) -> BoolArray:
    """(N,) beams inside the camera's horizontal field of view (all beams if camera or guess is None).

    A beam is inside if its point (or, where the beam is invalid, a point 5 m along it) lies in front of the
    camera with ``atan(X/Z)`` within the camera's horizontal field of view
    (:meth:`CameraModel.horizontal_fov`) widened by ``margin_deg``.
    """
    n = scan.n_beams
    if camera is None or T_camera_laser_guess is None:
        return np.ones(n, dtype=np.bool_)
    a = scan.angles
    r = np.where(scan.valid, scan.ranges, 5.0)
    p = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(n)], axis=1)
    pc = T_camera_laser_guess.apply(p)
    left, right = camera.horizontal_fov()
    m = np.deg2rad(margin_deg)
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.arctan2(pc[:, 0], pc[:, 2])
    return np.asarray((pc[:, 2] > 0) & (h >= left - m) & (h <= right + m), dtype=np.bool_)


def _full_circle(scan: LaserScan) -> bool:
    return abs(scan.angle_increment) * scan.n_beams >= 2 * np.pi - 1.5 * abs(scan.angle_increment)


def filtered_ranges(
    scan: LaserScan,
    camera: CameraModel | None = None,
    T_camera_laser_guess: RigidTransform | None = NOMINAL_T_CAMERA_LASER,
    config: LaserFeatureConfig | None = None,
) -> Array:
    """(N,) ranges with NaN for every beam removed by the FOV, range, intensity and mixed-pixel filters."""
    cfg = config or LaserFeatureConfig()
    r = np.where(scan.valid, scan.ranges, np.nan)
    keep = fov_mask(scan, camera, T_camera_laser_guess, cfg.fov_margin_deg)
    with np.errstate(invalid="ignore"):
        keep &= (r >= cfg.range_min) & (r <= cfg.range_max)
        if cfg.min_intensity is not None and scan.intensities.size == scan.n_beams:
            keep &= scan.intensities >= cfg.min_intensity
    r = np.where(keep, r, np.nan)
    return remove_mixed_pixels(r, scan.angle_increment, cfg, wrap=_full_circle(scan))


def remove_mixed_pixels(
    ranges: Array, angle_increment: float, config: LaserFeatureConfig | None = None, wrap: bool = False
) -> Array:
    """Set invalid (NaN) every beam that agrees with neither side's neighbours, and isolated beams.

    For beam ``i`` the left prediction is ``2 r[i-1] - r[i-2]`` (or ``r[i-1]`` if ``r[i-2]`` is invalid), the
    right one likewise; the beam is kept if it is within ``max(threshold, 3 r |da|)`` of either. Mixed
    pixels at a depth edge (a range between foreground and background) agree with neither.
    """
    cfg = config or LaserFeatureConfig()
    r = np.asarray(ranges, dtype=np.float64)
    n = r.size
    if n < 3:
        return np.full(n, np.nan)
    if wrap:
        rp = np.concatenate([r[-2:], r, r[:2]])
    else:
        rp = np.concatenate([[np.nan, np.nan], r, [np.nan, np.nan]])
    c = rp[2:-2]
    l1, l2, r1, r2 = rp[1:-3], rp[:-4], rp[3:-1], rp[4:]
    pred_l = np.where(np.isfinite(l2), 2 * l1 - l2, l1)
    pred_r = np.where(np.isfinite(r2), 2 * r1 - r2, r1)
    thr = np.maximum(cfg.mixed_pixel_threshold, 3.0 * np.abs(c) * abs(angle_increment))
    with np.errstate(invalid="ignore"):
        ok_l = np.abs(c - pred_l) <= thr
        ok_r = np.abs(c - pred_r) <= thr
    # a beam next to its neighbour within the threshold is fine even if the extrapolation is poor
    with np.errstate(invalid="ignore"):
        ok_l |= np.abs(c - l1) <= thr
        ok_r |= np.abs(c - r1) <= thr
    keep = np.isfinite(c) & (ok_l | ok_r)
    return np.where(keep, c, np.nan)


def average_scans(
    scans: list[LaserScan], outlier_distance: float = 0.05, min_fraction: float = 0.5
) -> LaserScan:
    """Per-beam robust mean of scans of a still pose (same beam geometry).

    For each beam: the median of the valid ranges, then the mean of those within ``outlier_distance`` of it;
    NaN if fewer than ``min_fraction`` of the scans agree. The stamp is the middle scan's.

    Raises:
        InputError: ``scans`` is empty.
    """
    if not scans:
        raise InputError("no scans to average (an empty still pose); check the scan topic and its stamps")
    first = scans[0]
    rs = np.stack([np.where(s.valid, s.ranges, np.nan) for s in scans if s.n_beams == first.n_beams])
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(rs, axis=0)
        near = np.abs(rs - med) <= outlier_distance
        cnt = near.sum(axis=0)
        mean = np.where(cnt > 0, np.nansum(np.where(near, rs, 0.0), axis=0) / np.maximum(cnt, 1), np.nan)
    mean = np.where(cnt >= min_fraction * rs.shape[0], mean, np.nan)
    inten = first.intensities
    if inten.size and all(s.intensities.size == inten.size for s in scans):
        inten = np.mean(np.stack([s.intensities for s in scans]), axis=0)
    return LaserScan(
        stamp_ns=scans[len(scans) // 2].stamp_ns,
        angle_min=first.angle_min,
        angle_increment=first.angle_increment,
        ranges=mean,
        intensities=inten,
        range_min=first.range_min,
        range_max=first.range_max,
        frame_id=first.frame_id,
    )
