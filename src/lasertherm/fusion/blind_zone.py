"""The near-field blind zone (paper §3.3.3 and §4: about 35 cm for 16 cm between the sensors).

At a short range the scan line lies outside the camera's vertical field of view, because the scan plane is
offset from the camera's centre. :func:`blind_zone_range` computes that range from the calibration by
projecting points of the scan plane with the full camera model; :class:`BlindZone` tabulates it over the
bearings of the horizontal field of view for the pipeline's per-person flag (``in_blind_zone``), and
:func:`coast_into_blind_zone` carries a person's track into it with the laser alone.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.persons import PersonDetection, cluster_scan, nearest_point
from lasertherm.fusion.tracking import PersonTracker
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "BlindZone",
    "blind_zone_range",
    "blind_zone_ranges",
    "coast_into_blind_zone",
    "optical_axis_bearing",
]


def _in_view(
    camera: CameraModel, T_camera_laser: RigidTransform, p_laser: FloatArray
) -> npt.NDArray[np.bool_]:
    uv, front = camera.project(T_camera_laser.apply(p_laser.reshape(-1, 3)))
    return np.asarray(front & camera.in_image(uv), dtype=np.bool_).reshape(p_laser.shape[:-1])


def optical_axis_bearing(T_camera_laser: RigidTransform) -> float:
    """Bearing (REP-103, radians) of the camera's optical axis projected into the scan plane."""
    z_laser = T_camera_laser.R.T @ np.array([0.0, 0.0, 1.0])
    return float(np.arctan2(z_laser[1], z_laser[0]))


def blind_zone_ranges(
    camera: CameraModel, T_camera_laser: RigidTransform, bearings_rad: npt.ArrayLike, r_max: float = 50.0
) -> FloatArray:
    """Per bearing, the range below which the scan-plane point ``r (cos b, sin b, 0)`` is out of the image.

    Returns (B,) metres: the smallest ``r`` such that every range in ``[r, r_max]`` projects inside the image
    (found on a log grid and refined by bisection to < 0.1 mm); ``inf`` where the bearing is not in view at
    ``r_max``; ``0`` where it is in view down to 1 mm.
    """
    b = np.atleast_1d(np.asarray(bearings_rad, dtype=np.float64))
    d = np.stack([np.cos(b), np.sin(b), np.zeros_like(b)], axis=1)
    rs = np.geomspace(1e-3, r_max, 600)
    vis = _in_view(camera, T_camera_laser, rs[None, :, None] * d[:, None, :])
    out = np.zeros(b.size)
    out[~vis[:, -1]] = np.inf
    todo = np.flatnonzero(vis[:, -1] & ~np.all(vis, axis=1))
    if todo.size:
        # last grid range out of view, per bearing; the boundary lies between it and the next grid range
        last_bad = np.array([np.flatnonzero(~vis[k])[-1] for k in todo])
        lo, hi = rs[last_bad], rs[last_bad + 1]
        dk = d[todo]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            ok = _in_view(camera, T_camera_laser, mid[:, None] * dk)
            hi = np.where(ok, mid, hi)
            lo = np.where(ok, lo, mid)
            if float(np.max(hi - lo)) < 1e-5:
                break
        out[todo] = hi
    return out


def blind_zone_range(camera: CameraModel, T_camera_laser: RigidTransform) -> float:
    """The blind-zone range along the optical axis's bearing, metres (paper: ≈ 0.35 m for 16 cm offset).

    Nearer than this, the scan line leaves the thermal camera's field of view (for an upright rig: its
    vertical field of view), so nothing there gets a temperature.
    """
    return float(blind_zone_ranges(camera, T_camera_laser, [optical_axis_bearing(T_camera_laser)])[0])


