"""Two legs, one body: a scan plane at leg height (≈ 0.3–0.6 m, common on robots).

There the laser sees a standing person as two narrow surfaces (legs 11–18 cm wide, 0–30 cm apart) with a
gap between them through which beams reach the wall, while the thermal image sees the whole body, one region
whose extent is the torso's and arms' (wider than the legs). The surface rule alone finds one leg (the other
one looks like a second person beside it) or, when the legs link across the gap, refuses the pair: beams
pass it (its opacity test, made for a pile-up of smoke). :func:`leg_pair` finds the legs as surfaces of
their own (only neighbouring beams linked, so the gap separates them; each judged by the surface rule's
checks in its own span) and makes the pair one surface:

- both narrow (chord ≤ ``MAX_LEG_M``), side by side (no overlap in bearing; inner edges ≤ ``MAX_GAP_M``
  apart at their range), at ranges within ``MAX_STRIDE_M`` of each other (one leg ahead of the other),
  together no wider than ``MAX_PAIR_M``;
- the range is the **nearer leg's** nearest point: docs/fusion.md's range is the distance to the body's
  nearest point (what a robot must not drive into), and at leg height that is the nearer leg; the mean of
  the pair would be a point in the gap, where there is no body. Its bearing is that leg's nearest point's
  (the contract's bearing with a range), or, for legs side by side at one range (within ``TIE_M``, the
  noise: neither is the nearer), the middle of the two legs' nearest points;
- its support is the two legs' together, so the pipeline's smoke rules (confirmation over scans and frames,
  no jump from the track's last range) apply to it as to any surface.

In smoke the legs have holes (smoke echoes in front, no returns), and with only neighbouring beams linked
each leg falls apart. Then the legs are linked as any surface is (over the holes, and so over the legs' gap
too), over the whole image extent (at leg height it ends at the legs' outer edges: the usual edge margin
would cut them), and :func:`split_legs` splits that surface at the gap: in each of the frame's scans the one
run between the surface's echoes through which a beam sees behind it (two such runs: beams pass the surface,
smoke, not legs), the other scans' echoes moved so that their gap is the paired scan's (the legs swing by a
few centimetres between scans). Each side must be a leg of two beams at least, the two a pair as above, and
the image must make the body at least ``min_body_width_m`` wide at the pair's range.

Farther away (4–6 m with a 0.5° scanner) the legs are 2–4 beams each and their gap 2–3 beams, wider than
the link gap: the legs do not link to each other, and in smoke neither alone has the beams a surface of the
person's extent needs. :func:`legs_together` then takes each leg's run (of every scan of the frame) and
judges the two **together** by the surface rule's checks (beams, span, echoes above the smoke's, opacity);
the nearer leg, which gives the range, must be a whole leg wide (a clump of smoke echoes beside one leg is
narrower).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from itertools import combinations, pairwise
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.body_regions import wide_enough
from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.one_beam_legs import one_beam_legs
from lasertherm.fusion.persons import nearest_point
from lasertherm.fusion.surface import (
    Surface,
    _behind_share,
    _stands_out,
    same_beams_scans,
    solid_surfaces,
    window_indices,
)
from lasertherm.sensors import LaserScan

IntArray = npt.NDArray[np.intp]
FloatArray = npt.NDArray[np.float64]

if TYPE_CHECKING:
    from lasertherm.fusion.pipeline import FusionPipeline
    from lasertherm.fusion.thermal_persons import ThermalBlob, ThermalPersons

__all__ = [
    "MAX_GAP_M",
    "MAX_LEG_M",
    "MAX_PAIR_M",
    "MAX_STRIDE_M",
    "MIN_LEG_M",
    "PlaneByRange",
    "covers",
    "leg_pair",
    "legs_plane",
    "legs_plane_of",
    "legs_together",
    "might_be_a_leg",
]

#: A leg's surface is at least this wide (chord, m): narrower is a rod, a mixed pixel.
MIN_LEG_M = 0.04
#: ... and at most this wide (chord, m): wider is a torso.
MAX_LEG_M = 0.25
#: The nearer of two legs is seen whole (the other leg may hide a part of the farther one only): at least
#: this wide across the line of sight (m, its bearings' span plus a beam's spacing at its range; legs are
#: 11–18 cm, less a beam lost at each edge).
MIN_NEAR_LEG_M = 0.08
#: Largest gap between the legs' inner edges (m).
MAX_GAP_M = 0.3
#: Largest range difference of the two legs (m): one a stride ahead of the other.
MAX_STRIDE_M = 0.5
#: Largest width of the pair, outer edge to outer edge (m).
MAX_PAIR_M = 0.65
#: Legs whose nearest points are closer in range than this (m) stand side by side: neither is the nearer.
TIE_M = 0.03
#: Beams looked at beside a surface for the nearer body framing it (:func:`might_be_a_leg`).
GAP_FRAME_BEAMS = 3
#: Beams in the gap between the legs see this far (m) or more behind them.
MIN_GAP_DEPTH_M = 0.3
#: A beam seeing this far (m, or 5 % of the range) behind a surface passes it: the gap between two legs
#: (:func:`split_legs`); the legs' own echoes lie within a leg's radius of their front.
SEE_THROUGH_M = 0.15
#: Largest sideways move (m) of the legs between the frame's scans (a walker's 2 m/s over 50 ms, and more).
MAX_SWING_M = 0.15
#: The scan plane crosses a standing body's legs where it lies below this share of the body's height from
#: its feet (the hips are at about half of it).
LEGS_TOP = 0.5
#: A standing body whose image region lies wholly inside the image is at least this tall (m): a candidate
#: surface nearer than the range at which the region would be shorter is no standing body's legs
#: (:class:`PlaneByRange`).
MIN_STANDING_M = 1.0


def might_be_a_leg(surf: Surface | None, extent_rad: tuple[float, float], scans: Sequence[LaserScan]) -> bool:
    """Is it worth looking for legs? No surface at all; one narrow enough for a leg that covers less than
    60 % of the person's image extent at its range (a torso's surface covers most of it); one with a
    beam inside its span that is none of its own and sees far behind it in one of the frame's ``scans``
    (the wall between two legs linked over the gap; a body is opaque); or one seen through a gap in
    something nearer (:func:`_seen_through_a_gap`: the wall between a near body's legs, found where the
    legs themselves fail the surface rule). A torso in clear air is none."""
    if surf is None:
        return True
    if surf.width_m <= MAX_LEG_M and surf.width_m < 0.6 * (extent_rad[1] - extent_rad[0]) * surf.range_m:
        return True
    idx = surf.index
    if _seen_through_a_gap(surf, scans):
        return True
    if idx.size < 4 or int(idx[-1] - idx[0]) + 1 == idx.size:
        return False
    missing = np.setdiff1d(np.arange(idx[0], idx[-1] + 1), idx)
    far = surf.range_m + MIN_GAP_DEPTH_M
    with np.errstate(invalid="ignore"):
        return any(
            bool(np.any(s.valid[missing] & (s.ranges[missing] > far)))
            for s in scans
            if s.n_beams == scans[0].n_beams
        )


def _seen_through_a_gap(surf: Surface, scans: Sequence[LaserScan]) -> bool:
    """Is ``surf`` seen through a gap in something nearer: in one of the frame's ``scans`` the first valid
    beams beside its span on both sides (within ``GAP_FRAME_BEAMS``) lie more than ``MIN_GAP_DEPTH_M`` in
    front of it? The wall seen between a near body's two legs is such a surface (a body is opaque, a wall
    behind it is not the person's)."""
    if surf.index.size == 0:
        return False
    lo, hi = int(np.min(surf.index)), int(np.max(surf.index))
    near = surf.range_m - MIN_GAP_DEPTH_M
    n = scans[0].n_beams
    for s in scans:
        if s.n_beams != n:
            continue
        # beam by beam (at most GAP_FRAME_BEAMS each side): a few scalar look-ups, not a dozen array calls
        valid, ranges = s.valid, s.ranges
        if all(
            _first_valid_nearer(valid, ranges, start, step, n, near)
            for start, step in ((lo - 1, -1), (hi + 1, 1))
        ):
            return True
    return False


