"""Laser side of the extrinsic calibration (paper §3.3.1): find the V target in a 2D scan.

Pipeline (:func:`detect_v`):

1. Beams inside the camera's horizontal field of view, computed from the camera model and a rough guess of
   ``T_camera_laser`` (default :data:`NOMINAL_T_CAMERA_LASER`: the camera looks along the laser's +x), plus a
   margin. ``T_camera_laser_guess=None`` uses the whole scan (any coverage up to 360°).
2. Range gate ``[range_min, range_max]`` and an optional intensity gate.
3. Mixed pixels / edge artefacts: a beam whose range agrees with neither its left nor its right neighbours
   (linear extrapolation from two beams on each side) is set invalid, as are isolated beams.
4. Segmentation at depth jumps (``max(jump_min, jump_beams * r * |angle_increment|)``); segments separated
   by beams that look through a slit (a hinge gap: farther or no return, nothing nearer) are joined; the
   gap allowed grows with the target's slit (the plates' inner edges' distance from the hinge axis).
5. V fit: the split into two total-least-squares lines with the smallest residual (all splits, O(n) with
   prefix sums), then per-wing robust refits. Apex = intersection of the two lines (sub-beam accuracy).
   Outer end points: the last beam whose echo lies on the line, moved outwards by half a beam plus half the
   beam's footprint (:class:`LaserFeatureConfig`), intersected with the fitted line; their along-line
   standard deviation is ``spacing / sqrt(12)`` (uniform over one beam).
6. Rejection of V-like clutter (room corners, furniture): opening angle against the target's, straightness,
   wing lengths against the target's geometry, concavity towards the sensor and a depth discontinuity (to
   something farther, or no return) beyond both outer ends.

All points are in the laser frame (x forward, y left, z up; the scan plane is z = 0), metres.
The module is shared with the NoIR-assisted method (issue 9).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.target import Target
from lasertherm.errors import InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: The nominal mount: the camera's optical axis (z) along the laser's +x, camera x = laser -y,
#: camera y (down) = laser -z, no offset. ``p_camera = R p_laser``.
NOMINAL_T_CAMERA_LASER = RigidTransform(
    np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]), np.zeros(3)
)


@dataclass(frozen=True)
class LaserFeatureConfig:
    """Thresholds of the laser-side V detection (metres, degrees where named ``_deg``).

    ``beam_footprint``: the beam's angular footprint in beam increments. A beam lies on the target's line
    only when its whole footprint hits the plate, so the plate's edge lies uniformly between
    ``a_last + F/2`` and ``a_last + 1 + F/2`` increments: the end point is taken at ``a_last + (1 + F) / 2``
    (F = 0: point beams, half a beam outwards; R2000-like scanners: F ≈ 1).
    """

    fov_margin_deg: float = 3.0
    range_min: float = 0.3
    range_max: float = 12.0
    min_intensity: float | None = None
    mixed_pixel_threshold: float = 0.04
    jump_min: float = 0.08
    jump_beams: float = 8.0
    max_gap_beams: int = 12
    max_gap_distance: float = 0.12
    slit_margin: float = 1.5
    slit_extra: float = 0.02
    min_points_per_wing: int = 8
    angle_tol_low_deg: float = 9.0
    angle_tol_high_deg: float = 6.0
    max_line_rms: float = 0.015
    min_wing_fraction: float = 0.3
    wing_length_margin: float = 0.05
    max_wing_ratio: float = 5.0
    on_line_sigmas: float = 4.0
    beam_footprint: float = 1.0
    check_target_fit: bool = True


@dataclass(frozen=True)
class Wing:
    """One straight wing of the V in the scan.

    Attributes:
        points_laser: (N, 3) the wing's points (z = 0), ordered by beam, metres.
        beam_indices: (N,) their beam indices in the scan.
        line_point: (2,) a point of the fitted line (centroid), metres.
        direction: (2,) unit direction of the line, pointing from the apex outwards.
        end_laser: (3,) outer end point on the line (edge of the plate), sub-beam accuracy.
        end_sigma: standard deviation of ``end_laser`` along the line, metres.
        rms: RMS orthogonal residual of the points to the line, metres.
        end_beam: beam index of the last beam on the line at the outer end.
    """

    points_laser: Array
    beam_indices: IntArray
    line_point: Array
    direction: Array
    end_laser: Array
    end_sigma: float
    rms: float
    end_beam: int

    @property
    def n_points(self) -> int:
        return int(self.points_laser.shape[0])


@dataclass(frozen=True)
class VObservation:
    """The V target found in one scan.

    ``wings[0]`` holds the beams before the apex in beam order, ``wings[1]`` those after. Which triangle of
    the target each wing lies on is not decided here (the image is needed for that, see
    :mod:`lasertherm.calibration.extrinsics`).

    Attributes:
        stamp_ns: the scan's stamp.
        wings: the two wings in beam order.
        apex_laser: (3,) intersection of the two wing lines, metres.
        opening_angle: angle between the wings at the apex, radians.
        angle_increment: the scan's beam spacing, radians (signed).
        score: lower is better (angle misfit and line residuals, normalised by their tolerances).
    """

    stamp_ns: int
    wings: tuple[Wing, Wing]
    apex_laser: Array
    opening_angle: float
    angle_increment: float
    score: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def points_laser(self) -> Array:
        """(N0 + N1, 3) all wing points, wing 0 first."""
        return np.concatenate([self.wings[0].points_laser, self.wings[1].points_laser])

    @property
    def wing_labels(self) -> IntArray:
        """(N0 + N1,) 0 or 1: the wing of each row of :attr:`points_laser`."""
        return np.concatenate(
            [np.zeros(self.wings[0].n_points, np.int64), np.ones(self.wings[1].n_points, np.int64)]
        )

    @property
    def first_laser(self) -> Array:
        """(3,) outer end of wing 0 (first in beam order)."""
        return self.wings[0].end_laser

    @property
    def last_laser(self) -> Array:
        """(3,) outer end of wing 1 (last in beam order)."""
        return self.wings[1].end_laser

    @property
    def edge_points_laser(self) -> Array:
        """(3, 3) first end, apex, last end — the three edge points of the paper (§3.3.1)."""
        return np.stack([self.first_laser, self.apex_laser, self.last_laser])


# ---- beam selection ------------------------------------------------------------------------------------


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


# ---- segmentation ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Segment:
    idx: IntArray  # positions in the (rolled) beam order
    xy: Array  # (n, 2)


def _segments(r: Array, ang: Array, angle_increment: float, cfg: LaserFeatureConfig) -> list[_Segment]:
    valid = np.flatnonzero(np.isfinite(r))
    if valid.size == 0:
        return []
    xy = np.stack([r[valid] * np.cos(ang[valid]), r[valid] * np.sin(ang[valid])], axis=1)
    step = np.diff(valid)
    dist = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    rr = r[valid]
    thr = np.maximum(cfg.jump_min, cfg.jump_beams * np.minimum(rr[:-1], rr[1:]) * abs(angle_increment))
    breaks = np.flatnonzero((step > 3) | (dist > thr * np.maximum(step, 1)))
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [valid.size]])
    return [_Segment(valid[s:e], xy[s:e]) for s, e in zip(starts, ends, strict=True) if e - s >= 2]


def _candidates(
    segs: list[_Segment], r: Array, angle_increment: float, cfg: LaserFeatureConfig, slit: float = 0.0
) -> list[_Segment]:
    """Every segment, and every pair joined across a slit (beams seeing farther / nothing in between).

    Two segments are joined if the gap between them is at most ``max(max_gap_beams, beams(slit_allow))``
    beams and ``max(max_gap_distance, slit_allow)`` metres, where ``slit_allow = slit_margin * slit +
    slit_extra`` for the target's hinge slit ``slit`` (0: no slit) and ``beams(d) = d / (r |da|) + 3`` at
    the nearer end's range ``r`` (two mixed pixels and rounding)."""
    out = list(segs)
    allow = cfg.slit_margin * slit + cfg.slit_extra if slit > 0 else 0.0
    max_dist = max(cfg.max_gap_distance, allow)
    never = cfg.max_gap_beams
    if allow > 0:
        never = max(never, int(np.ceil(allow / (max(cfg.range_min, 0.05) * abs(angle_increment)))) + 3)
    for i, a in enumerate(segs):
        for b in segs[i + 1 :]:
            gap = int(b.idx[0] - a.idx[-1])
            if gap > never:
                break
            near = min(r[a.idx[-1]], r[b.idx[0]])
            limit = cfg.max_gap_beams
            if allow > 0:
                limit = max(limit, int(np.ceil(allow / (near * abs(angle_increment)))) + 3)
            if gap > limit:
                continue
            if np.linalg.norm(b.xy[0] - a.xy[-1]) > max_dist:
                continue
            between = r[a.idx[-1] + 1 : b.idx[0]]
            with np.errstate(invalid="ignore"):
                if np.any(np.isfinite(between) & (between < near + cfg.jump_min)):
                    continue  # something nearer in between: not a slit
            out.append(_Segment(np.concatenate([a.idx, b.idx]), np.concatenate([a.xy, b.xy])))
    return out


