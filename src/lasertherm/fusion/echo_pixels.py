"""The pixels of a scan's beams in one frame: projected once, looked up for each set of echoes.

The person rule (:mod:`lasertherm.fusion.pipeline`) checks a surface's echoes against the person's pixels
several times per frame: every candidate surface, the grown surface's temperature, the other parts of a
region. Each check projected its echoes anew (``r (cos a, sin a, 0)``, ``T_camera_laser``, the camera
model). A beam's pixel depends only on its angle and range, and numpy's element-wise arithmetic gives an
element the same value whatever array it is computed in. So the paired scan's valid beams that can be in
view are projected once per frame (with the same arithmetic), and a set of echoes that are that scan's
own beams — same angle, same range, checked value for value — takes their rows. Any other set (echoes of
the frame's other scans, in smoke) is projected as before. What is derived per pixel (on the person's
region, the bilinear temperature) is likewise computed once per frame for all in-image beams: one call
instead of one per check, whose fixed cost was most of its time.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.projection import sample_bilinear
from lasertherm.sensors import LaserScan

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]
#: ``(angle_rad (M,), range_m (M,)) -> (uv (M, 2), in_image (M,))``
Projector = Callable[[FloatArray, FloatArray], tuple[FloatArray, BoolArray]]

__all__ = ["ScanPixels"]


class ScanPixels:
    """The pixels of ``scan``'s valid beams among ``index`` (scan indices), projected with ``project``.

    Attributes:
        angle_rad, range_m: (M,) the beams (angle ``angle_min + angle_increment · i`` as the surface rule
            computes it).
        uv: (M, 2) their pixels; in_image: (M,) in front of the camera and inside the image.
    """

    def __init__(self, scan: LaserScan, index: IntArray, project: Projector) -> None:
        idx = index[scan.valid[index]]
        self._row = np.full(scan.n_beams, -1, dtype=np.intp)  # scan index -> row (-1: not held)
        self._row[idx] = np.arange(idx.size)
        self._angle_min, self._inc = scan.angle_min, scan.angle_increment
        self.angle_rad: FloatArray = scan.angle_min + scan.angle_increment * idx.astype(np.float64)
        self.range_m: FloatArray = scan.ranges[idx]
        self.project = project  # the projector, for echoes that are not the scan's beams
        self.uv, self.in_image = project(self.angle_rad, self.range_m)
        self._values: dict[Hashable, npt.NDArray[np.generic]] = {}

    def rows_of(self, angle_rad: FloatArray, range_m: FloatArray) -> IntArray | None:
        """Rows of the echoes ``(angle_rad, range_m)`` (K,) if every one is a held beam with exactly that
        angle and range, else None (project them yourself)."""
        if angle_rad.size == 0:
            return None
        k = np.rint((angle_rad - self._angle_min) / self._inc).astype(np.intp)
        if k.min() < 0 or k.max() >= self._row.size:
            return None
        rows = self._row[k]
        if rows.min() < 0:
            return None
        # np.array_equal, without its per-call overhead
        same = (
            range_m.shape == angle_rad.shape
            and bool((self.angle_rad[rows] == angle_rad).all())
            and bool((self.range_m[rows] == range_m).all())
        )
        return rows if same else None

    def per_pixel(
        self, key: Hashable, fn: Callable[[FloatArray], npt.NDArray[np.generic]]
    ) -> npt.NDArray[np.generic]:
        """(M, ...) ``fn(uv[in_image])`` at the in-image rows (zero elsewhere), computed once per ``key``;
        ``fn`` maps pixels (N, 2) to (N, ...) values and must act pixel by pixel (its value at a pixel may not
        depend on the other pixels)."""
        if key not in self._values:
            inside = fn(self.uv[self.in_image])
            out = np.zeros((self.in_image.size, *inside.shape[1:]), dtype=inside.dtype)
            out[self.in_image] = inside
            self._values[key] = out
        return self._values[key]

    def echoes(  # noqa: PLR0917  (the pipeline's one call passes them in order)
        self,
        angle_rad: FloatArray,
        range_m: FloatArray,
        key: Hashable,
        pixel_parts: Callable[..., BoolArray],
        on_person: Callable[[BoolArray], BoolArray],
        image: npt.NDArray[np.float32] | None,
        temperatures: bool,
    ) -> tuple[int, BoolArray, npt.NDArray[np.float32] | None]:
        """For echoes ``(angle_rad, range_m)`` (K,): how many are in the image, which of those are on the
        person ``key`` and, if ``temperatures`` (and an ``image``), the bilinear temperatures of those.
        ``pixel_parts(uv[, temperatures_at_uv, shared])``: what decides it pixel by pixel (``shared(name,
        fn)``: per-pixel values ``fn(uv)`` that are the same for every person, computed once);
        ``on_person(parts)``: the decision for one set of pixels from those. Echoes that are the scan's beams
        (:meth:`rows_of`) take their rows, with the parts and temperatures computed once per frame for all
        in-image beams; other echoes are projected here."""
        rows = self.rows_of(angle_rad, range_m)
        if rows is None:
            uv, in_img = self.project(angle_rad, range_m)
            on = on_person(pixel_parts(uv[in_img]))
            t = sample_bilinear(image, uv[in_img][on]) if temperatures and image is not None else None
            return int(np.count_nonzero(in_img)), on, t
        rows_in = rows[self.in_image[rows]]

        def t_all() -> npt.NDArray[np.float32]:  # (M,) the bilinear temperature of every in-image beam
            assert image is not None  # asked for only with a frame
            return np.asarray(self.per_pixel("t", lambda uv: sample_bilinear(image, uv)), dtype=np.float32)

        def shared(name: str, fn: Callable[[FloatArray], npt.NDArray[np.generic]]) -> npt.NDArray[np.generic]:
            # values per pixel that are the same for every key (computed once): their in-image rows
            return self.per_pixel(("shared", name), fn)[self.in_image]

        parts = self.per_pixel(key, lambda uv: pixel_parts(uv, lambda: t_all()[self.in_image], shared))
        on = on_person(np.asarray(parts[rows_in], dtype=bool))
        t = np.asarray(t_all()[rows_in[on]], dtype=np.float32) if temperatures and image is not None else None
        return int(rows_in.size), on, t