class BlindZone:
    """The blind-zone range of one rig along the optical axis (:attr:`along_axis_m`) and per bearing
    (:meth:`at`, interpolated from a table over the horizontal field of view widened by 5°)."""

    def __init__(self, camera: CameraModel, T_camera_laser: RigidTransform) -> None:
        self.along_axis_m = blind_zone_range(camera, T_camera_laser)
        left, right = camera.horizontal_fov()
        axis = optical_axis_bearing(T_camera_laser)
        half = max(abs(left), abs(right)) + np.radians(5.0)
        self._bearings = np.linspace(axis - half, axis + half, 73)
        self._ranges = blind_zone_ranges(camera, T_camera_laser, self._bearings)
        self._fin = np.flatnonzero(np.isfinite(self._ranges))
        # the table's finite part and its ends, once (at() is asked per person and frame)
        self._fin_bearings, self._fin_ranges = self._bearings[self._fin], self._ranges[self._fin]
        self._mid = float(self._bearings[self._bearings.size // 2])
        self._first, self._last = float(self._bearings[0]), float(self._bearings[-1])

    def at(self, bearing_rad: float) -> float:
        """Blind-zone range at a bearing (REP-103, radians), metres; outside the table: along the axis."""
        c = self._mid
        b = (bearing_rad - c + np.pi) % (2 * np.pi) - np.pi + c
        if b < self._first or b > self._last or self._fin.size == 0:
            return self.along_axis_m
        return float(np.interp(b, self._fin_bearings, self._fin_ranges))


def coast_into_blind_zone(  # noqa: C901  (moved from pipeline.py as it was: one loop over tracks and clusters)
    scan: LaserScan,
    persons: list[PersonDetection],
    tracker: PersonTracker,
    cfg: FusionConfig,
    blind_zone: BlindZone,
) -> list[PersonDetection]:
    """Laser-only detections continuing the tracks not matched in this frame into the blind zone, where
    nothing has a temperature: per unmatched track the person-sized cluster of ``scan`` nearest to its
    centroid within the track's gate whose nearest point is inside the blind zone (``FusionConfig
    .coast_blind_zone``; ``persons``: this frame's detections, whose beams are taken). Continues those
    tracks in ``tracker``."""
    out: list[PersonDetection] = []
    if all(tr.last_stamp_ns == scan.stamp_ns for tr in tracker.tracks):
        return out  # every track was matched (the scan's clusters are not needed)
    clusters = cluster_scan(scan, cfg)
    n_cl = int(clusters.starts.size)
    if n_cl == 0 or clusters.vidx.size == 0:
        return out
    taken = [(p.beam_first, p.beam_last) for p in persons if p.range_m is not None]
    for tr in tracker.tracks:
        if tr.last_stamp_ns == scan.stamp_ns:
            continue
        cx, cy = float(tr.centroid_laser[0]), float(tr.centroid_laser[1])
        i = round((np.arctan2(cy, cx) - scan.angle_min) / scan.angle_increment) % scan.n_beams
        pos = min(int(np.searchsorted(clusters.vidx, i)), clusters.vidx.size - 1)
        k0 = int(clusters.labels[pos])
        gate = tracker.gate(tr, scan.stamp_ns)
        best: tuple[float, PersonDetection] | None = None
        for k in range(max(0, k0 - 2), min(n_cl, k0 + 3)):
            a, r = clusters.points(scan, k)
            first, last = int(clusters.vidx[clusters.starts[k]]), int(clusters.vidx[clusters.ends[k] - 1])
            if r.size < 3 or any(f <= last and first <= l_ for f, l_ in taken):
                continue
            x, y = r * np.cos(a), r * np.sin(a)
            width = float(np.hypot(x[-1] - x[0], y[-1] - y[0]))
            if not (cfg.min_width_m <= width <= cfg.max_width_m):
                continue
            cen = np.array([float(x.sum()) / x.size, float(y.sum()) / y.size])
            d = float(np.hypot(cen[0] - cx, cen[1] - cy))
            if d > gate:
                continue
            rng, bearing = nearest_point(a, r, cfg.front_depth_m)
            if rng >= blind_zone.at(bearing):
                continue
            det = PersonDetection(
                range_m=rng,
                bearing_rad=bearing,
                temperature_c=tr.temperature_c,
                width_m=width,
                centroid_laser=cen,
                beam_first=first,
                beam_last=last,
                n_beams=int(r.size),
                n_core=0,
                raw_min_range_m=float(np.min(r)),
                in_blind_zone=True,
                range_source="laser",
            )
            if best is None or d < best[0]:
                best = (d, det)
        if best is not None:
            tracker.continue_track(tr, best[1], scan.stamp_ns)
            taken.append((best[1].beam_first, best[1].beam_last))
            out.append(best[1])
    return out