def _first_valid_nearer(
    valid: npt.NDArray[np.bool_], ranges: npt.NDArray[np.floating], start: int, step: int, n: int, near: float
) -> bool:
    """Is the first valid beam of ``start, start + step, …`` (``GAP_FRAME_BEAMS`` beams, those in ``0 … n-1``)
    nearer than ``near``? (False without one.)"""
    for i in range(start, start + step * GAP_FRAME_BEAMS, step):
        if 0 <= i < n and valid[i]:
            return float(ranges[i]) < near
    return False


def covers(pair: Surface, surf: Surface, slack_rad: float) -> bool:
    """Does ``pair`` span at least ``surf``'s bearings (less ``slack_rad`` at each end)? Legs found in place
    of a surface must not shrink the body (a torso with a hole in it is no pair of legs)."""
    if surf.angle_rad.size == 0 or pair.angle_rad.size == 0:
        return False
    return bool(
        np.min(pair.angle_rad) <= np.min(surf.angle_rad) + slack_rad
        and np.max(pair.angle_rad) >= np.max(surf.angle_rad) - slack_rad
    )


def _chord(a0: float, r0: float, a1: float, r1: float) -> float:
    return float(np.sqrt(max(r0 * r0 + r1 * r1 - 2.0 * r0 * r1 * np.cos(a1 - a0), 0.0)))


