"""Image regions of one body: a hot object's excluded rim can cut a person's image into several regions.

Used by the range rule (:mod:`lasertherm.fusion.pipeline`): a surface's echoes on another region's pixels
are on the body (:func:`on_a_region`), the width a surface's range must make body-sized is that of the
whole body (:func:`body_extent`), and two regions that got the same surface are one person
(:func:`merge_twins`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.persons import PersonDetection
from lasertherm.fusion.surface import Surface
from lasertherm.fusion.thermal_persons import ThermalBlob, ThermalPersons

__all__ = ["body_extent", "merge_twins", "on_a_region", "spans_regions", "wide_candidates", "wide_enough"]


def on_a_region(
    found: ThermalPersons, v: npt.NDArray[np.intp], u: npt.NDArray[np.intp]
) -> npt.NDArray[np.bool_]:
    """(M,) True where frame pixels ``(v, u)`` lie on any person region (label > 0) of ``found``."""
    f = found.scale
    gh, gw = found.label_grid.shape
    return np.asarray(found.label_grid[np.minimum(v // f, gh - 1), np.minimum(u // f, gw - 1)] > 0)


def spans_regions(
    found: ThermalPersons, blob: ThermalBlob, uv: npt.NDArray[np.float64], in_image: npt.NDArray[np.bool_]
) -> bool:
    """Do some of the echoes at pixels ``uv`` (those ``in_image``) land on another person region than
    ``blob`` or on a hot object's excluded rim? A surface spanning the parts of a body that the rim cut
    apart does; smoke echoes near the rig on a far person's pixels (they inherit that person's pixels) do
    not."""
    v, u = found.pixel_index(uv[in_image])
    other = on_a_region(found, v, u) & ~found.contains_at(blob, v, u, margin_px=0)
    return bool(np.any(other | found.on_rim_at(v, u)))


def body_extent(found: ThermalPersons, blob: ThermalBlob, max_gap_rad: float) -> float:
    """Bearing width (rad) of ``blob`` together with the regions overlapping it in bearing or at most
    ``max_gap_rad`` beside it: a hot object's excluded rim (``rim_px`` each side of it) can cut one body into
    several regions, each narrower than the body."""
    lo, hi = blob.extent_rad
    for b in found.blobs:
        near = b.extent_rad[0] <= hi + max_gap_rad and b.extent_rad[1] >= lo - max_gap_rad
        if b.label != blob.label and near:
            lo, hi = min(lo, b.extent_rad[0]), max(hi, b.extent_rad[1])
    return hi - lo


def merge_twins(
    persons: list[tuple[PersonDetection, Surface | None]],
) -> list[tuple[PersonDetection, Surface | None]]:
    """Drop a person whose surface shares at least half of its beams with a larger surface of another
    person at the same range (within ``max(5 cm, 1 % r)``, the link tolerance); the person kept gets the
    union of both extents."""
    sizes = [s.index.size if s is not None else 0 for _, s in persons]
    if sum(n > 0 for n in sizes) < 2:
        return persons
    keep: list[int] = []
    for i in sorted(range(len(persons)), key=lambda i: -sizes[i]):
        p, s = persons[i]
        twin = None if s is None else _twin_of(s, [(j, persons[j][1]) for j in keep])
        if twin is None:
            keep.append(i)
            continue
        q = persons[twin][0]
        if q.bearing_extent_rad is not None and p.bearing_extent_rad is not None:
            q.bearing_extent_rad = (
                min(q.bearing_extent_rad[0], p.bearing_extent_rad[0]),
                max(q.bearing_extent_rad[1], p.bearing_extent_rad[1]),
            )
    return [persons[i] for i in sorted(keep)]


def _twin_of(s: Surface, kept: list[tuple[int, Surface | None]]) -> int | None:
    for j, t in kept:
        if t is None:
            continue
        if abs(s.range_m - t.range_m) > max(0.05, 0.01 * t.range_m):
            continue  # (tested first: the cheap half of the rule)
        shared = np.intersect1d(s.index, t.index, assume_unique=True).size
        if 2 * shared >= s.index.size:
            return j
    return None


def wide_enough(cands: list[Surface], extent_rad: float, sc: SurfaceConfig) -> list[Surface]:
    """Surfaces at a range where the person's image extent is at least ``sc.min_body_width_m`` wide (or
    strongly supported): a smoke echo near the rig on a far person's pixels makes the person too narrow."""
    return [
        c
        for c in cands
        if (c.support >= sc.strong_support and not sc.check_all)
        or extent_rad * c.range_m >= sc.min_body_width_m
    ]


def wide_candidates(
    found: ThermalPersons,
    blob: ThermalBlob,
    window: tuple[float, float],
    cands: list[Surface],
    *,
    sc: SurfaceConfig,
    max_gap_rad: float,
    project: Callable[
        [npt.NDArray[np.float64], npt.NDArray[np.float64]],
        tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]],
    ],
) -> list[Surface]:
    """Candidates wide enough (:func:`wide_enough`) for the bearing window ``(lo, hi)``; for the whole region
    also those wide enough for the body (:func:`body_extent`) whose echoes, projected by ``project``
    (angles, ranges -> pixels, in image), land on another region too (:func:`spans_regions`).
    ``max_gap_rad`` 0: every candidate (a search for a surface covering only a part of the region)."""
    if max_gap_rad <= 0:
        return cands
    lo, hi = window
    ok = {id(c) for c in wide_enough(cands, hi - lo, sc)}
    body = body_extent(found, blob, max_gap_rad)
    if window == blob.extent_rad and body > hi - lo:
        spans = [
            c
            for c in wide_enough(cands, body, sc)
            if id(c) not in ok and spans_regions(found, blob, *project(c.angle_rad, c.points_range_m))
        ]
        ok |= {id(c) for c in spans}
    return [c for c in cands if id(c) in ok]
