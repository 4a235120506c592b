"""The near-field blind zone (paper §3.3.3 and §4: about 35 cm for 16 cm between the sensors).

At a short range the scan line lies outside the camera's vertical field of view, because the scan plane is
offset from the camera's centre. :func:`blind_zone_range` computes that range from the calibration by
projecting points of the scan plane with the full camera model; :class:`BlindZone` tabulates it over the
bearings of the horizontal field of view for the pipeline's per-person flag (``in_blind_zone``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

FloatArray = npt.NDArray[np.float64]

__all__ = ["BlindZone", "blind_zone_range", "blind_zone_ranges", "optical_axis_bearing"]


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

    def at(self, bearing_rad: float) -> float:
        """Blind-zone range at a bearing (REP-103, radians), metres; outside the table: along the axis."""
        c = float(self._bearings[self._bearings.size // 2])
        b = (bearing_rad - c + np.pi) % (2 * np.pi) - np.pi + c
        if b < self._bearings[0] or b > self._bearings[-1] or self._fin.size == 0:
            return self.along_axis_m
        return float(np.interp(b, self._bearings[self._fin], self._ranges[self._fin]))