def _pair(a: Surface, b: Surface, footprint_rad: float = 0.0) -> Surface | None:
    """The two surfaces as one body's legs (module docstring), or None if they are not a pair of legs.
    ``footprint_rad``: a leg is its chord plus this angle at its range wide (a beam's spacing: a far leg
    of two beams is twice their spacing wide, not once)."""
    for s in (a, b):
        if (
            s.width_m + footprint_rad * s.range_m < MIN_LEG_M
            or s.width_m > MAX_LEG_M
            or s.angle_rad.size == 0
        ):
            return None
    if abs(a.range_m - b.range_m) > MAX_STRIDE_M:
        return None
    left, right = (a, b) if np.min(a.angle_rad) < np.min(b.angle_rad) else (b, a)
    lo_gap, hi_gap = float(np.max(left.angle_rad)), float(np.min(right.angle_rad))
    if hi_gap <= lo_gap:
        return None  # overlapping in bearing: not side by side
    r_mid = 0.5 * (a.range_m + b.range_m)
    if r_mid * (hi_gap - lo_gap) > MAX_GAP_M:
        return None
    a0, a1 = float(np.min(left.angle_rad)), float(np.max(right.angle_rad))
    r0 = float(left.points_range_m[np.argmin(left.angle_rad)])
    r1 = float(right.points_range_m[np.argmax(right.angle_rad)])
    width = _chord(a0, r0, a1, r1)
    if width > MAX_PAIR_M:
        return None
    near = a if a.range_m <= b.range_m else b
    # legs side by side at one range (within the noise): no nearer one; the middle of their nearest points
    bearing = (
        0.5 * (a.bearing_rad + b.bearing_rad) if abs(a.range_m - b.range_m) < TIE_M else near.bearing_rad
    )
    ang = np.concatenate([a.angle_rad, b.angle_rad])
    rng = np.concatenate([a.points_range_m, b.points_range_m])
    o = np.argsort(ang, kind="stable")
    return Surface(
        near.range_m,
        bearing,
        np.union1d(a.index, b.index).astype(np.intp),
        a.support + b.support,
        max(a.rms_m, b.rms_m),
        width,
        ang[o],
        rng[o],
        np.union1d(a.main_index, b.main_index).astype(np.intp),
        max(a.scans_agreeing, b.scans_agreeing),
    )