# ---- line fitting ------------------------------------------------------------------------------------------


def _tls_sse_prefix(xy: Array) -> tuple[Array, Array]:
    """SSE of the TLS line through ``xy[:k]`` for every k (index k), and through ``xy[k:]``."""
    n = xy.shape[0]
    x, y = xy[:, 0] - xy[:, 0].mean(), xy[:, 1] - xy[:, 1].mean()

    def sse(cx: Array, cy: Array, cxx: Array, cxy: Array, cyy: Array, cnt: Array) -> Array:
        with np.errstate(invalid="ignore", divide="ignore"):
            sxx = cxx - cx * cx / cnt
            syy = cyy - cy * cy / cnt
            sxy = cxy - cx * cy / cnt
            tr = sxx + syy
            det = sxx * syy - sxy * sxy
            lam = tr / 2 - np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
        return np.where(cnt >= 2, np.maximum(lam, 0.0), 0.0)

    z = np.zeros(1)
    cx = np.concatenate([z, np.cumsum(x)])
    cy = np.concatenate([z, np.cumsum(y)])
    cxx = np.concatenate([z, np.cumsum(x * x)])
    cxy = np.concatenate([z, np.cumsum(x * y)])
    cyy = np.concatenate([z, np.cumsum(y * y)])
    cnt = np.arange(n + 1, dtype=np.float64)
    left = sse(cx, cy, cxx, cxy, cyy, cnt)
    right = sse(cx[-1] - cx, cy[-1] - cy, cxx[-1] - cxx, cxy[-1] - cxy, cyy[-1] - cyy, n - cnt)
    return left, right


