"""Project laser beams into the thermal image and sample a temperature per beam.

Every valid beam ``i`` (REP-117, docs/conventions.md) gives the point ``p_laser = r_i (cos a_i, sin a_i, 0)``,
which is mapped into the camera optical frame, ``p_camera = T_camera_laser @ p_laser``, and projected with
the full camera model (:meth:`lasertherm.geometry.camera.CameraModel.project`, distortion included). A beam is
*in view* when ``Z_camera > 0`` and its pixel lies inside the image
(``-0.5 <= u <= W - 0.5``, same for ``v``; pixel (0, 0) is the centre of the top-left pixel).

Temperature sampling (sub-pixel): **bilinear interpolation** between the four pixel centres around
``(u, v)``. The projected spot moves continuously with range and bearing, so bilinear sampling gives a
temperature that is continuous too (nearest-pixel sampling jumps by a whole pixel's worth at body edges and
quantises the body's temperature profile to the 1.6-beam pitch of a 382-px, 62° camera). The camera's own
optics blur more than one pixel, so the interpolation mixes no more than the optics already did. Points in the
outer half-pixel border are clamped to the edge pixels. Where one of the four neighbours is NaN (an invalid
pixel) the nearest pixel's value is used; if that is NaN too the beam's temperature is NaN.

Visibility: the camera sees a beam's spot only if nothing between the camera centre and the spot occludes
it. With the camera mounted a few centimetres above the scanner (paper Fig. 3) the parallax is small and this
module does not test occlusion: a spot hidden from the camera by a nearer object in the scan plane would
get that object's temperature. Near depth edges this is part of the "halo" the person detector rejects
(:mod:`lasertherm.fusion.persons`).

The beams that can possibly be in view depend only on the beam directions, the extrinsics and the camera; a
:class:`BeamProjector` precomputes them once per scan geometry, so that a frame costs only the arithmetic for
those beams (a 62° camera sees about 600 of 3600 beams).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.scan_angles import is_full_turn
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class ProjectedBeams:
    """The beams of one scan that are in view of the camera, in beam order.

    Attributes:
        index: (M,) beam indices into the scan, increasing.
        angle_rad: (M,) beam angles (REP-103, counter-clockwise from the laser's +x), radians.
        range_m: (M,) measured ranges, metres (all valid).
        p_laser: (M, 3) points in the laser frame, metres.
        uv_camera: (M, 2) distorted pixel coordinates in the thermal image.
        temperature_c: (M,) sampled temperature, °C (float32; NaN where the image is invalid).
    """

    index: IntArray
    angle_rad: FloatArray
    range_m: FloatArray
    p_laser: FloatArray
    uv_camera: FloatArray
    temperature_c: npt.NDArray[np.float32]

    @property
    def size(self) -> int:
        return int(self.index.size)

    @classmethod
    def empty(cls) -> ProjectedBeams:
        z = np.zeros(0)
        return cls(
            np.zeros(0, dtype=np.intp), z, z, np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0, np.float32)
        )


def sample_bilinear(image: npt.NDArray[np.float32], uv: FloatArray) -> npt.NDArray[np.float32]:
    """Bilinear samples of ``image`` (H, W) at sub-pixel positions ``uv`` (M, 2) -> (M,) float32.

    ``image[v, u]`` is the value at the pixel centre ``(u, v)``. Positions are clamped to the pixel-centre
    rectangle ``[0, W-1] x [0, H-1]``. With NaN neighbours the nearest pixel's value is returned instead.
    """
    h, w = image.shape
    # clamped to the pixel-centre rectangle (np.clip's values; minimum/maximum cost less per call)
    u = np.minimum(np.maximum(uv[:, 0], 0.0), w - 1.0)
    v = np.minimum(np.maximum(uv[:, 1], 0.0), h - 1.0)
    u0 = np.minimum(u.astype(np.intp), max(w - 2, 0))
    v0 = np.minimum(v.astype(np.intp), max(h - 2, 0))
    fu = u - u0
    fv = v - v0
    flat = np.ascontiguousarray(image).ravel()
    i00 = v0 * w + u0
    du = 1 if w > 1 else 0
    dv = w if h > 1 else 0
    t00 = flat[i00]
    t01 = flat[i00 + du]
    t10 = flat[i00 + dv]
    t11 = flat[i00 + (du + dv)]
    top = t00 + (t01 - t00) * fu
    bottom = t10 + (t11 - t10) * fu
    out = top + (bottom - top) * fv
    bad = np.isnan(out)
    if bad.any():
        un = np.rint(u[bad]).astype(np.intp)
        vn = np.rint(v[bad]).astype(np.intp)
        out[bad] = image[vn, un]
    return np.asarray(out, dtype=np.float32)


class BeamProjector:
    """Projects scans with a fixed beam geometry into one camera; caches the beams that can be in view.

    Args:
        camera: the thermal camera model.
        T_camera_laser: extrinsics, ``p_camera = T_camera_laser @ p_laser``.
    """

    def __init__(self, camera: CameraModel, T_camera_laser: RigidTransform) -> None:
        self.camera = camera
        self.T_camera_laser = T_camera_laser
        self._key: tuple[int, float, float, float, float] | None = None
        self._cand: IntArray = np.zeros(0, dtype=np.intp)
        self._dir_camera: FloatArray = np.zeros((0, 3))
        self._dir_laser: FloatArray = np.zeros((0, 3))
        self._angles: FloatArray = np.zeros(0)

    def _prepare(self, scan: LaserScan) -> None:
        key = (scan.n_beams, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max)
        if key == self._key:
            return
        a = scan.angles
        d_laser = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
        d_camera = d_laser @ self.T_camera_laser.R.T
        # A beam's projection moves along a curve as its range grows; sample the ranges the scanner can
        # measure (log-spaced) and keep each beam that lands in the image at any of them, widened by two
        # beams each side so that no beam between two samples is lost.
        r_lo = max(scan.range_min, 0.02)
        r_hi = scan.range_max if np.isfinite(scan.range_max) else 200.0
        r_hi = max(r_hi, r_lo * 1.01)
        # the 48 ranges and the far limit (the vanishing direction of each beam, 1e6 m) projected in one call
        # (the same element-wise arithmetic as one call per range)
        r_s = np.append(np.geomspace(r_lo, r_hi, 48), 1e6)
        t = self.T_camera_laser.t
        # only beams in front of the camera at some sampled range can land in the image: the others are
        # not projected (``CameraModel.project``'s test of Z, on the same values: a point's Z is
        # ``r d_z + t_z`` however many points are computed with it, and each is projected as it is in a
        # call with all of them)
        z = r_s[:, None] * d_camera[None, :, 2] + t[2]
        ahead = np.flatnonzero(np.any(np.isfinite(z) & (z > 1e-9), axis=0))
        hit = np.zeros(a.size, dtype=bool)
        if ahead.size:
            p = r_s[:, None, None] * d_camera[None, ahead, :] + t
            uv, front = self.camera.project(p.reshape(-1, 3))
            on = (front & self.camera.in_image(uv, margin=-2.0)).reshape(r_s.size, ahead.size)
            hit[ahead] = np.any(on, axis=0)
        idx = np.flatnonzero(hit)
        if idx.size:
            widened = np.zeros(a.size + 4, dtype=bool)
            for k in range(5):
                widened[idx + k] = True
            hit = widened[2:-2]
            if a.size >= 2 and is_full_turn(scan):  # wraps
                hit[:2] |= widened[-2:]
                hit[-2:] |= widened[:2]
        self._cand = np.flatnonzero(hit).astype(np.intp)
        self._dir_camera = np.ascontiguousarray(d_camera[self._cand])
        self._dir_laser = np.ascontiguousarray(d_laser[self._cand])
        self._angles = np.asarray(scan.angle_min + scan.angle_increment * self._cand, dtype=np.float64)
        self._key = key

    def candidates(self, scan: LaserScan) -> IntArray:
        """(C,) increasing scan indices of the beams of ``scan``'s geometry that can be in view."""
        self._prepare(scan)
        return self._cand

    def project(self, scan: LaserScan, temperature_c: npt.NDArray[np.float32] | None) -> ProjectedBeams:
        """The scan's in-view beams with pixels and (if ``temperature_c`` (H, W) is given) temperatures."""
        self._prepare(scan)
        cand = self._cand
        if cand.size == 0:
            return ProjectedBeams.empty()
        r = scan.ranges[cand]
        with np.errstate(invalid="ignore"):
            ok = (r >= scan.range_min) & (r < scan.range_max)  # as LaserScan.valid: False for NaN, +-Inf
        r_ok = np.where(ok, r, np.nan)
        p_camera = r_ok[:, None] * self._dir_camera + self.T_camera_laser.t
        uv, front = self.camera.project(p_camera)
        sel = np.flatnonzero(ok & front & self.camera.in_image(uv))
        cand, r, uv = cand[sel], r[sel], uv[sel]
        p_laser = r[:, None] * self._dir_laser[sel]
        angle = self._angles[sel]
        if temperature_c is None:
            temp = np.full(r.size, np.nan, dtype=np.float32)
        else:
            self.camera.with_size_check(temperature_c.shape[1], temperature_c.shape[0], "the thermal frames")
            temp = sample_bilinear(temperature_c, uv)
        return ProjectedBeams(cand, angle, r, p_laser, uv, temp)


def project_beams(
    scan: LaserScan,
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    temperature_c: npt.NDArray[np.float32] | None = None,
) -> ProjectedBeams:
    """One-shot :meth:`BeamProjector.project` (use a :class:`BeamProjector` for a stream of scans)."""
    return BeamProjector(camera, T_camera_laser).project(scan, temperature_c)