def _side(
    a: FloatArray, r: FloatArray, surf: Surface, scan: LaserScan, n_all: int, front_depth_m: float
) -> Surface:
    """Echoes ``(a, r)`` of ``surf`` (bearings moved to ``scan``'s time) as a surface of their own (a leg)."""
    o = np.argsort(a, kind="stable")
    a, r = a[o], r[o]
    rng, bearing = nearest_point(a, r, front_depth_m)
    own = np.unique(np.rint((a - scan.angle_min) / scan.angle_increment)).astype(np.intp)
    return Surface(
        rng,
        bearing,
        own,
        surf.support * a.size / max(n_all, 1),
        surf.rms_m,
        _chord(float(a[0]), float(r[0]), float(a[-1]), float(r[-1])),
        a,
        r,
        np.intersect1d(surf.main_index, own).astype(np.intp),
        surf.scans_agreeing,
    )


def _see_through(
    s: LaserScan, span: IntArray, values: FloatArray, far_m: float
) -> tuple[npt.NDArray[np.bool_], tuple[int, int] | None]:
    """Scan ``s`` over the scan indices ``span``: which beams are echoes of the surface (ranges in
    ``values``), and its one *see-through hole* (first and last position in ``span`` of the run between two
    of its echoes holding a beam beyond ``far_m``), or None if it has none or more than one."""
    r = s.ranges[span]
    own = s.valid[span] & np.isin(r, values)
    with np.errstate(invalid="ignore"):
        behind = s.valid[span] & (r > far_m)
    pos = np.flatnonzero(own)
    holes = [(int(p) + 1, int(q) - 1) for p, q in pairwise(pos) if q - p > 1]
    through = [h for h in holes if np.any(behind[h[0] : h[1] + 1])]
    return own, (through[0] if len(through) == 1 else None)


def _echoes_by_side(
    surf: Surface, scans: Sequence[LaserScan], span: IntArray, far_m: float
) -> tuple[list[FloatArray], list[FloatArray]] | None:
    """Per side of the gap (left, right): the bearings and ranges of the surface's echoes in ``scans`` over
    the scan indices ``span``, each scan's moved so that its gap (:func:`_see_through` beyond ``far_m``) is
    the first scan's; scans without one gap, or with it farther than ``MAX_SWING_M`` away, are left out.
    None if the first scan has no one gap."""
    scan = scans[0]
    inc = scan.angle_increment
    max_shift = MAX_SWING_M / (far_m * abs(inc))  # beams
    a_l: list[list[FloatArray]] = [[], []]
    r_l: list[list[FloatArray]] = [[], []]
    g_main = 0.0
    for k, s in enumerate(scans):
        if k and (s.n_beams != scan.n_beams or s.angle_increment != inc or s.angle_min != scan.angle_min):
            continue
        own, hole = _see_through(s, span, surf.points_range_m, far_m)
        if hole is None and k == 0:
            return None
        g = 0.0 if hole is None else 0.5 * (hole[0] + hole[1])
        g_main = g if k == 0 else g_main
        if hole is None or abs(g - g_main) > max_shift:
            continue
        pos = np.flatnonzero(own)
        a = scan.angle_min + inc * (span[pos] + (g_main - g))
        r = s.ranges[span[pos]]
        left = pos < hole[0]
        for side, sel in enumerate((left, ~left)):
            a_l[side].append(a[sel])
            r_l[side].append(r[sel])
    return (
        [np.asarray(np.concatenate(x), dtype=np.float64) for x in a_l],
        [np.asarray(np.concatenate(x), dtype=np.float64) for x in r_l],
    )