def fit_line(xy: Array) -> tuple[Array, Array, float]:
    """Total least squares line: ``(centroid (2,), unit direction (2,), rms orthogonal residual)``."""
    c = xy.mean(axis=0)
    d = xy - c
    _, _, vt = np.linalg.svd(d, full_matrices=False)
    direction = vt[0]
    res = d @ np.array([-direction[1], direction[0]])
    return c, direction, float(np.sqrt(np.mean(res * res)))


def _robust_line(xy: Array, sigmas: float = 3.0) -> tuple[Array, Array, float, BoolArray]:
    keep = np.ones(xy.shape[0], dtype=np.bool_)
    c, d, rms = fit_line(xy)
    for _ in range(3):
        nrm = np.array([-d[1], d[0]])
        res = np.abs((xy - c) @ nrm)
        mad = 1.4826 * float(np.median(res)) * 1.25 + 1e-4
        new = res <= sigmas * max(mad, rms * 0.5, 1e-4)
        if new.sum() < 3 or np.array_equal(new, keep):
            break
        keep = new
        c, d, rms = fit_line(xy[keep])
    return c, d, rms, keep


def _intersect_lines(c0: Array, d0: Array, c1: Array, d1: Array) -> Array | None:
    A = np.array([[d0[0], -d1[0]], [d0[1], -d1[1]]])
    if abs(np.linalg.det(A)) < 1e-9:
        return None
    s = np.linalg.solve(A, c1 - c0)
    return np.asarray(c0 + s[0] * d0, dtype=np.float64)


def _ray_line(theta: float, c: Array, d: Array) -> Array | None:
    """Intersection of the ray ``t (cos theta, sin theta)``, t > 0, with the line ``c + s d``."""
    p = _intersect_lines(np.zeros(2), np.array([np.cos(theta), np.sin(theta)]), c, d)
    if p is None or p @ np.array([np.cos(theta), np.sin(theta)]) <= 0:
        return None
    return p


# ---- target geometry --------------------------------------------------------------------------------------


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


# ---- V detection ----------------------------------------------------------------------------------------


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
        wings.append(
            Wing(
                points_laser=pts,
                beam_indices=np.asarray(pos % n_total, dtype=np.int64),
                line_point=c,
                direction=d,
                end_laser=np.array([end[0], end[1], 0.0]),
                end_sigma=float(np.hypot(spacing / np.sqrt(12.0), rms)),
                rms=float(rms),
                end_beam=beam % n_total,
            )
        )
    w0, w1 = wings
    opening = float(np.arccos(np.clip(w0.direction @ w1.direction, -1.0, 1.0)))
    lo = geom.opening - np.deg2rad(cfg.angle_tol_low_deg)
    hi = geom.opening + np.deg2rad(cfg.angle_tol_high_deg)
    if not lo <= opening <= min(hi, np.deg2rad(178.0)):
        return None
    lengths = [float(np.linalg.norm(w.end_laser[:2] - apex)) for w in wings]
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


