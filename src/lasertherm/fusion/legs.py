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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from itertools import combinations
from typing import TYPE_CHECKING

import numpy as np

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.surface import Surface, solid_surfaces
from lasertherm.sensors import LaserScan

if TYPE_CHECKING:
    from lasertherm.fusion.pipeline import FusionPipeline
    from lasertherm.fusion.thermal_persons import ThermalBlob, ThermalPersons

__all__ = [
    "MAX_GAP_M",
    "MAX_LEG_M",
    "MAX_PAIR_M",
    "MAX_STRIDE_M",
    "MIN_LEG_M",
    "covers",
    "leg_pair",
    "might_be_a_leg",
]

#: A leg's surface is at least this wide (chord, m): narrower is a rod, a mixed pixel.
MIN_LEG_M = 0.04
#: ... and at most this wide (chord, m): wider is a torso.
MAX_LEG_M = 0.25
#: Largest gap between the legs' inner edges (m).
MAX_GAP_M = 0.3
#: Largest range difference of the two legs (m): one a stride ahead of the other.
MAX_STRIDE_M = 0.5
#: Largest width of the pair, outer edge to outer edge (m).
MAX_PAIR_M = 0.65
#: Legs whose nearest points are closer in range than this (m) stand side by side: neither is the nearer.
TIE_M = 0.03
#: Beams in the gap between the legs see this far (m) or more behind them.
MIN_GAP_DEPTH_M = 0.3


def might_be_a_leg(surf: Surface | None, extent_rad: tuple[float, float], scans: Sequence[LaserScan]) -> bool:
    """Is it worth looking for legs? No surface at all; one narrow enough for a leg that covers less than
    60 % of the person's image extent at its range (a torso's surface covers most of it); or one with a
    beam inside its span that is none of its own and sees far behind it in one of the frame's ``scans``
    (the wall between two legs linked over the gap; a body is opaque). A torso in clear air is none."""
    if surf is None:
        return True
    if surf.width_m <= MAX_LEG_M and surf.width_m < 0.6 * (extent_rad[1] - extent_rad[0]) * surf.range_m:
        return True
    idx = surf.index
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


def _pair(a: Surface, b: Surface) -> Surface | None:
    """The two surfaces as one body's legs (module docstring), or None if they are not a pair of legs."""
    for s in (a, b):
        if not (MIN_LEG_M <= s.width_m <= MAX_LEG_M) or s.angle_rad.size == 0:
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


def leg_pair(
    scan: LaserScan,
    lo_rad: float,
    hi_rad: float,
    config: SurfaceConfig | None = None,
    context: Sequence[LaserScan] = (),
) -> Surface | None:
    """The legs of one person between bearings ``lo_rad`` and ``hi_rad`` (its image extent) as one surface
    (module docstring), or None. ``context``: the frame's other scans (:func:`.surface.solid_surfaces`)."""
    cfg = config or SurfaceConfig()
    # only neighbouring beams (of the scans together) link: the gap between the legs separates them
    fine = replace(cfg, link_gap_deg=0.0, link_gap_frac=0.0, link_gap_max_beams=1)
    legs = solid_surfaces(scan, lo_rad, hi_rad, fine, local_min_width_m=MIN_LEG_M, context=context, limit=4)
    best: Surface | None = None
    for a, b in combinations(legs, 2):
        pair = _pair(a, b)
        if pair is not None and (best is None or pair.points_range_m.size > best.points_range_m.size):
            best = pair
    return best


def legs_of(
    pipe: FusionPipeline, scan: LaserScan, found: ThermalPersons, blob: ThermalBlob, surf: Surface | None
) -> Surface | None:
    """The legs of the person of image region ``blob`` in ``pipe``'s frame of ``scan`` as one surface, if
    :func:`might_be_a_leg` (given its surface so far, ``surf``) and :func:`leg_pair` finds them, the pair
    covers ``surf`` (the body never shrinks) and at least half of its echoes in the image land on the
    person's pixels; else None."""
    if not might_be_a_leg(surf, blob.extent_rad, [scan, *pipe._context]):
        return None
    pair = leg_pair(scan, *blob.extent_rad, pipe._sc, pipe._context)
    if pair is None or (surf is not None and not covers(pair, surf, 2 * abs(scan.angle_increment))):
        return None
    n_in, on, _t = pipe._echoes_on_person(found, blob, pair)
    return pair if n_in >= 3 and 2 * int(np.count_nonzero(on)) >= n_in else None