def split_legs(surf: Surface, scans: Sequence[LaserScan], front_depth_m: float) -> Surface | None:
    """Two legs linked over the gap between them (the usual link gap, needed over smoke holes in each leg,
    also bridges the legs' few centimetres): ``surf`` split at the gap. In each of the frame's ``scans`` the
    gap is the one run between two of the surface's echoes through which a beam sees more than
    ``SEE_THROUGH_M`` (or 5 %) behind it; a scan with two such runs sees through the body (smoke, not legs):
    none if it is ``scans[0]``, else that scan is left out, as is one without a gap. The other scans' echoes
    are moved in bearing so that their gap is the first scan's (the legs swing between scans), then each side
    is a leg of at least two beams and the two must be a pair of legs (:func:`_pair`); None otherwise."""
    if surf.index.size < 4:
        return None
    span = np.arange(int(np.min(surf.index)), int(np.max(surf.index)) + 1)
    far = float(np.max(surf.points_range_m))
    far += max(SEE_THROUGH_M, 0.05 * far)
    by_side = _echoes_by_side(surf, scans, span, far)
    if by_side is None:
        return None
    n_all = sum(a.size for a in by_side[0])
    sides = [_side(a, r, surf, scans[0], n_all, front_depth_m) for a, r in zip(*by_side, strict=True)]
    if min(s.index.size for s in sides) < 2:
        return None  # one beam is no leg (the moved echoes of one beam would make it look wide)
    return _pair(sides[0], sides[1])


def plane_at_legs(elevation_rad: tuple[float, float], offset_tan: float = 0.0) -> bool:
    """Does the scan plane cross the legs of a standing body whose image region spans the elevations
    ``elevation_rad`` (low, high; laser frame, 0 the scan plane)? At range ``d`` a body of height ``H`` on
    the floor spans ``atan(-h / d)`` to ``atan((H - h) / d)``, ``h`` the plane's height, so the plane lies at
    ``h / H = -tan(low) / (tan(high) - tan(low))`` of the body's height: at most ``LEGS_TOP``. A region cut
    by the image's bottom edge looks taller below the plane (more often yes); one cut at the top, less.
    ``offset_tan``: the camera's height above the scan plane over the body's range (``c / d``): the
    elevations are the camera's rays, whose centre lies ``c`` above the plane, so the plane's own elevation
    is ``atan(-c / d)``, and ``tan`` of each is ``c / d`` above what the plane sees (0: the body far away)."""
    t_lo, t_hi = np.tan(elevation_rad[0]) + offset_tan, np.tan(elevation_rad[1]) + offset_tan
    return bool(t_lo < 0.0 < t_hi and -t_lo <= LEGS_TOP * (t_hi - t_lo))


@dataclass(frozen=True)
class PlaneByRange:
    """Where the scan plane lies on a standing body whose image region lies wholly inside the image, at the
    elevations ``elevation_rad`` (low, high; from the camera, ``camera_height_m`` above the plane): a test of
    a candidate surface's range ``d`` — :func:`plane_at_legs` with the camera's offset ``c / d`` (the region's
    elevations are the camera's rays; uncorrected they put the camera's height, not the plane's, on the
    body: 0.76 against 0.6 m on a 1.52 m region), and ``d`` no nearer than the range at which the region
    would be a body shorter than ``MIN_STANDING_M`` (a smoke echo near the rig is no standing body's legs).
    Unlike a maybe (a region the image's edge cuts) it is sure: :func:`leg_pair` judges legs together too."""

    elevation_rad: tuple[float, float]
    camera_height_m: float

    @staticmethod
    def of(elevation_rad: tuple[float, float], camera_height_m: float) -> PlaneByRange | bool:
        """The test, or False where it says no at every range from the shortest body's on (the camera at or
        below the plane: the offset only raises the plane on the body)."""
        if camera_height_m <= 0.0:
            return False
        test = PlaneByRange(elevation_rad, camera_height_m)
        t_lo, t_hi = np.tan(elevation_rad[0]), np.tan(elevation_rad[1])
        if not t_lo < 0.0 < t_hi:
            return False
        # the plane's share of the body falls as the range shrinks (c / d grows), down to the range at which
        # the region's bottom would be the plane (c / -tan(low)): the nearest range allowed is the best case
        best = max(test.nearest_m(), 1.001 * camera_height_m / -t_lo)
        return test if test(best) else False

    def nearest_m(self) -> float:
        """The range (m) at which the region is ``MIN_STANDING_M`` tall."""
        t_lo, t_hi = np.tan(self.elevation_rad[0]), np.tan(self.elevation_rad[1])
        return float(MIN_STANDING_M / max(t_hi - t_lo, 1e-6))

    def __call__(self, range_m: float) -> bool:
        return range_m >= self.nearest_m() * (1.0 - 1e-9) and plane_at_legs(
            self.elevation_rad, self.camera_height_m / max(range_m, 1e-3)
        )


