"""A far leg seen by one beam: the candidates :func:`.legs.legs_together` pairs besides runs of beams.

A leg is 11–18 cm wide. Where a scanner's neighbouring beams lie ``s`` apart at the leg's range, a leg covers
2–4 of them, but the beams at its edges mix the leg with the wall behind it (a beam's footprint is as wide as
the spacing) and return a range between the two, no echo of the leg: a scan shows a far leg as one or two
beams (the family's leg-height member, 0.5° at 5–6.4 m: legs of 1–2 beams a scan, a gap of one beam). With
smoke holes the one-beam leg of a scan is often the only one: a run of two beams never forms, and the body's
two legs are never judged together. So a beam of the person's window at which **two or more of the frame's
own scans** give echoes within the link tolerance of each other (plus ``link_speed_mps`` times their time
apart), none of them with an echo at that range on a neighbouring beam of its scan, is a one-beam leg, where
``s`` is at least ``legs.MIN_LEG_M`` (4 cm: 0.5° beyond 4.6 m, 0.25° beyond 9.2 m): nearer, a leg is more
beams than its mixed edges can take away. Independent smoke draws of two scans rarely agree at one beam; a
wall or another still surface does, but it goes on over the neighbouring beams (the wall seen through the
legs' gap and beside them): an echo with a neighbour at its range is a run's (:func:`.surface.solid_surfaces`
finds runs), not a one-beam leg; and a leg stands in front of what is behind it: a beam within two of it
in one of those scans sees more than ``see_through_m`` (or 5 %) beyond it (its mixed edge, the gap, the
wall beside it; a wall's beam, its neighbours faded or lost to smoke, has nothing farther beside it: in a
constructed scene at 6 m with the wall's echoes faded, such beams were paired as legs at the wall's
range). Scans of past frames moved to now (:mod:`.frame_history`) do not count (one
beam's echoes of other times, moved by the image's bearing, agree by the compensation, not by the body).

The candidate is no surface by itself: :func:`.legs.legs_together` pairs it with another leg and judges the
pair as one surface (a leg's width is its chord plus one spacing: one spacing here, at least ``MIN_LEG_M``),
and the nearer leg, whose range is the pair's, must be a whole leg (``MIN_NEAR_LEG_M``) unless the two are at
one range: a one-beam leg gives the range only when the legs stand side by side.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.surface import Surface, link_tol_rel
from lasertherm.sensors import LaserScan

__all__ = ["one_beam_legs"]


def one_beam_legs(
    scan: LaserScan,
    win: npt.NDArray[np.intp],
    own: Sequence[LaserScan],
    cfg: SurfaceConfig,
    min_leg_m: float,
    see_through_m: float,
) -> list[Surface]:
    """The one-beam legs (module docstring) in the window ``win`` (scan indices of ``scan``, the paired scan)
    of the frame's own scans ``own`` (``scan`` first, the same beam geometry). ``min_leg_m``: the narrowest
    leg (``legs.MIN_LEG_M``), the least beam spacing at the leg's range; ``see_through_m``: how far beyond it
    a beam beside it must see (``legs.SEE_THROUGH_M``). Each is a :class:`.surface.Surface`
    of one index: its range the mean of its echoes, its bearing the beam's, width 0 (its chord)."""
    if len(own) < 2:
        return []
    inc = abs(scan.angle_increment)
    tol_rel = link_tol_rel(scan, cfg)
    t_s = np.array([(s.stamp_ns - scan.stamp_ns) * 1e-9 for s in own])
    out: list[Surface] = []
    n = scan.n_beams
    for i in win:
        k = np.array([j for j, s in enumerate(own) if s.valid[i] and not _has_neighbour(s, int(i), n, cfg)])
        if k.size < 2:
            continue
        k = k.astype(np.intp)
        r = np.array([float(own[j].ranges[i]) for j in k])
        o = np.argsort(r, kind="stable")
        r, k = r[o], k[o]
        # runs of echoes each within the link tolerance (and the body's motion between them) of the next
        tol = np.maximum(cfg.link_tol_m, tol_rel * r[:-1]) + cfg.link_speed_mps * np.abs(np.diff(t_s[k]))
        cuts = np.concatenate(([0], np.flatnonzero(np.diff(r) > tol) + 1, [r.size]))
        for a, b in pairwise(cuts):
            rr = r[a:b]
            r_leg = float(np.mean(rr))
            if np.unique(k[a:b]).size < 2 or r_leg * inc < min_leg_m:
                continue
            beyond = r_leg + max(see_through_m, 0.05 * r_leg)
            if not any(_sees_beyond(s, int(i), n, beyond) for s in own):
                continue
            ang = np.full(rr.size, scan.angle_min + scan.angle_increment * float(i))
            main = np.array([i], dtype=np.intp) if np.any(k[a:b] == 0) else np.zeros(0, dtype=np.intp)
            one = np.array([i], dtype=np.intp)
            out.append(Surface(float(np.mean(rr)), float(ang[0]), one, 0.0, 0.0, 0.0, ang, rr, main, 0))
    return out


def _has_neighbour(s: LaserScan, i: int, n: int, cfg: SurfaceConfig) -> bool:
    """Has beam ``i`` of scan ``s`` (``n`` beams; a valid echo) a neighbour (``i ± 1``) with an echo within
    the link tolerance of its range (it is part of a run: a wall, not a leg seen by one beam)?"""
    r = float(s.ranges[i])
    tol = max(cfg.link_tol_m, link_tol_rel(s, cfg) * r)
    return any(0 <= j < n and bool(s.valid[j]) and abs(float(s.ranges[j]) - r) <= tol for j in (i - 1, i + 1))


def _sees_beyond(s: LaserScan, i: int, n: int, beyond_m: float) -> bool:
    """Does a beam within two of beam ``i`` of scan ``s`` (``n`` beams) echo beyond ``beyond_m``?"""
    near = (i - 2, i - 1, i + 1, i + 2)
    return any(0 <= j < n and bool(s.valid[j]) and float(s.ranges[j]) > beyond_m for j in near)
