"""Steps 5–6 of the laser side and the whole pipeline: :func:`detect_v`.

The V fit per candidate segment (:func:`_fit_v`: the best two-line split, robust refits per wing, apex =
line intersection, outer end points moved half a beam plus half a footprint outwards, along-line σ
``spacing / sqrt(12)``), then the rejection of V-like clutter (opening angle, straightness, wing lengths,
concavity towards the sensor, depth discontinuity beyond both ends). Laser frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.laser_features.beams import _full_circle, filtered_ranges
from lasertherm.calibration.laser_features.lines import (
    _candidates,
    _intersect_lines,
    _ray_line,
    _robust_line,
    _Segment,
    _segments,
    _tls_sse_prefix,
)
from lasertherm.calibration.laser_features.observation import (
    NOMINAL_T_CAMERA_LASER,
    LaserFeatureConfig,
    VObservation,
    Wing,
)
from lasertherm.calibration.laser_features.placement import fits_target
from lasertherm.calibration.target import Target
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class _VGeometry:
    opening: float
    max_wing: float
    reach: float
    slit: float = 0.0


def _v_geometry(target: Target) -> _VGeometry:
    opening = target.opening_angle() if target.is_v() else np.deg2rad(150.0)
    # longest possible wing: the largest plate diameter
    span = max(float(np.max(np.linalg.norm(p[:, None] - p[None], axis=2))) for p in target.plates)
    reach = span / 2.0
    slit = 0.0
    if target.is_v():
        reach = max(float(np.max(target.hinge_distances(k))) for k in range(2))
        # the slit: each plate's hinge-side edge lies up to plate_gap(k) from the hinge axis; the scan's two
        # inner ends are at most the sum apart
        slit = sum(target.plate_gap(k) for k in range(2))
    return _VGeometry(float(opening), span, reach, slit if slit > 1e-3 else 0.0)


class _Beams(NamedTuple):
    """The scan as :func:`_fit_v` sees it: ranges (N,) m, angles (N,) rad, angle increment, beam count."""

    r: Array
    ang: Array
    da: float
    n_total: int


def _wing(
    w: int,
    sl: slice,
    line: tuple[Array, Array, float],
    seg: _Segment,
    apex: Array,
    *,
    beams: _Beams,
    cfg: LaserFeatureConfig,
) -> Wing | None:
    """Wing ``w`` (0: the first in beam order, 1: the second) of a V split: its beams ``seg[sl]``, its line
    ``(point, direction, rms)`` oriented from the apex outwards, the outer end (the last beam on the line,
    moved half a beam plus half a footprint outwards, on the line) and its along-line σ; None if the wing is
    not straight, has too few beams on its line, or something nearer lies beyond its end."""
    c, d, rms = line
    r, ang, da, n_total = beams
    m = cfg.min_points_per_wing
    pos = seg.idx[sl]
    xy = seg.xy[sl]
    # orient the direction from the apex outwards
    outer_xy = xy[0] if w == 0 else xy[-1]
    if (outer_xy - apex) @ d < 0:
        d = -d
    if rms > cfg.max_line_rms:
        return None
    nrm = np.array([-d[1], d[0]])
    res = np.abs((xy - c) @ nrm)
    on = res <= max(cfg.on_line_sigmas * rms, 0.004)
    # the outer end: the extreme beam (in beam order) that lies on the line
    on_pos = np.flatnonzero(on)
    if on_pos.size < m:
        return None
    j = int(on_pos[0]) if w == 0 else int(on_pos[-1])
    beam = int(pos[j])
    outward = -1.0 if w == 0 else 1.0
    theta_edge = float(ang[beam] + outward * 0.5 * (1.0 + cfg.beam_footprint) * da)
    end = _ray_line(theta_edge, c, d)
    if end is None:
        return None
    # beyond the end: farther, or nothing (depth discontinuity), never nearer
    nb = beam + int(outward)
    if 0 <= nb < n_total:
        look = r[nb : nb + 3] if outward > 0 else r[max(nb - 2, 0) : nb + 1]
        rng_end = float(np.hypot(*end))
        with np.errstate(invalid="ignore"):
            if np.any(np.isfinite(look) & (look < rng_end - cfg.jump_min)):
                return None
    # along-line sigma: one beam's footprint on the line, uniform
    ray = np.array([np.cos(theta_edge), np.sin(theta_edge)])
    sin_inc = abs(ray[0] * d[1] - ray[1] * d[0])
    spacing = float(np.hypot(*end)) * abs(da) / max(sin_inc, 0.05)
    pts = np.concatenate([xy, np.zeros((xy.shape[0], 1))], axis=1)
    return Wing(
        points_laser=pts,
        beam_indices=np.asarray(pos % n_total, dtype=np.int64),
        line_point=c,
        direction=d,
        end_laser=np.array([end[0], end[1], 0.0]),
        end_sigma=float(np.hypot(spacing / np.sqrt(12.0), rms)),
        rms=float(rms),
        end_beam=beam % n_total,
    )


def _v_opening(w0: Wing, w1: Wing, apex: Array, geom: _VGeometry, cfg: LaserFeatureConfig) -> float | None:
    """The opening angle (rad) of two wings that look like the target's V: opening within the tolerances of
    the target's, wing lengths against its geometry, concave towards the sensor; None otherwise."""
    opening = float(np.arccos(np.clip(w0.direction @ w1.direction, -1.0, 1.0)))
    lo = geom.opening - np.deg2rad(cfg.angle_tol_low_deg)
    hi = geom.opening + np.deg2rad(cfg.angle_tol_high_deg)
    if not lo <= opening <= min(hi, np.deg2rad(178.0)):
        return None
    lengths = [float(np.linalg.norm(w.end_laser[:2] - apex)) for w in (w0, w1)]
    if (
        min(lengths) < cfg.min_wing_fraction * geom.reach
        or max(lengths) > geom.max_wing + cfg.wing_length_margin
    ):
        return None
    if max(lengths) / min(lengths) > cfg.max_wing_ratio:
        return None
    # concave towards the sensor: the apex and the origin lie on opposite sides of the chord
    e0, e1 = w0.end_laser[:2], w1.end_laser[:2]
    ch = e1 - e0
    s_apex = ch[0] * (apex - e0)[1] - ch[1] * (apex - e0)[0]
    s_orig = ch[0] * (-e0)[1] - ch[1] * (-e0)[0]
    if s_apex * s_orig >= 0:
        return None
    return opening