def legs_plane(
    blob: ThermalBlob, image_height_px: int, camera_height_m: float
) -> bool | Callable[[float], bool]:
    """Where the scan plane crosses the body of image region ``blob``: True when the region says it crosses
    the legs (:func:`plane_at_legs`); False when it says it does not; for a region cut by the image's top or
    bottom edge (a body close to the rig), whose elevations are then the image's, not the body's, *maybe*:
    a test of a candidate surface's range — cut at the top, the body reaches higher than its region, the
    plane lies lower on it than the region says (yes at any range); cut only at the bottom,
    :func:`plane_at_legs` with the camera's height above the plane (``camera_height_m``, the camera's centre
    in the laser frame) at that range (a near body's elevations, from the camera, are shifted by ``c / d``;
    the feet below the image only make the plane higher on the body, so a no stays a no). :func:`leg_pair`
    takes a maybe only for legs the beams see through (:func:`split_legs`). A region wholly inside the image
    whose elevations put the *camera* above the body's middle may still have the *scan plane* at its legs
    (the camera sits ``c`` above the plane): :class:`PlaneByRange`, a test of the range that is no maybe (the
    region's elevations are the body's), or False where no range a standing body may be at says yes."""
    if plane_at_legs(blob.elevation_rad):
        return True
    top_cut = blob.bbox[1] <= 0
    bottom_cut = blob.bbox[3] >= image_height_px - 1
    if top_cut:
        return lambda _range_m: True
    if not bottom_cut:
        return PlaneByRange.of(blob.elevation_rad, camera_height_m)
    if camera_height_m <= 0.0:
        return False
    el = blob.elevation_rad
    return lambda range_m: plane_at_legs(el, camera_height_m / max(range_m, 1e-3))


def leg_pair(
    scan: LaserScan,
    lo_rad: float,
    hi_rad: float,
    config: SurfaceConfig | None = None,
    context: Sequence[LaserScan] = (),
    split: bool | Callable[[float], bool] = True,
    *,
    n_own: int | None = None,
) -> Surface | None:
    """The legs of one person between bearings ``lo_rad`` and ``hi_rad`` (its image extent) as one surface
    (module docstring), or None. ``context``: the frame's other scans (:func:`.surface.solid_surfaces`).
    ``split``: also look for legs linked over their gap (:func:`split_legs`) and for legs judged together
    (:func:`legs_together`; the pipeline asks for them only where the scan plane crosses the body's legs,
    :func:`plane_at_legs`: it costs a surface search); a callable (a maybe, :func:`legs_plane`): only
    :func:`split_legs`, for surfaces at ranges it says yes to; a :class:`PlaneByRange`: both, for surfaces
    and pairs at ranges it says yes to. ``n_own``: how many of ``context`` are the frame's own scans (the
    rest moved from past frames, :mod:`.frame_history`; None: all), for :func:`legs_together`."""
    cfg = config or SurfaceConfig()
    # only neighbouring beams (of the scans together) link: the gap between the legs separates them
    fine = replace(cfg, link_gap_deg=0.0, link_gap_frac=0.0, link_gap_max_beams=1)
    legs = solid_surfaces(scan, lo_rad, hi_rad, fine, local_min_width_m=MIN_LEG_M, context=context, limit=4)
    best: Surface | None = None
    for a, b in combinations(legs, 2):
        pair = _pair(a, b)
        if pair is not None and (best is None or pair.points_range_m.size > best.points_range_m.size):
            best = pair
    if best is not None or split is False:
        return best
    at_legs: Callable[[float], bool] = (lambda _r: True) if split is True else split
    # smoke holes in the legs break the neighbours-only links: link as usual (over the holes and the legs'
    # gap), then split at the gap; beams through the gap pass the surface, which split_legs judges itself
    scans = [scan, *context]
    # (the whole image extent: at leg height it is the legs' outer edges, a margin would cut them)
    loose = replace(cfg, max_behind=1.0, edge_margin=0.0)
    for surf in solid_surfaces(scan, lo_rad, hi_rad, loose, context=context, limit=2):
        pair = split_legs(surf, scans, cfg.front_depth_m) if at_legs(surf.range_m) else None
        if pair is not None:
            return pair
    if split is not True and not isinstance(split, PlaneByRange):
        # a region the image's edge cuts (a body close to the rig): the image cannot tell the legs' height
        # from a torso's; only legs the beams see through (split_legs) are legs, not two runs of echoes
        # judged together (at torso height a torso with a smoke hole is two such runs: 1° 10 Hz dense)
        return None
    pair = legs_together(scan, lo_rad, hi_rad, cfg, context, n_own)
    return pair if pair is not None and at_legs(pair.range_m) else None


