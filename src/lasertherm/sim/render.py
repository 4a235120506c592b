"""Rendering by ray casting in world coordinates: camera images and laser scans.

Camera rays come from OpenCV (``cv2.undistortPoints`` of the pixel grid, iterated to 1e-14), never from
lasertherm's own camera code, so that a convention error there cannot be cancelled here. Pixel ``(u, v)``
is the centre of the pixel (OpenCV). Each pixel is sampled at its centre; pixels at an edge (a neighbour
with another surface or material) are re-rendered with ``n × n`` sub-samples (adaptive supersampling), so
outlines are placed to a few hundredths of a pixel. Sub-sample rays are interpolated bilinearly from the
per-pixel undistortion map (error < 1e-3 px, tested).

Laser: each beam is cast as ``sub_rays`` rays across its footprint; the echo is the return-weighted mean of
their ranges (``w = reflectivity / r²``), which puts a mixed pixel between foreground and background where a
beam straddles a depth edge, then Gaussian range noise. No return within ``range_max`` gives ``+inf``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan
from lasertherm.sim.raycast import Hits, Primitive, cast, merge
from lasertherm.sim.rig import LaserSpec

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)


def undistort(camera: CameraModel, uv: npt.ArrayLike) -> Array:
    """Normalised undistorted ``(X/Z, Y/Z)`` of distorted pixels (N, 2) via ``cv2.undistortPoints``."""
    pts = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
    K, D = np.asarray(camera.K), np.asarray(camera.D)
    if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4.x: the iteration criteria live here
        out = cv2.undistortPointsIter(pts, K, D, None, None, _CRIT)
    else:  # OpenCV 5: undistortPoints takes them
        out = cv2.undistortPoints(pts, K, D, criteria=_CRIT)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def project_cv(camera: CameraModel, p_camera: npt.ArrayLike) -> Array:
    """Pixels of camera-frame points via ``cv2.projectPoints`` (N, 3) -> (N, 2); no Z > 0 check."""
    p = np.asarray(p_camera, dtype=np.float64).reshape(-1, 1, 3)
    if p.shape[0] == 0:
        return np.zeros((0, 2))
    uv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), np.asarray(camera.K), np.asarray(camera.D))
    return np.asarray(uv, dtype=np.float64).reshape(-1, 2)


class PixelRays:
    """Undistorted normalised coordinates of every pixel of a camera (and of sub-pixel positions)."""

    def __init__(self, camera: CameraModel) -> None:
        self.camera = camera
        w, h = camera.width, camera.height
        # map on the padded grid u = -1..w, v = -1..h so that sub-samples at the border interpolate
        uu, vv = np.meshgrid(np.arange(-1, w + 1, dtype=np.float64), np.arange(-1, h + 1, dtype=np.float64))
        xy = undistort(camera, np.stack([uu.ravel(), vv.ravel()], axis=1))
        self._map = xy.reshape(h + 2, w + 2, 2)
        self.centers = np.ascontiguousarray(self._map[1:-1, 1:-1].reshape(-1, 2))

    def at(self, uv: Array) -> Array:
        """Normalised coordinates (N, 2) of pixel positions (N, 2) in ``[-1, w] × [-1, h]`` (bilinear)."""
        u = np.clip(uv[:, 0] + 1.0, 0.0, self._map.shape[1] - 1.000001)
        v = np.clip(uv[:, 1] + 1.0, 0.0, self._map.shape[0] - 1.000001)
        iu, iv = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
        fu, fv = (u - iu)[:, None], (v - iv)[:, None]
        m = self._map
        return np.asarray(
            (1 - fv) * ((1 - fu) * m[iv, iu] + fu * m[iv, iu + 1])
            + fv * ((1 - fu) * m[iv + 1, iu] + fu * m[iv + 1, iu + 1]),
            dtype=np.float64,
        )


def _world_rays(T_world_optical: RigidTransform, xy: Array) -> tuple[Array, Array]:
    d_cam = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
    d_cam /= np.linalg.norm(d_cam, axis=1, keepdims=True)
    d = d_cam @ np.asarray(T_world_optical.R).T
    o = np.broadcast_to(np.asarray(T_world_optical.t), d.shape)
    return np.ascontiguousarray(o), d


def _label(h: Hits) -> npt.NDArray[np.int64]:
    return np.asarray(h.prim * 4096 + h.material, dtype=np.int64)


def _edge_mask(label: npt.NDArray[np.int64]) -> BoolArray:
    """Pixels with an 8-neighbour of another label (the image border repeats the border pixels)."""
    h, w = label.shape
    P = np.pad(label, 1, mode="edge")
    e = np.zeros(label.shape, dtype=bool)
    for dv in (0, 1, 2):
        for du in (0, 1, 2):
            if dv == 1 and du == 1:
                continue
            e |= P[dv : dv + h, du : du + w] != label
    return e


@dataclass
class StaticView:
    """The static scene seen by a camera at a fixed pose: centre hits and the supersampled value image."""

    hits: Hits
    label: npt.NDArray[np.int64]
    values: Array  # (h, w)


class CameraRenderer:
    """Renders values (a per-material table: °C or albedo) seen by one camera at a fixed world pose.

    ``T_world_optical`` maps points of the rendering camera's optical frame (thermal or NoIR) into the
    world. The static primitives are rendered once; dynamic primitives per call.
    """

    def __init__(
        self,
        camera: CameraModel,
        T_world_optical: RigidTransform,
        static: Sequence[Primitive],
        value_table: Array,
        supersample: int = 8,
        rays: PixelRays | None = None,
    ) -> None:
        self.camera = camera
        self.T_world_optical = T_world_optical
        self.static = list(static)
        self.value_table = np.asarray(value_table, dtype=np.float64)
        self.n = int(supersample)
        self.rays = rays if rays is not None else PixelRays(camera)  # reusable: a moving camera
        self.o, self.d = _world_rays(T_world_optical, self.rays.centers)
        h, w = camera.height, camera.width
        hits = cast(self.o, self.d, self.static)
        label = _label(hits).reshape(h, w)
        values = self._values(hits).reshape(h, w)
        edges = _edge_mask(label)
        self._supersample(values, edges, [])
        self.static_view = StaticView(hits, label, values)

    def set_values(self, value_table: Array) -> None:
        """Change the material values (e.g. after adding materials) and re-render the static image."""
        self.value_table = np.asarray(value_table, dtype=np.float64)
        sv = self.static_view
        h, w = self.camera.height, self.camera.width
        values = self._values(sv.hits).reshape(h, w)
        self._supersample(values, _edge_mask(sv.label), [])
        self.static_view = StaticView(sv.hits, sv.label, values)

    def _values(self, hits: Hits) -> Array:
        table = self.value_table
        v = np.where(hits.material >= 0, table[np.clip(hits.material, 0, table.size - 1)], 0.0)
        return np.asarray(v, dtype=np.float64)

    def _supersample(
        self,
        values: Array,
        edges: BoolArray,
        dynamic: Sequence[Primitive],
        label: npt.NDArray[np.int64] | None = None,
        n: int | None = None,
    ) -> None:
        """Replace ``values`` at ``edges`` by the mean over ``n × n`` sub-samples of the scene (only the
        static primitives whose label appears near the edges are cast)."""
        vv, uu = np.nonzero(edges)
        if vv.size == 0:
            return
        static: Sequence[Primitive] = self.static
        if label is not None:
            band = cv2.dilate(edges.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
            ids = np.unique(label[band] // 4096)
            ids = ids[(ids >= 0) & (ids < len(self.static))]
            keep = [int(i) for i in ids]
            static = [self.static[i] for i in keep]
        n = self.n if n is None else int(n)
        off = (np.arange(n) + 0.5) / n - 0.5
        ou, ov = np.meshgrid(off, off)
        sub = np.stack([ou.ravel(), ov.ravel()], axis=1)
        n2 = sub.shape[0]
        rects = [self._dynamic_rect([p]) for p in dynamic]
        chunk = max(1, 262144 // n2)
        for s in range(0, vv.size, chunk):
            pu, pv = uu[s : s + chunk], vv[s : s + chunk]
            uv = np.stack([pu, pv], axis=1).astype(np.float64)[:, None, :] + sub[None]
            xy = self.rays.at(uv.reshape(-1, 2))
            o, d = _world_rays(self.T_world_optical, xy)
            hits = cast(o, d, static)
            if dynamic:
                for k, prim in enumerate(dynamic):
                    rect = rects[k]
                    if rect is None:
                        sel = np.arange(o.shape[0])
                    else:
                        inside = (pu >= rect[0]) & (pu < rect[1]) & (pv >= rect[2]) & (pv < rect[3])
                        sel = np.nonzero(np.repeat(inside, n2))[0]
                    if sel.size == 0:
                        continue
                    sh = cast(o[sel], d[sel], [prim], prim_offset=len(self.static) + k)
                    better = sh.t < hits.t[sel]
                    j = sel[better]
                    hits.t[j], hits.material[j], hits.prim[j] = (
                        sh.t[better],
                        sh.material[better],
                        sh.prim[better],
                    )
            values[pv, pu] = self._values(hits).reshape(-1, n2).mean(axis=1)

    def _dynamic_pixels(self, dynamic: Sequence[Primitive]) -> npt.NDArray[np.int64] | None:
        rect = self._dynamic_rect(dynamic)
        if rect is None:
            return None
        u0, u1, v0, v1 = rect
        vv, uu = np.mgrid[v0:v1, u0:u1]
        return np.asarray((vv * self.camera.width + uu).ravel(), dtype=np.int64)

    def _dynamic_rect(self, dynamic: Sequence[Primitive]) -> tuple[int, int, int, int] | None:
        """Flat indices of the pixels whose rays can meet the dynamic primitives (None: all pixels).

        The primitives' bounding box is projected: its corners' undistorted normalised bounding rectangle
        contains the projection of the box; the rectangle's outline, densely distorted by
        ``cv2.projectPoints``, bounds the distorted region; 3 px margin."""
        lo = np.min([p.bounds()[0] for p in dynamic], axis=0)
        hi = np.max([p.bounds()[1] for p in dynamic], axis=0)
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        p_optical = self.T_world_optical.inverse().apply(corners)
        if np.any(p_optical[:, 2] < 0.05):
            return None
        xy = p_optical[:, :2] / p_optical[:, 2:]
        (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
        s = np.linspace(0.0, 1.0, 64)
        outline = np.concatenate(
            [
                np.stack([x0 + (x1 - x0) * s, np.full_like(s, y0)], 1),
                np.stack([x0 + (x1 - x0) * s, np.full_like(s, y1)], 1),
                np.stack([np.full_like(s, x0), y0 + (y1 - y0) * s], 1),
                np.stack([np.full_like(s, x1), y0 + (y1 - y0) * s], 1),
            ]
        )
        if np.max(np.abs(outline)) > 3.0:
            return None  # far outside the field of view the distortion polynomial is not monotonic
        uv = project_cv(self.camera, np.concatenate([outline, np.ones((outline.shape[0], 1))], axis=1))
        w, h = self.camera.width, self.camera.height
        u0 = int(np.clip(np.floor(uv[:, 0].min()) - 3, 0, w))
        u1 = int(np.clip(np.ceil(uv[:, 0].max()) + 4, 0, w))
        v0 = int(np.clip(np.floor(uv[:, 1].min()) - 3, 0, h))
        v1 = int(np.clip(np.ceil(uv[:, 1].max()) + 4, 0, h))
        return u0, u1, v0, v1

    def render(self, dynamic: Sequence[Primitive] = (), supersample: int | None = None) -> Array:
        """(h, w) float64 values with the dynamic primitives in the scene (no blur, no noise); edge pixels
        near dynamic objects get ``supersample²`` sub-samples (default: the renderer's)."""
        sv = self.static_view
        if not dynamic:
            return sv.values.copy()
        h, w = self.camera.height, self.camera.width
        dyn = Hits(
            np.full(h * w, np.inf), np.full(h * w, -1, dtype=np.int64), np.full(h * w, -1, dtype=np.int64)
        )
        # each dynamic primitive is cast only on the pixels its projected bounding box covers
        for k, prim in enumerate(dynamic):
            idx = self._dynamic_pixels([prim])
            if idx is None:
                idx = np.arange(h * w)
            if idx.size == 0:
                continue
            sub = cast(self.o[idx], self.d[idx], [prim], prim_offset=len(self.static) + k)
            better = sub.t < dyn.t[idx]
            sel = idx[better]
            dyn.t[sel], dyn.material[sel], dyn.prim[sel] = (
                sub.t[better],
                sub.material[better],
                sub.prim[better],
            )
        front = dyn.t < sv.hits.t
        label = np.where(front, _label(dyn), sv.label.ravel()).reshape(h, w)
        values = np.where(front.reshape(h, w), self._values(dyn).reshape(h, w), sv.values)
        near = cv2.dilate(front.reshape(h, w).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        self._supersample(values, _edge_mask(label) & near, dynamic, label, supersample)
        return values

    def depth(self, dynamic: Sequence[Primitive] = ()) -> Array:
        """(h, w) distance (m) from the camera centre to the surface seen at each pixel centre (``inf``:
        nothing): the path length of smoke between camera and surface (:mod:`lasertherm.sim.smoke`)."""
        h, w = self.camera.height, self.camera.width
        t = self.static_view.hits.t.copy()
        for prim in dynamic:
            idx = self._dynamic_pixels([prim])
            idx = np.arange(h * w) if idx is None else idx
            if idx.size:
                t[idx] = np.minimum(t[idx], cast(self.o[idx], self.d[idx], [prim]).t)
        return t.reshape(h, w)

    def visible(self, p_world: Array, dynamic: Sequence[Primitive] = (), tol: float = 2e-3) -> BoolArray:
        """(N,) True where nothing hides world point ``p_world`` (N, 3) from this camera's centre."""
        c = np.asarray(self.T_world_optical.t)
        d = p_world - c
        dist = np.linalg.norm(d, axis=1)
        d = d / np.maximum(dist, 1e-12)[:, None]
        o = np.broadcast_to(c, d.shape)
        hits = cast(o, d, self.static)
        if dynamic:
            hits = merge(hits, cast(o, d, dynamic, prim_offset=len(self.static)))
        return np.asarray(hits.t >= dist - tol, dtype=np.bool_)


@dataclass
class BeamCast:
    """Noiseless laser geometry of one scan: per-beam centre range (truth), blended echo range,
    intensity (noiseless), the hit material of the centre ray, and whether the beam is a mixed pixel."""

    center_range: Array
    echo_range: Array
    intensity: Array
    material: npt.NDArray[np.int64]
    mixed: BoolArray


class LaserRenderer:
    """Casts the scanner's beams (with footprint sub-rays) into the scene from a fixed world pose."""

    def __init__(
        self,
        spec: LaserSpec,
        T_world_laser: RigidTransform,
        static: Sequence[Primitive],
        reflectivity: Array,
        mixed_threshold: float = 0.05,
    ) -> None:
        self.spec = spec
        self.T_world_laser = T_world_laser
        self.static = list(static)
        self.reflectivity = np.asarray(reflectivity, dtype=np.float64)
        self.mixed_threshold = mixed_threshold
        s = spec.sub_rays
        offs = ((np.arange(s) + 0.5) / s - 0.5) * spec.footprint
        a = spec.angles()[:, None] + offs[None, :]  # (N, S)
        d_laser = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=-1).reshape(-1, 3)
        self.d = d_laser @ np.asarray(T_world_laser.R).T
        self.o = np.ascontiguousarray(np.broadcast_to(np.asarray(T_world_laser.t), self.d.shape))
        self.center_sub = s // 2 if s % 2 == 1 else -1
        self._sub_angles = np.mod(a.ravel(), 2 * np.pi)  # laser-frame azimuth of every sub-ray
        a0 = spec.angles()
        self.d_center = (
            np.stack([np.cos(a0), np.sin(a0), np.zeros_like(a0)], axis=-1) @ np.asarray(T_world_laser.R).T
        )
        self.o_center = np.ascontiguousarray(
            np.broadcast_to(np.asarray(T_world_laser.t), self.d_center.shape)
        )
        self.static_hits = cast(self.o, self.d, self.static)
        self.static_center = cast(self.o_center, self.d_center, self.static) if self.center_sub < 0 else None

    def set_reflectivity(self, reflectivity: Array) -> None:
        self.reflectivity = np.asarray(reflectivity, dtype=np.float64)

    def _rays_towards(self, prim: Primitive) -> npt.NDArray[np.int64] | None:
        """Indices of the sub-rays whose azimuth can meet ``prim``'s bounding box (None: all)."""
        lo, hi = prim.bounds()
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        p = self.T_world_laser.inverse().apply(corners)
        if np.all(p[:, 2] > 1e-6) or np.all(p[:, 2] < -1e-6):
            return np.zeros(0, dtype=np.int64)  # the box lies wholly above or below the scan plane
        if np.min(np.hypot(p[:, 0], p[:, 1])) < 1e-3 + float(np.max(hi - lo)):
            return None  # near the scanner: no cheap bound
        az = np.arctan2(p[:, 1], p[:, 0])
        mid = float(np.arctan2(np.sin(az).mean(), np.cos(az).mean()))
        rel = np.angle(np.exp(1j * (az - mid)))
        half = float(np.max(np.abs(rel))) + 2 * self.spec.footprint
        if half > np.pi / 2:
            return None
        d = np.angle(np.exp(1j * (self._sub_angles - mid)))
        return np.asarray(np.nonzero(np.abs(d) <= half)[0], dtype=np.int64)

    def _cast_dynamic(self, hits: Hits, dynamic: Sequence[Primitive]) -> Hits:
        t, mat, prim_i = hits.t.copy(), hits.material.copy(), hits.prim.copy()
        for k, prim in enumerate(dynamic):
            idx = self._rays_towards(prim)
            if idx is None:
                idx = np.arange(t.size)
            if idx.size == 0:
                continue
            sub = cast(self.o[idx], self.d[idx], [prim], prim_offset=len(self.static) + k)
            better = sub.t < t[idx]
            sel = idx[better]
            t[sel], mat[sel], prim_i[sel] = sub.t[better], sub.material[better], sub.prim[better]
        return Hits(t, mat, prim_i)

    def geometry(self, dynamic: Sequence[Primitive] = ()) -> BeamCast:
        """Noiseless beam geometry with the dynamic primitives in the scene."""
        spec = self.spec
        n, s = spec.n_beams, spec.sub_rays
        hits = self.static_hits
        if dynamic:
            hits = self._cast_dynamic(hits, dynamic)
        t = hits.t.reshape(n, s)
        mat = hits.material.reshape(n, s)
        if self.center_sub >= 0:
            center = t[:, self.center_sub].copy()
            cmat = mat[:, self.center_sub].copy()
        else:
            assert self.static_center is not None
            ch = self.static_center
            if dynamic:
                ch = merge(ch, cast(self.o_center, self.d_center, dynamic, prim_offset=len(self.static)))
            center, cmat = ch.t.copy(), ch.material.copy()
        ok = np.isfinite(t) & (t <= spec.range_max)
        refl = np.where(mat >= 0, self.reflectivity[np.clip(mat, 0, None)], 0.0)
        tt = np.where(ok, t, 1.0)
        w = np.where(ok, refl / np.maximum(tt, 0.05) ** 2, 0.0)
        wsum = w.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            echo = np.where(wsum > 0, (w * tt).sum(axis=1) / wsum, np.inf)
        hi = np.where(ok, tt, -np.inf).max(axis=1)
        lo = np.where(ok, tt, np.inf).min(axis=1)
        mixed = np.asarray(ok.any(axis=1) & (hi - lo > self.mixed_threshold), dtype=np.bool_)
        signal = np.where(ok, refl * 1000.0 / (1.0 + 0.02 * tt * tt), 0.0).mean(axis=1)
        center = np.where(center <= spec.range_max, center, np.inf)
        return BeamCast(center, echo, signal, cmat, mixed)

    def scan(
        self, geom: BeamCast, stamp_ns: int, rng: np.random.Generator, frame_id: str = "laser"
    ) -> LaserScan:
        """A noisy :class:`LaserScan` from noiseless geometry: ``r + N(0, σ²)``; ``+inf`` where no echo."""
        spec = self.spec
        r = geom.echo_range + rng.normal(0.0, spec.range_sigma, spec.n_beams)
        r = np.where(np.isfinite(geom.echo_range), r, np.inf)
        r = np.where(np.isfinite(r) & (r < spec.range_min), -np.inf, r)
        inten = geom.intensity * (1.0 + rng.normal(0.0, spec.intensity_noise, spec.n_beams))
        inten = np.where(np.isfinite(geom.echo_range), np.maximum(inten, 0.0), 0.0)
        # float32 like the sensor_msgs/LaserScan message: the in-memory scan equals the one read from a bag
        r = r.astype(np.float32).astype(np.float64)
        inten = inten.astype(np.float32).astype(np.float64)
        return LaserScan(
            stamp_ns=int(stamp_ns),
            angle_min=spec.angle_min,
            angle_increment=spec.angle_increment,
            ranges=r,
            intensities=inten,
            range_min=spec.range_min,
            range_max=spec.range_max,
            frame_id=frame_id,
        )