def _fit_v(
    seg: _Segment, r: Array, ang: Array, da: float, geom: _VGeometry, cfg: LaserFeatureConfig, n_total: int
) -> tuple[float, tuple[Wing, Wing], Array, float] | None:
    m = cfg.min_points_per_wing
    n = seg.xy.shape[0]
    if n < 2 * m:
        return None
    left, right = _tls_sse_prefix(seg.xy)
    k_range = np.arange(m, n - m + 1)
    cost = left[k_range] + right[k_range]
    k = int(k_range[int(np.argmin(cost))])
    parts = (slice(0, k), slice(k, n))
    fits = []
    for sl in parts:
        c, d, rms, keep = _robust_line(seg.xy[sl])
        fits.append((c, d, rms, keep))
    apex = _intersect_lines(fits[0][0], fits[0][1], fits[1][0], fits[1][1])
    if apex is None:
        return None
    wings: list[Wing] = []
    for w, (sl, (c, d, rms, _keep)) in enumerate(zip(parts, fits, strict=True)):
        wing = _wing(w, sl, (c, d, rms), seg, apex, beams=_Beams(r, ang, da, n_total), cfg=cfg)
        if wing is None:
            return None
        wings.append(wing)
    w0, w1 = wings
    opening = _v_opening(w0, w1, apex, geom, cfg)
    if opening is None:
        return None
    tol = np.deg2rad(cfg.angle_tol_low_deg)
    score = abs(opening - geom.opening) / tol + (w0.rms + w1.rms) / (2 * cfg.max_line_rms)
    return score, (w0, w1), np.array([apex[0], apex[1], 0.0]), opening


def detect_v(
    scan: LaserScan,
    target: Target,
    camera: CameraModel | None = None,
    T_camera_laser_guess: RigidTransform | None = NOMINAL_T_CAMERA_LASER,
    config: LaserFeatureConfig | None = None,
) -> VObservation | None:
    """Find the V target in one scan; None if no candidate passes the checks.

    Args:
        scan: the scan (typically the average of a still pose, :func:`average_scans`).
        target: the target geometry (opening angle and wing lengths are checked against it).
        camera: restricts the search to the camera's horizontal FOV (with ``T_camera_laser_guess``).
        T_camera_laser_guess: rough extrinsic; default the nominal mount; None = use the whole scan.
        config: thresholds.
    Returns:
        The best :class:`VObservation` (lowest score) or None.
    """
    cfg = config or LaserFeatureConfig()
    geom = _v_geometry(target)
    r_all = filtered_ranges(scan, camera, T_camera_laser_guess, cfg)
    n = scan.n_beams
    da = scan.angle_increment
    shift = 0
    if _full_circle(scan):
        gaps = np.flatnonzero(~np.isfinite(r_all))
        shift = int(gaps[0]) if gaps.size else int(np.argmax(np.abs(np.diff(r_all))) + 1)
    order = (np.arange(n) + shift) % n
    r = r_all[order]
    ang = scan.angle_min + da * (np.arange(n) + shift).astype(np.float64)
    segs = _segments(r, ang, da, cfg)
    best: tuple[float, tuple[Wing, Wing], Array, float] | None = None
    for seg in _candidates(segs, r, da, cfg, geom.slit):
        fit = _fit_v(seg, r, ang, da, geom, cfg, n)
        if fit is None or (best is not None and fit[0] >= best[0]):
            continue
        probe = VObservation(scan.stamp_ns, fit[1], fit[2], fit[3], da)
        if cfg.check_target_fit and not fits_target(probe, target):
            continue
        best = fit
    if best is None:
        return None
    score, wings, apex, opening = best
    if shift:
        wings = tuple(  # type: ignore[assignment]
            Wing(
                w.points_laser,
                np.asarray((w.beam_indices + shift) % n, dtype=np.int64),
                w.line_point,
                w.direction,
                w.end_laser,
                w.end_sigma,
                w.rms,
                (w.end_beam + shift) % n,
            )
            for w in wings
        )
    return VObservation(
        stamp_ns=scan.stamp_ns,
        wings=wings,
        apex_laser=apex,
        opening_angle=opening,
        angle_increment=da,
        score=float(score),
    )