def _window_echoes(scans: Sequence[LaserScan], win: IntArray) -> tuple[IntArray, FloatArray, IntArray]:
    """Every valid echo of ``scans`` in the window ``win`` (scan indices): its position in the window, its
    range, its scan (the index into ``scans``)."""
    pos_l, r_l, sid_l = [], [], []
    for k, s in enumerate(scans):
        valid = s.valid[win]
        p = np.flatnonzero(valid)
        pos_l.append(p)
        r_l.append(s.ranges[win[p]])
        sid_l.append(np.full(p.size, k, dtype=np.intp))
    return (
        np.asarray(np.concatenate(pos_l), dtype=np.intp),
        np.asarray(np.concatenate(r_l), dtype=np.float64),
        np.asarray(np.concatenate(sid_l), dtype=np.intp),
    )


def legs_together(
    scan: LaserScan,
    lo_rad: float,
    hi_rad: float,
    config: SurfaceConfig | None = None,
    context: Sequence[LaserScan] = (),
    n_own: int | None = None,
) -> Surface | None:
    """Two legs farther apart than the link gap (a far body: at 4–6 m the legs' gap is 2–3 beams of 0.5°),
    each in smoke too small a surface of its own (2–4 beams with holes, fewer than the person's extent asks
    for), judged **together** as the body's one surface. The legs: runs of linked echoes of every scan of the
    frame, linked over holes (the usual link gap and tolerance) and linked only to neighbouring beams (the
    legs' gap may be no wider than a hole), of at least two beams on a smooth profile, paired as legs
    (:func:`_pair`, a leg's width its chord plus a beam's spacing); the nearer leg, whose range is the pair's,
    at least ``MIN_NEAR_LEG_M`` wide across the line of sight unless both are at one range (a clump of smoke
    echoes beside one leg is narrower). Then the pair must be what a surface of the window must be: at least
    ``min_beams`` echoes over at least ``min_beams`` beams (the window's, as
    :func:`.surface.solid_surfaces` shrinks it), ``min_span`` of the window, more echoes than the smoke gives
    at its range over the pair's span (the surface rule's stand-out test), no more than ``max_behind`` of the
    echoes inside either leg behind it (opaque). The pair with the most echoes wins; its support and
    ``scans_agreeing`` count both legs' echoes together. None if no pair is such. A leg may also be one beam
    of the frame's own scans (``scan`` and the first ``n_own`` of ``context``, None: all of it;
    :mod:`.one_beam_legs`: a far leg whose edge beams mix it with the wall)."""
    cfg = config or SurfaceConfig()
    win = window_indices(scan, lo_rad, hi_rad)
    n_win = int(win.size)
    min_beams = cfg.min_beams if n_win >= 2 * cfg.min_beams else max(3, min(cfg.min_beams, int(0.6 * n_win)))
    if n_win < min_beams:
        return None
    # each leg alone: no smoke checks (they are the pair's), the profile's yes; linked over holes (the
    # usual gap) and linked only to neighbouring beams (the legs' gap may be as narrow as a hole)
    runs_cfg = replace(cfg, edge_margin=0.0, min_beams=2, max_behind=1.0, excess_min=-1e9)
    near_cfg = replace(runs_cfg, link_gap_deg=0.0, link_gap_frac=0.0, link_gap_max_beams=1)
    runs = [
        run
        for c in (runs_cfg, near_cfg)
        for run in solid_surfaces(scan, lo_rad, hi_rad, c, local_min_width_m=0.0, context=context, limit=6)
    ]
    own = same_beams_scans(scan, context if n_own is None else context[:n_own])
    runs += one_beam_legs(scan, win, own, cfg, MIN_LEG_M, SEE_THROUGH_M)
    if len(runs) < 2:
        return None
    scans = same_beams_scans(scan, context)
    pos, r, sid = _window_echoes(scans, win)
    at = {int(i): k for k, i in enumerate(win)}
    best: Surface | None = None
    for a, b in combinations(runs, 2):
        pair = _pair(a, b, abs(scan.angle_increment))
        if pair is None or pair.points_range_m.size < min_beams or pair.index.size < min_beams:
            continue
        near = a if a.range_m <= b.range_m else b
        if (
            abs(a.range_m - b.range_m) >= TIE_M
            and near.range_m * (float(np.ptp(near.angle_rad)) + abs(scan.angle_increment)) < MIN_NEAR_LEG_M
        ):
            continue  # the range is the nearer leg's: it must be a whole leg, not a few smoke echoes
        if best is not None and pair.points_range_m.size <= best.points_range_m.size:
            continue
        upos = np.sort(np.array([at[int(i)] for i in pair.index], dtype=np.intp))
        if (upos[-1] - upos[0] + 1) / n_win < cfg.min_span:
            continue
        if not _stands_out(pos, r, upos, pair.points_range_m, cfg):
            continue
        if any(
            _behind_share(pos, r, np.sort([at[int(i)] for i in leg.index]), leg.points_range_m, cfg)
            > cfg.max_behind
            for leg in (a, b)
        ):
            continue
        on = np.isin(r, pair.points_range_m) & np.isin(pos, upos)
        agreeing = int(np.count_nonzero(np.bincount(sid[on], minlength=len(scans)) >= 2))
        best = replace(
            pair, support=float(np.count_nonzero(on)) / (n_win * len(scans)), scans_agreeing=agreeing
        )
    return best