# ---- placing the scan's V on the target ------------------------------------------------------------------


def hinge_segment(target: Target) -> Array:
    """(2, 3) the hinge axis of a two-plate target (where the planes meet), from its lowest to its highest
    point over the target's vertices, target frame (:meth:`Target.hinge_segment`)."""
    return target.hinge_segment()


def outer_edges(target: Target) -> list[list[Array]]:
    """Per plate, its outer edges (the edges other than the hinge-side one) as (2, 3) end points."""
    return [list(target.outer_edges(k)) for k in range(2)]


_EPS3 = 1e-9 * np.eye(3)


def place_on_edges(
    apex: Array,
    ends: list[Array],
    hinge: Array,
    edges: list[Array],
    rel_tol: float = 0.01,
    abs_tol: float = 0.003,
) -> list[tuple[Array, Array, Array]]:
    """Place the scan's apex on the hinge line and its two end points on two given edges so that their
    mutual distances match the laser's (three unknowns: one parameter per line).

    Args:
        apex, ends: laser-frame points (3,).
        hinge: (2, 3) two points of the hinge line; edges: two (2, 3) edges (one per wing), target frame.
    Returns:
        Every solution ``(apex_t, end0_t, end1_t)`` (target frame) with the points within the segments.
    """
    d = np.array(
        [
            float(np.linalg.norm(ends[0] - apex)),
            float(np.linalg.norm(ends[1] - apex)),
            float(np.linalg.norm(ends[1] - ends[0])),
        ]
    )
    h0, h1 = hinge
    base = np.stack([h0, edges[0][0], edges[1][0]])
    span = np.stack([h1 - h0, edges[0][1] - edges[0][0], edges[1][1] - edges[1][0]])
    ia = np.array([1, 2, 2])
    ib = np.array([0, 0, 1])
    rows = np.arange(3)

    def residual_jac(z: Array) -> tuple[Array, Array]:
        """Residuals ``|P_a - P_b| - d`` of the pairs (end0, apex), (end1, apex), (end1, end0) and their
        Jacobian by the three line parameters."""
        P = base + z[:, None] * span
        diff = P[ia] - P[ib]
        n = np.sqrt(np.sum(diff * diff, axis=1))
        r = n - d
        g = diff / np.maximum(n, 1e-12)[:, None]
        J = np.zeros((3, 3))
        J[rows, ia] = np.sum(g * span[ia], axis=1)
        J[rows, ib] = -np.sum(g * span[ib], axis=1)
        return r, J

    out: list[tuple[Array, Array, Array]] = []
    tol = rel_tol * max(d[0], d[1]) + abs_tol
    for z0 in ([0.5, 0.5, 0.5], [0.25, 0.3, 0.3], [0.75, 0.7, 0.7]):
        z = np.array(z0, dtype=np.float64)
        r = np.zeros(3)
        for _ in range(30):
            r, J = residual_jac(z)
            try:
                step = np.linalg.solve(J.T @ J + _EPS3, -J.T @ r)
            except np.linalg.LinAlgError:
                break
            z = np.clip(z + step, -0.1, 1.1)
            if float(np.max(np.abs(step))) < 1e-10:
                break
        r, _ = residual_jac(z)
        if float(np.max(np.abs(r))) < tol:
            P = base + z[:, None] * span
            cand = (P[0], P[1], P[2])
            if not any(np.linalg.norm(c[0] - cand[0]) < 1e-3 for c in out):
                out.append(cand)
    return out


def fits_target(v: VObservation, target: Target, rel_tol: float = 0.03, abs_tol: float = 0.01) -> bool:
    """True if the V's apex and end points can lie on the target's hinge and outer edges (either wing on
    either triangle) with the laser's mutual distances: rejects V-like clutter of the wrong size."""
    if not target.is_v():
        return True
    hinge = hinge_segment(target)
    oe = outer_edges(target)
    ends = [v.wings[0].end_laser, v.wings[1].end_laser]
    for a0, a1 in ((0, 1), (1, 0)):
        for e0 in oe[a0]:
            for e1 in oe[a1]:
                if place_on_edges(v.apex_laser, ends, hinge, [e0, e1], rel_tol, abs_tol):
                    return True
    return False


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
