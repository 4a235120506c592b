"""Persons found in the thermal image itself: bearing and angular extent, whether or not the laser sees them.

The paper names image-based person detection as future work (§4). A thermal camera at 8–14 µm sees through
smoke almost unchanged while a 905 nm laser gets echoes from the smoke before the body (or none at all), so
every person is found here first and only then given a range (:mod:`lasertherm.fusion.surface`).

1. **Hot objects and their rim.** Pixels hotter than the human band (``t > band_c[1]``, a radiator) and every
   pixel within ``rim_px`` of them are excluded: the blurred edge of a hot object passes through the band. A
   hot object is those pixels together with every pixel within ``max_median_below_top_c`` below the band's
   top connected to them (:func:`.hot_objects.hot_objects`: a radiator dimmed by dense smoke).
2. **Background.** A grey-scale opening (erode, then dilate) with a square of ``background_px`` removes every
   warm structure narrower than that and leaves the background under it (walls, floor, and through smoke
   their apparent temperature, which grows with distance in hot smoke). A body wider than the square (a
   person close by) survives the opening, so the background is the smaller of the opening and the image's
   ``background_percentile`` (its cool part).
3. **Seeds and regions.** Seeds are pixels inside the (widened) band ``[band_c[0] - band_slack_c,
   band_c[1]]`` at least ``min_contrast_c`` above that background; the regions are the connected sets
   (8-neighbours) of in-band, non-rim pixels that hold at least ``min_seed_px`` seeds. ``band_slack_c``
   allows for smoke between camera and body pulling the body's apparent temperature towards the smoke's.
   **Relative to the frame's own background.** Through smoke of transmittance ``τ`` and radiance
   temperature ``T_s`` every surface appears at ``τ·T + (1 − τ)·T_s``: a body's contrast to the wall behind
   it shrinks to ``τ·(T_body − T_wall)`` but keeps its sign and its shape, while the walls themselves move
   towards ``T_s``. Hot smoke (``T_s`` of 30–40 °C) so lifts the whole background into the band, and an
   absolute band would make the room one region. So where the image's median is within ``floor_contrast_c`` of
   the band's lower edge and even its coolest part (2nd percentile) is above ``hot_background_c`` (a near body
   filling the image lifts the median, not the floor's pixels), a pixel is in the band only if it is also
   ``floor_contrast_c`` above the local background and above the image opened along its rows with a line half
   the image wide (each row of walls, floor or ceiling lies at one depth, roughly, so it carries one smoke
   radiance; a body narrower than the line is removed by it). A warm run of a row wider than the line is
   kept where both its ends lie inside the image on an edge of at least ``min_contrast_c`` (a body lying on
   the floor close by, across the view: the floor cooler on both sides; a wall's row runs to the image's
   edges or fades into the next surface at a corner). In clear air and in smoke at room temperature
   the band's edge is the higher one and nothing changes. Hot objects stay ``t > band_c[1]``: a body's
   apparent temperature lies between ``T_body`` and ``T_s``, below the band's top while the smoke is (hotter
   smoke is not handled).
4. **Size and shape.** A region must have ``min_area_px`` pixels, be at least ``min_size_px`` wide and
   high, span at most ``max_extent_deg`` of bearing (a warm wall seen through hot smoke spans the image),
   and stand ``min_contrast_c`` above the median of a ring of background pixels around it. Its pixels
   above the half level (the silhouette, step 6; with the parts merged below) span at least
   ``min_height_deg`` of elevation between their top and bottom pixel centres: a body 0.25 m high (lying
   on the floor; a head over furniture) up to ≈ 10 m away spans more, while a hot object narrower than a
   pixel — a hot pipe, a radiator's top peeking over a crate's edge — is as thin as the optics' blur
   (0.3–0.6° on the rig's camera, in the band where the blur mixes it with the cool surfaces around it).
   Its median temperature must be at least ``max_median_below_top_c`` below the band's top: a clothed body
   is mostly at 28–34 °C, a radiator dimmed by dense smoke into the band is nearly uniform near its top.
   Regions that overlap in bearing and are vertically close (a head above a collar; legs below a hot
   object's excluded rim) are parts of one person and are merged.
5. **Two bodies in one region** (:func:`lasertherm.fusion.silhouettes.silhouette_cuts`). A far body beside
   (partly behind) a near one, or a body lying on the floor beside a standing one, touch in the image and form
   one region. Per column of the region the top and bottom row of its half-level pixels (step 6) are its
   outline; a cut between two columns gives two parts, each with its vertical extent. A standing body spans
   the elevations ``atan((H − h) / r)`` down to ``atan(−h / r)`` (``h`` the scan plane's height above the
   floor): a body ``1 / k`` times as far spans both scaled by ``k``. So a part is another standing body if
   both its top and its bottom elevation are at most 0.8 of the other part's and within 25 % of one ratio (a
   body's own arm beside its torso has its top near the shoulders' but its bottom far above the feet); a part
   wholly below the scan plane, at least twice as wide as high, beside one reaching above it, is a body lying
   on the floor. For a farther standing body the outline's top must step at the cut or inside the smaller part
   (its own head): an arm continues the shoulders' line. Extents cut by the image's edge are compared only as
   far as the cut allows. Of the valid cuts the one where the outline steps most is taken; the bigger part is
   searched once more (a third body on its other side). The parts are then persons of their own.
6. **Halo.** The optics blur a body onto the background beside it; the extent is taken from the pixels of
   the region above the half level ``(t_body + t_ring) / 2`` (``t_body``: the region's 80th percentile),
   which for a symmetric point-spread function is where the body's edge is, not where its halo fades out.
7. **Bearing.** Every pixel's ray is turned into the laser frame once per camera; the extent is the range of
   the half-level pixels' azimuths, the bearing the median azimuth of the half-level pixels (REP-103). The
   camera centre is a few centimetres from the laser's, so the azimuths are those of the point at
   ``assumed_range_m`` along each ray (the pipeline refines a person's bearing when a range is found).

A person lying on the floor (below the scan plane) is found the same way; it simply has no laser range.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.fusion.body_parts import BodyPart, merge_parts
from lasertherm.fusion.config import ThermalPersonConfig
from lasertherm.fusion.hot_objects import flank_radius, hot_objects
from lasertherm.fusion.hot_smoke_band import above_background
from lasertherm.fusion.morphology import dilated
from lasertherm.fusion.silhouettes import columns_between, silhouette_cuts
from lasertherm.fusion.stats import median, percentile
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ThermalBlob:
    """A person in the thermal image.

    Attributes:
        label: the region's number in :attr:`ThermalPersons.labels`.
        bearing_rad: median azimuth of the half-level pixels, laser frame (REP-103), radians.
        extent_rad: (low, high) azimuths of the half-level pixels, radians.
        temperature_c: 80th percentile of the region, °C (apparent: through smoke, pulled toward the smoke's).
        background_c: median of the ring of background pixels around the region, °C.
        area_px: pixels of the region; bbox: (u0, v0, u1, v1) of the half-level pixels, inclusive.
        elevation_rad: (low, high) elevation of the half-level pixels in the laser frame (0 = scan plane).
    """

    label: int
    bearing_rad: float
    extent_rad: tuple[float, float]
    temperature_c: float
    background_c: float
    area_px: int
    bbox: tuple[int, int, int, int]
    elevation_rad: tuple[float, float]


@dataclass(frozen=True)
class ThermalPersons:
    """The persons of one frame, the label image (0: no person; ``label`` of a :class:`ThermalBlob`), the
    frame's temperatures (°C, NaN filled) and the mask of hot objects with their excluded rim.

    The detector works at ``1 / scale`` of the frame's resolution: ``label_grid`` and ``rim_grid`` are at
    that resolution, and :attr:`labels` and :attr:`rim` are them repeated up to the frame's size (computed
    on first use; the lookups below read the grids directly)."""

    blobs: list[ThermalBlob]
    label_grid: npt.NDArray[np.int32]
    temperature_c: npt.NDArray[np.float32] | None = None
    rim_grid: npt.NDArray[np.bool_] | None = None
    scale: int = 1
    shape: tuple[int, int] | None = None
    _boxes: dict[tuple[int, int], tuple[int, int, npt.NDArray[np.uint8]]] = field(
        default_factory=dict, repr=False, compare=False
    )

    @property
    def image_shape(self) -> tuple[int, int]:
        """(H, W) of the frame."""
        if self.shape is not None:
            return self.shape
        return int(self.label_grid.shape[0]), int(self.label_grid.shape[1])

    @cached_property
    def labels(self) -> npt.NDArray[np.int32]:
        """(H, W) label image at the frame's resolution."""
        return _up(self.label_grid, self.image_shape)

    @cached_property
    def rim(self) -> npt.NDArray[np.bool_] | None:
        """(H, W) mask of hot objects and their excluded rim, or None."""
        return None if self.rim_grid is None else _up(self.rim_grid, self.image_shape)

    def pixel_index(self, uv: FloatArray) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
        """Frame pixel (row, column) nearest to each position ``uv`` (M, 2), clamped to the image."""
        h, w = self.image_shape
        u = np.minimum(np.maximum(np.rint(uv[:, 0]).astype(np.intp), 0), w - 1)  # np.clip, cheaper per call
        v = np.minimum(np.maximum(np.rint(uv[:, 1]).astype(np.intp), 0), h - 1)
        return v, u

    def label_box(self, v0: int, v1: int, u0: int, u1: int) -> npt.NDArray[np.int32]:
        """``labels[v0 : v1 + 1, u0 : u1 + 1]`` (bounds clipped to the image as slicing clips them)."""
        h, w = self.image_shape
        v0, u0 = max(v0, 0), max(u0, 0)
        v1, u1 = min(v1, h - 1), min(u1, w - 1)
        f = self.scale
        if f == 1:
            return self.label_grid[v0 : v1 + 1, u0 : u1 + 1]
        # frame pixel v is grid row min(v // f, rows - 1)
        gh, gw = self.label_grid.shape
        if v1 < gh * f and u1 < gw * f:  # inside the grid's cover: its box repeated f times
            sub = self.label_grid[v0 // f : v1 // f + 1, u0 // f : u1 // f + 1]
            up = np.repeat(np.repeat(sub, f, axis=0), f, axis=1)
            return up[v0 % f : v0 % f + v1 - v0 + 1, u0 % f : u0 % f + u1 - u0 + 1]
        rows = np.minimum(np.arange(v0, v1 + 1) // f, gh - 1)
        cols = np.minimum(np.arange(u0, u1 + 1) // f, gw - 1)
        return self.label_grid[np.ix_(rows, cols)]

    def region_box(self, label: int, v0: int, v1: int, u0: int, u1: int) -> npt.NDArray[np.bool_]:
        """``label_box(v0, v1, u0, u1) == label``, compared on the grid before it is repeated (f² fewer
        comparisons, the same mask)."""
        h, w = self.image_shape
        v0, u0 = max(v0, 0), max(u0, 0)
        v1, u1 = min(v1, h - 1), min(u1, w - 1)
        f = self.scale
        gh, gw = self.label_grid.shape
        if f == 1 or not (v1 < gh * f and u1 < gw * f):
            return np.asarray(self.label_box(v0, v1, u0, u1) == label, dtype=bool)
        sub = self.label_grid[v0 // f : v1 // f + 1, u0 // f : u1 // f + 1] == label
        up = np.repeat(np.repeat(sub, f, axis=0), f, axis=1)
        return up[v0 % f : v0 % f + v1 - v0 + 1, u0 % f : u0 % f + u1 - u0 + 1]

    def on_rim(self, uv: FloatArray) -> npt.NDArray[np.bool_]:
        """(M,) True where pixel positions ``uv`` (M, 2) lie on a hot object or its excluded rim."""
        return self.on_rim_at(*self.pixel_index(uv))

    def on_rim_at(self, v: npt.NDArray[np.intp], u: npt.NDArray[np.intp]) -> npt.NDArray[np.bool_]:
        """:meth:`on_rim` of the frame pixels ``(v, u)`` (:meth:`pixel_index`)."""
        if self.rim_grid is None:
            return np.zeros(v.shape[0], dtype=bool)
        f = self.scale
        if f > 1:
            gh, gw = self.rim_grid.shape
            v, u = np.minimum(v // f, gh - 1), np.minimum(u // f, gw - 1)
        return np.asarray(self.rim_grid[v, u], dtype=bool)

    def _grid_margin(self, margin_px: int) -> int | None:
        """The grid radius ``R`` whose square dilation of the grid, repeated ``scale`` times, is the frame's
        square dilation by ``margin_px`` of the repeated grid, or None where there is none.

        Per axis, frame pixel ``x = f k + j`` (``0 <= j < f``) sees grid cells ``floor((x + d) / f)`` for
        ``|d| <= m``: cells ``k + floor((j - m) / f)`` to ``k + floor((j + m) / f)``; when those offsets are
        ``-R`` and ``R`` for every ``j`` (``f = 2, m = 2``: ``R = 1``; ``m = 0``: ``R = 0``) the two dilations
        agree pixel for pixel. Only for a frame exactly ``f`` times the grid (no repeated edge rows) and a
        detector's grid (``scale > 1``), whose region ``label`` lies inside its blob's ``bbox`` (the box is
        the pixels' own), so the box, dilated, holds every pixel the dilation reaches."""
        f = self.scale
        gh, gw = self.label_grid.shape
        if f <= 1 or self.image_shape != (gh * f, gw * f):
            return None
        lows = {(j - margin_px) // f for j in range(f)}
        highs = {(j + margin_px) // f for j in range(f)}
        if len(lows) != 1 or len(highs) != 1 or -min(lows) != max(highs):
            return None
        return max(highs)

    def contains(self, blob: ThermalBlob, uv: FloatArray, margin_px: int = 2) -> npt.NDArray[np.bool_]:
        """(M,) True where pixel positions ``uv`` (M, 2) lie on ``blob`` (within ``margin_px``)."""
        return self.contains_at(blob, *self.pixel_index(uv), margin_px=margin_px)

    def contains_at(
        self, blob: ThermalBlob, v: npt.NDArray[np.intp], u: npt.NDArray[np.intp], margin_px: int = 2
    ) -> npt.NDArray[np.bool_]:
        """:meth:`contains` of the frame pixels ``(v, u)`` (:meth:`pixel_index`: inside the frame)."""
        m = margin_px
        key = (blob.label, m)
        f = self.scale
        on_grid = self._grid_margin(m)
        if key not in self._boxes:  # the blob's box, dilated by the margin (once per blob and margin)
            u0, v0, u1, v1 = blob.bbox
            if on_grid is not None:  # the dilated box placed in a mask of the whole grid: one look-up
                gv0, gu0 = max(v0 // f - on_grid, 0), max(u0 // f - on_grid, 0)
                box = self.label_grid[gv0 : v1 // f + on_grid + 1, gu0 : u1 // f + on_grid + 1]
                sub = (box == blob.label).astype(np.uint8)
                k = 2 * on_grid + 1
                if on_grid > 0:
                    sub = np.asarray(cv2.dilate(sub, np.ones((k, k), np.uint8)), np.uint8)
                whole = np.zeros(self.label_grid.shape, dtype=np.uint8)
                whole[gv0 : gv0 + sub.shape[0], gu0 : gu0 + sub.shape[1]] = sub
                self._boxes[key] = (0, 0, whole)
            else:
                sub = self.region_box(blob.label, v0 - m, v1 + m, u0 - m, u1 + m).astype(np.uint8)
                if m > 0:
                    sub = np.asarray(cv2.dilate(sub, np.ones((2 * m + 1, 2 * m + 1), np.uint8)), np.uint8)
                self._boxes[key] = (max(v0 - m, 0), max(u0 - m, 0), sub)
        bv, bu, sub = self._boxes[key]
        if on_grid is not None:  # (v, u) are frame pixels, inside the frame: inside the grid
            return np.asarray(sub[v // f, u // f] > 0, dtype=bool)
        du, dv = u - bu, v - bv
        inside = (du >= 0) & (dv >= 0) & (du < sub.shape[1]) & (dv < sub.shape[0])
        out = np.zeros(v.shape[0], dtype=bool)
        out[inside] = sub[dv[inside], du[inside]] > 0
        return out


def _azimuth_on_rays(d: FloatArray, c: FloatArray, range_m: float) -> FloatArray:
    """Laser-frame azimuth (rad) of the point on each ray ``c + s d`` (``d`` (N, 3); ``c`` the camera centre
    in the laser frame) whose horizontal distance from the laser origin is ``range_m``."""
    dxy = d[:, :2]
    a = np.sum(dxy * dxy, axis=1)
    b = 2.0 * (dxy @ c[:2])
    cc = float(c[:2] @ c[:2]) - range_m * range_m
    s = (-b + np.sqrt(np.maximum(b * b - 4 * a * cc, 0.0))) / np.maximum(2 * a, 1e-12)
    p = c[:2] + s[:, None] * dxy
    return np.asarray(np.arctan2(p[:, 1], p[:, 0]), dtype=np.float64)


def _elevation(d: FloatArray) -> FloatArray:
    """(N,) elevation of the rays ``d`` (N, 3) above the scan plane, rad."""
    return np.asarray(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])), dtype=np.float64)


def _up(a: npt.NDArray[Any], shape: tuple[int, ...]) -> npt.NDArray[Any]:
    """``a`` repeated up to ``shape`` (nearest neighbour, edge rows/columns repeated for odd sizes)."""
    if a.shape == shape:
        return a
    f = shape[0] // a.shape[0]
    up = np.repeat(np.repeat(a, f, axis=0), f, axis=1)
    return np.pad(up, ((0, shape[0] - up.shape[0]), (0, shape[1] - up.shape[1])), mode="edge")


class ThermalPersonDetector:
    """Finds persons in thermal frames of one camera (module docstring); caches the pixel bearings.

    Args:
        camera: the thermal camera model.
        T_camera_laser: extrinsics, ``p_camera = T_camera_laser @ p_laser``.
        band_c: the human surface-temperature band (low, high), °C.
        rim_px: pixels this close to a pixel hotter than the band are a hot object's rim.
        config: :class:`ThermalPersonConfig`.
    """

    def __init__(
        self,
        camera: CameraModel,
        T_camera_laser: RigidTransform,
        band_c: tuple[float, float],
        rim_px: float,
        config: ThermalPersonConfig | None = None,
    ) -> None:
        self.camera = camera
        self.band_c = band_c
        self.rim_px = rim_px
        self.config = config or ThermalPersonConfig()
        self.T_laser_camera = T_camera_laser.inverse()
        self._map_cache: dict[tuple[int, int, int], tuple[FloatArray, FloatArray]] = {}

    # The pixel rays are made when first needed: detection reads only its grid's (a quarter of the pixels
    # at half resolution), the full-resolution maps serve the pipeline's look-ups of a region's parts. A
    # pixel's ray is the same whichever pixels are unprojected with it (per-pixel arithmetic).
    def _rays_of(self, vv: npt.NDArray[np.intp], uu: npt.NDArray[np.intp]) -> FloatArray:
        """(N, 3) directions in the laser frame of the rays of the pixels (row ``vv``, column ``uu``) (N,)."""
        rays_camera = self.camera.unproject(np.stack([uu, vv], axis=1).astype(np.float64))
        return np.asarray(rays_camera @ self.T_laser_camera.R.T, dtype=np.float64)

    @cached_property
    def _rays_laser(self) -> FloatArray:
        """(H*W, 3) the rays of every pixel, row by row, in the laser frame."""
        vv, uu = np.mgrid[0 : self.camera.height, 0 : self.camera.width]
        return self._rays_of(vv.ravel(), uu.ravel())

    @cached_property
    def azimuth(self) -> FloatArray:
        """(H, W) laser-frame azimuth of each pixel at ``config.assumed_range_m``, rad."""
        rng = self.config.assumed_range_m
        return self.azimuth_at(rng).reshape(self.camera.height, self.camera.width)

    @cached_property
    def elevation(self) -> FloatArray:
        """(H, W) elevation of each pixel's ray in the laser frame (0: the scan plane), rad."""
        return _elevation(self._rays_laser).reshape(self.camera.height, self.camera.width)

    def _maps(self, f: int, shape: tuple[int, int]) -> tuple[FloatArray, FloatArray]:
        """Azimuth and elevation of the pixel centres of the detection grid (every ``f``-th pixel from
        ``f // 2``), contiguous (cached per grid)."""
        key = (f, shape[0], shape[1])
        if key not in self._map_cache:
            if f == 1:
                maps = tuple(
                    np.ascontiguousarray(m[: shape[0], : shape[1]]) for m in (self.azimuth, self.elevation)
                )
            else:  # only the grid's pixels: azimuth[f // 2 :: f, f // 2 :: f][: shape[0], : shape[1]], ...
                h, w = self.camera.height, self.camera.width
                vv, uu = np.mgrid[f // 2 : h : f, f // 2 : w : f]
                vv, uu = vv[: shape[0], : shape[1]], uu[: shape[0], : shape[1]]
                d = self._rays_of(vv.ravel(), uu.ravel())
                az = _azimuth_on_rays(d, self.T_laser_camera.t, self.config.assumed_range_m)
                maps = (az.reshape(vv.shape), _elevation(d).reshape(vv.shape))
            self._map_cache[key] = maps  # type: ignore[assignment]
        return self._map_cache[key]

    def azimuth_at(self, range_m: float, flat_index: npt.NDArray[np.intp] | None = None) -> FloatArray:
        """Laser-frame azimuth (rad) of the point on each pixel ray whose horizontal distance from the laser
        origin is ``range_m`` (all pixels, or the flat indices given)."""
        d = self._rays_laser if flat_index is None else self._rays_laser[flat_index]
        return _azimuth_on_rays(d, self.T_laser_camera.t, range_m)

    def _background(self, t: npt.NDArray[np.float32], scale: int = 1) -> npt.NDArray[np.float32]:
        """The opened image (module docstring, step 2), computed at a quarter of the resolution (the
        background varies slowly; a 4x4 block minimum keeps warm structures from leaking into it). ``t``
        holds no NaN (:meth:`detect` fills them)."""
        cfg = self.config
        h, w = t.shape
        f = 4 if min(h, w) >= 64 else 1
        hs, ws = h // f, w // f
        small = (
            cv2.erode(t, np.ones((f, f), np.uint8))[f // 2 : hs * f : f, f // 2 : ws * f : f] if f > 1 else t
        )
        n = max(1, round(cfg.background_px / (f * scale))) | 1
        k = np.ones((n, n), np.uint8)
        opened = cv2.dilate(
            cv2.erode(small, k, borderType=cv2.BORDER_REPLICATE), k, borderType=cv2.BORDER_REPLICATE
        )
        bg = cv2.resize(opened, (w, h), interpolation=cv2.INTER_LINEAR) if f > 1 else opened
        # a body wider than the square survives the opening: compare with the image's cool part too
        cool = np.float32(
            percentile(np.asarray(small, np.float32).ravel(), cfg.background_percentile, finite=True)
        )
        return np.asarray(np.minimum(bg, cool), dtype=np.float32)

    def detect(self, temperature_c: npt.NDArray[np.float32]) -> ThermalPersons:
        """The persons of one frame ((H, W) °C; NaN pixels are treated as background)."""
        cfg = self.config
        lo, hi = self.band_c
        t = np.asarray(temperature_c, dtype=np.float32)
        # work at half resolution on large images (a person 10 m away is still 6 px wide); the labels and
        # the boxes are returned at full resolution
        h_full, w_full = t.shape
        f = 2 if min(h_full, w_full) >= 200 else 1

        def reduced(img: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
            if f == 1:
                return img
            return np.asarray(
                cv2.resize(img, (w_full // f, h_full // f), interpolation=cv2.INTER_AREA), np.float32
            )

        small = reduced(t)
        # a finite sum: every pixel is finite (an overflow only costs time). A NaN or an infinite pixel makes
        # its f x f block's mean NaN or infinite, so where the blocks tile the frame the sum of the reduced
        # image (a quarter of the pixels) tells as well; then the frame is NaN-filled and reduced again
        tiled = h_full % f == 0 and w_full % f == 0
        if not np.isfinite(np.sum(small if tiled else t)):
            finite = np.isfinite(t)
            fill = float(np.median(t[finite])) if np.any(finite) else 0.0
            t = np.where(finite, t, np.float32(fill)).astype(np.float32)
            small = reduced(t)
        t_full, t = t, small
        az_map, el_map = self._maps(f, t.shape)
        el_row = el_map[:, el_map.shape[1] // 2]  # elevation of each grid row (mild distortion: one column)
        min_height = np.radians(cfg.min_height_deg)
        min_area, min_size, min_seed = (
            cfg.min_area_px / f**2,
            max(2, cfg.min_size_px // f),
            cfg.min_seed_px / f**2,
        )
        hot = hot_objects(t, hi, cfg.max_median_below_top_c)
        r = int(np.ceil(self.rim_px / f))
        if hot.any():  # the rim: as far as the hot objects' blurred flank stays in the band, at most rim_px
            r = flank_radius(t, hot, lo - cfg.band_slack_c, r)
            rim = dilated(hot, r)
        else:
            rim = np.zeros(t.shape, dtype=bool)
        background = self._background(t, f)
        in_band = cv2.inRange(t, lo - cfg.band_slack_c, hi) > 0
        sample = t[::4, ::4]
        if (  # the sample's median within floor_contrast_c of the band's edge, its 2nd percentile above
            2 * np.count_nonzero(sample > lo - cfg.band_slack_c - cfg.floor_contrast_c) > sample.size
            and 50 * np.count_nonzero(sample <= cfg.hot_background_c) < sample.size
        ):
            # hot smoke lifts the walls into the band (in clear air and in smoke at room temperature the
            # band's lower edge alone is above the background: nothing to do; a near body filling most of
            # the image lifts the median but leaves the coolest part of the image at room temperature)
            in_band &= above_background(t, background, in_band, cfg.floor_contrast_c, cfg.min_contrast_c)
        if rim.any():
            in_band &= ~rim
        seeds = in_band & (t - background >= cfg.min_contrast_c)
        labels_img = np.zeros(t.shape, dtype=np.int32)
        if not seeds.any():
            return ThermalPersons([], labels_img, t_full, rim, f, (h_full, w_full))
        # the labels alone: OpenCV's per-region statistics cost several times the labelling itself; the areas
        # are counted, a candidate's box comes from its pixels
        n, lab = cv2.connectedComponents(in_band.astype(np.uint8), connectivity=8)
        seed_count = np.bincount(lab[seeds], minlength=n)
        seeded = np.flatnonzero(seed_count >= min_seed)
        # a region's area is its pixel count, counted for every label at once only when many are seeded
        area = np.bincount(lab.ravel(), minlength=n) if seeded.size > 8 else None
        blobs: list[ThermalBlob] = []
        cands: list[BodyPart] = []
        max_ext = np.radians(cfg.max_extent_deg)
        ring_k = np.ones((7, 7) if f == 1 else (5, 5), np.uint8)
        # pixels as flat indices of the (contiguous) grid: one take per map, cheaper than [ys, xs]
        width = t.shape[1]
        t_flat, az_flat, el_flat = t.ravel(), az_map.ravel(), el_map.ravel()
        for L in seeded:
            if L == 0 or (area is not None and area[L] < min_area):
                continue
            flat = np.flatnonzero(lab == L)  # row by row, as within its box
            if flat.size < min_area:
                continue
            ys = flat // width
            xs = flat - ys * width
            v0, v1, u0, u1 = int(ys[0]), int(ys[-1]), int(xs.min()), int(xs.max())
            if u1 - u0 + 1 < min_size or v1 - v0 + 1 < min_size:
                continue
            vals = t_flat.take(flat)
            t_body = percentile(vals[:: max(1, vals.size // 4000)], 80, finite=True)
            # ring of background pixels around the region (not in band, not hot)
            pad = 6 // f
            sv0, sv1 = max(v0 - pad, 0), min(v1 + pad + 1, t.shape[0])
            su0, su1 = max(u0 - pad, 0), min(u1 + pad + 1, t.shape[1])
            sub = (lab[sv0:sv1, su0:su1] == L).astype(np.uint8)
            ring = (
                (cv2.dilate(sub, ring_k) > 0)
                & (sub == 0)
                & ~in_band[sv0:sv1, su0:su1]
                & ~rim[sv0:sv1, su0:su1]
            )
            if np.count_nonzero(ring) >= 4:
                t_ring = median(t[sv0:sv1, su0:su1][ring], finite=True)
            else:  # the region fills its surroundings: compare with the opened background
                t_ring = median(background.ravel().take(flat), finite=True)
            if t_body - t_ring < cfg.min_contrast_c:
                continue
            half = vals >= 0.5 * (t_body + t_ring)
            if np.count_nonzero(half) < min_size:
                continue
            hy, hx, hflat = ys[half], xs[half], flat[half]
            cuts = silhouette_cuts(hy, hx, el_row, t.shape[0], min_size)
            for part in columns_between(hx, cuts):
                py, px, pflat = (hy, hx, hflat) if not cuts else (hy[part], hx[part], hflat[part])
                az = az_flat.take(pflat)
                a_lo, a_hi = float(az.min()), float(az.max())
                if a_hi - a_lo > max_ext:
                    continue
                area_part = int(ys.size) if not cuts else int(np.count_nonzero(part)) * ys.size // hy.size
                cands.append(BodyPart(py, px, t_body, t_ring, area_part, a_lo, a_hi, pflat, az))
        groups = merge_parts(cands, rim)
        for members in groups:
            parts = [cands[i] for i in members]
            if len(parts) == 1:  # one part: its pixels, azimuths and their extent as computed above
                p0 = parts[0]
                hy, hx, flat, az, a_lo, a_hi = p0.ys, p0.xs, p0.flat, p0.az, p0.a_lo, p0.a_hi
            else:
                hy = np.concatenate([p.ys for p in parts])
                hx = np.concatenate([p.xs for p in parts])
                flat = np.concatenate([p.flat for p in parts])
                az = np.concatenate([p.az for p in parts])
                a_lo, a_hi = float(az.min()), float(az.max())
            if a_hi - a_lo > max_ext:
                continue
            t_med = median(t_flat.take(flat), finite=True)
            if t_med > hi - cfg.max_median_below_top_c:
                continue
            el = el_flat.take(flat)
            if float(el.max() - el.min()) < min_height:
                continue  # as thin as the optics' blur: a hot line, a hot object's sliver over an edge
            main = max(members, key=lambda i: cands[i].area)
            labels_img.ravel()[flat] = len(blobs) + 1  # labels_img is contiguous: ravel() is a view
            blobs.append(
                ThermalBlob(
                    label=len(blobs) + 1,
                    bearing_rad=median(az, finite=True),
                    extent_rad=(a_lo, a_hi),
                    temperature_c=t_med,
                    background_c=cands[main].t_ring,
                    area_px=sum(cands[i].area for i in members),
                    bbox=(
                        f * int(hx.min()),
                        f * int(hy.min()),
                        min(f * int(hx.max()) + f - 1, w_full - 1),
                        min(f * int(hy.max()) + f - 1, h_full - 1),
                    ),
                    elevation_rad=(float(el.min()), float(el.max())),
                )
            )
        return ThermalPersons(blobs, labels_img, t_full, rim, f, (h_full, w_full))