def legs_of(
    pipe: FusionPipeline,
    scan: LaserScan,
    found: ThermalPersons,
    blob: ThermalBlob,
    surf: Surface | None,
    n_own: int | None = None,
) -> Surface | None:
    """The legs of the person of image region ``blob`` in ``pipe``'s frame of ``scan`` as one surface, if
    :func:`might_be_a_leg` (given its surface so far, ``surf``) and :func:`leg_pair` finds them, the pair
    covers ``surf`` (the body never shrinks) and at least half of its echoes in the image land on the
    person's pixels; else None. ``n_own``: how many of ``pipe``'s context are the frame's own scans
    (:func:`leg_pair`)."""
    if not might_be_a_leg(surf, blob.extent_rad, [scan, *pipe._context]):
        return None
    plane = legs_plane_of(pipe, found, blob)
    pair = leg_pair(scan, *blob.extent_rad, pipe._sc, pipe._context, plane, n_own=n_own)
    if pair is None or (surf is not None and not covers(pair, surf, 2 * abs(scan.angle_increment))):
        return None
    if not wide_enough([pair], blob.extent_rad[1] - blob.extent_rad[0], pipe._sc):
        return None  # the image makes the body too narrow at that range (smoke near the rig)
    n_in, on, _t = pipe._echoes_on_person(found, blob, pair)
    return pair if n_in >= 3 and 2 * int(np.count_nonzero(on)) >= n_in else None


def legs_plane_of(
    pipe: FusionPipeline, found: ThermalPersons, blob: ThermalBlob
) -> bool | Callable[[float], bool]:
    """:func:`legs_plane` of ``blob`` in ``pipe``'s camera (the image's height, the camera's height above
    the scan plane)."""
    height = found.shape[0] if found.shape is not None else found.label_grid.shape[0] * found.scale
    return legs_plane(blob, height, float(pipe.thermal_detector.T_laser_camera.t[2]))
