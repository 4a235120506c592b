"""A range only from a solid surface: runs of neighbouring beams with nearly equal ranges.

In smoke a 2D laser's first echo often comes from the smoke in front of the body, or the beam returns
nothing. Smoke echoes are scattered in range (the distance to the first registering echo is random, roughly
exponential with the visibility) while a body gives neighbouring beams with nearly equal ranges. So a range
is taken only from beams that agree on a surface:

1. **Linking.** Inside a bearing window (a person's extent from the thermal image, shrunk by
   ``edge_margin`` of its width each side), two valid beams at most ``link_gap_deg`` apart (at least
   ``link_gap_min_beams`` beam steps: one lost beam on a 1° scanner) are linked when
   their ranges differ by at most ``tol = max(link_tol_m, link_tol_rel · r, link_tol_slope · Δθ · r)``
   (``Δθ`` the beam spacing: a coarse scanner's neighbouring beams on a body's slanted side differ more).
   Beams between them may be smoke echoes or dropouts: a body seen through smoke is a surface with holes.
2. **Surfaces** are the connected sets of linked beams. One is *solid* when it has at least
   ``min_beams`` beams (fewer, down to 3, when the window holds fewer than twice that many: a coarse scanner
   or a far person) and at least ``min_support`` of the window's beams, spans at least ``min_span`` of
   the window, and its ranges follow a smooth profile (RMS about a fitted parabola at most
   ``max_rms_m + max_rms_rel · r``; a pile-up of smoke echoes wanders in range).
3. The solid surface with the most beams wins (isolated echoes and echoes far in front of the body's own run
   have fewer). Its range is the robust nearest point (:func:`lasertherm.fusion.persons.nearest_point`) of
   its beams.

No solid surface: no range (``None``), never a guess. The pipeline adds the thermal check (the surface's beams
must land on the person's pixels) and the check over time (a weakly supported surface must agree with the
previous frame's).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.fit import parabola_residuals
from lasertherm.fusion.persons import nearest_point
from lasertherm.fusion.scan_angles import beam_steps, is_full_turn
from lasertherm.fusion.stats import median
from lasertherm.sensors import LaserScan

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


@dataclass(frozen=True)
class Surface:
    """A solid surface inside a bearing window.

    Attributes:
        range_m, bearing_rad: robust nearest point of its beams.
        index: (K,) scan indices of its beams (in any of the scans); support: its echoes over the window's
            beams (times the scans); rms_m: profile RMS; width_m: chord between its first and last beam.
        angle_rad, points_range_m: its echoes (all scans, sorted by bearing, off-profile ones left out).
        main_index: scan indices of its echoes in the main scan (the one paired with the frame).
        scans_agreeing: how many of the frame's scans give it at least two echoes (independent smoke draws
            agreeing on one surface).
    """

    range_m: float
    bearing_rad: float
    index: IntArray
    support: float
    rms_m: float
    width_m: float
    angle_rad: FloatArray = field(default_factory=lambda: np.zeros(0))
    points_range_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    main_index: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    scans_agreeing: int = 1


def same_beams_scans(scan: LaserScan, context: Sequence[LaserScan]) -> list[LaserScan]:
    """``scan`` first, then the scans of ``context`` (the frame's other scans) with its beam geometry (same
    beam count, ``angle_min`` and ``angle_increment``): those whose beam ``i`` looks where ``scan``'s does."""
    return [scan] + [
        c
        for c in context
        if c is not scan
        and c.n_beams == scan.n_beams
        and c.angle_min == scan.angle_min
        and c.angle_increment == scan.angle_increment
    ]


def window_indices(scan: LaserScan, lo_rad: float, hi_rad: float) -> IntArray:
    """Scan indices whose beam angle lies in ``[lo_rad, hi_rad]`` (angles wrapped to the scan's range)."""
    inc = scan.angle_increment
    n = scan.n_beams
    i0 = (lo_rad - scan.angle_min) / inc
    i1 = (hi_rad - scan.angle_min) / inc
    a, b = (i0, i1) if i0 <= i1 else (i1, i0)
    idx = np.arange(int(np.ceil(a)), int(np.floor(b)) + 1)
    if is_full_turn(scan):
        return np.asarray(idx % n, dtype=np.intp)
    return np.asarray(idx[(idx >= 0) & (idx < n)], dtype=np.intp)


def _profile_rms(a: FloatArray, r: FloatArray, res: FloatArray | None = None) -> float:
    """RMS of ``r`` about its least-squares parabola in ``a``; ``res``: those residuals if known (of these
    very arrays, :func:`_inliers_res`)."""
    if r.size < 4:
        return 0.0
    if res is None:
        res = parabola_residuals(a - a.mean(), r)
    return float(np.sqrt(np.mean(res * res)))


def inliers(a: FloatArray, r: FloatArray, floor_m: float = 0.015) -> npt.NDArray[np.bool_]:
    """Beams of a surface that lie on its profile: residual about a parabola in bearing within
    ``max(3 σ, floor_m)`` (σ from the median absolute residual). A smoke echo just in front of the body links
    to its beams but sits off the profile; clear-air noise keeps almost every beam."""
    return _inliers_res(a, r, floor_m)[0]


def _inliers_res(
    a: FloatArray, r: FloatArray, floor_m: float = 0.015
) -> tuple[npt.NDArray[np.bool_], FloatArray | None]:
    """:func:`inliers` and, when every beam is kept, the residuals of all beams about the parabola (None
    otherwise): then the profile's RMS over the inliers is theirs (:func:`_profile_rms`), not fitted again."""
    if r.size < 6:
        return np.ones(r.size, dtype=bool), None
    res = parabola_residuals(a - a.mean(), r)  # about the least-squares parabola (fusion.fit, closed form)
    dev = np.abs(res - median(res))  # fusion.stats.median: np.median's value without its overhead
    sigma = 1.4826 * median(dev)
    keep = dev <= max(3.0 * sigma, floor_m)
    n_keep = np.count_nonzero(keep)
    if n_keep == r.size:
        return keep, res
    return (keep, None) if n_keep >= 5 else (np.ones(r.size, dtype=bool), res)


def _one_clean_run(
    scan: LaserScan, win: IntArray, pos: IntArray, r: FloatArray, cfg: SurfaceConfig
) -> Surface | None:
    """Clear air's shortcut: when one run of neighbouring beams (no gap over ``link_gap_deg``, no step over
    the link tolerance) holds most of the window's beams, it is the surface (as the graph would find)."""
    if pos.size < cfg.min_beams:
        return None
    gap = link_gap_beams(scan, win.size, cfg)
    tol = np.maximum(cfg.link_tol_m, link_tol_rel(scan, cfg) * np.minimum(r[1:], r[:-1]))
    # (differences by slicing: np.diff's values; nonzero()[0] of a 1-D mask: np.flatnonzero's)
    brk = (pos[1:] - pos[:-1] > gap) | (np.abs(r[1:] - r[:-1]) > tol)
    starts = np.concatenate([[0], brk.nonzero()[0] + 1])
    ends = np.concatenate([starts[1:], [pos.size]])
    k = int((ends - starts).argmax())
    s, e = int(starts[k]), int(ends[k])
    n_win = win.size
    if (
        e - s < max(cfg.min_beams, cfg.strong_support * n_win, 0.9 * pos.size)  # else the graph decides
        or (pos[e - 1] - pos[s] + 1) / n_win < cfg.min_span
    ):
        return None
    a = scan.angle_min + scan.angle_increment * win[pos[s:e]].astype(np.float64)
    rr = r[s:e]
    if scan.angle_increment < 0:
        a, rr = a[::-1], rr[::-1]
    keep, res = _inliers_res(a, rr)
    if np.count_nonzero(keep) < max(cfg.min_beams, 0.6 * keep.size):
        return None
    a_k, r_k = a[keep], rr[keep]  # the inliers, selected once (read only from here on)
    rms = _profile_rms(a_k, r_k, res)
    if rms > cfg.max_rms_m + cfg.max_rms_rel * median(rr):
        return None
    a0, a1, r0, r1 = float(a[0]), float(a[-1]), float(rr[0]), float(rr[-1])
    width = float(np.sqrt(max(r0 * r0 + r1 * r1 - 2 * r0 * r1 * np.cos(a1 - a0), 0.0)))
    idx = np.sort(np.asarray(win[pos[s:e]], dtype=np.intp))  # its beams and its main scan's: the same
    return _RunSurface(cfg.front_depth_m, idx, (e - s) / n_win, rms, width, a_k, r_k)


class _RunSurface(Surface):
    """The clear-air run's :class:`Surface` (:func:`_one_clean_run`), whose range and bearing, the nearest
    point of its echoes (:func:`lasertherm.fusion.persons.nearest_point`), are computed when first read: the
    pipeline grows the run and takes the grown run's nearest point instead, and reads this one only on the
    way there in a smoky frame or a surface out of view. The same call on the same arrays, only later."""

    def __init__(
        self,
        front_depth_m: float,
        index: IntArray,
        support: float,
        rms_m: float,
        width_m: float,
        angle_rad: FloatArray,
        points_range_m: FloatArray,
    ) -> None:
        for name, value in (
            ("index", index),
            ("support", support),
            ("rms_m", rms_m),
            ("width_m", width_m),
            ("angle_rad", angle_rad),
            ("points_range_m", points_range_m),
            ("main_index", index),
            ("scans_agreeing", 1),
            ("_front_depth_m", front_depth_m),
            ("_nearest", None),
        ):
            object.__setattr__(self, name, value)

    def _nearest_point(self) -> tuple[float, float]:
        near: tuple[float, float] | None = self.__dict__["_nearest"]
        if near is None:
            near = nearest_point(self.angle_rad, self.points_range_m, self.__dict__["_front_depth_m"])
            object.__setattr__(self, "_nearest", near)
        return near

    @property
    def range_m(self) -> float:
        return self._nearest_point()[0]

    @property
    def bearing_rad(self) -> float:
        return self._nearest_point()[1]


def solid_surface(
    scan: LaserScan,
    lo_rad: float,
    hi_rad: float,
    config: SurfaceConfig | None = None,
    local_min_width_m: float | None = None,
    context: Sequence[LaserScan] = (),
) -> Surface | None:
    """The best solid surface between bearings ``lo_rad`` and ``hi_rad`` (module docstring), or ``None``;
    arguments as :func:`solid_surfaces`."""
    found = solid_surfaces(scan, lo_rad, hi_rad, config, local_min_width_m, context, limit=1)
    return found[0] if found else None


def connected_components(n: int, ri: IntArray, ci: IntArray) -> tuple[int, IntArray]:
    """The connected components of the undirected graph of nodes ``0 … n-1`` and edges ``(ri[k], ci[k])``:
    their number and each node's component, numbered in the order of their smallest nodes — what
    ``scipy.sparse.csgraph.connected_components(coo_matrix(...), directed=False)`` gives (tests compare
    them), without SciPy's sparse matrices (≈ 0.3 s of a command's start-up to import, and the matrix costs
    more than the search on a window's few hundred echoes).

    Label propagation: every node starts as its own root; each round hooks each root to the smallest root
    it shares an edge with, then every node is moved to its root's root until all point at a root. It ends
    when no edge joins two roots; each component's root is then its smallest node (no node's label is ever
    above itself)."""
    lab = np.arange(n)
    if ri.size:
        while True:
            a, b = lab[ri], lab[ci]
            m = np.minimum(a, b)
            new = lab.copy()
            np.minimum.at(new, a, m)
            np.minimum.at(new, b, m)
            while True:
                nxt = new[new]
                if np.array_equal(nxt, new):
                    break
                new = nxt
            if np.array_equal(new, lab):
                break
            lab = new
    roots, comp = np.unique(lab, return_inverse=True)
    return int(roots.size), comp.astype(np.intp, copy=False)


def solid_surfaces(
    scan: LaserScan,
    lo_rad: float,
    hi_rad: float,
    config: SurfaceConfig | None = None,
    local_min_width_m: float | None = None,
    context: Sequence[LaserScan] = (),
    limit: int = 4,
) -> list[Surface]:
    """The solid surfaces between bearings ``lo_rad`` and ``hi_rad``, most echoes first (module docstring).

    ``context``: other scans of the same frame (same beam geometry, a few tens of milliseconds apart): their
    beams join the linking, so a body seen through smoke gathers the echoes of every scan while smoke
    echoes, independent from scan to scan, do not pile up. Support then counts over all scans' beams.

    ``local_min_width_m``: for a region that may hold more than one person, the surface need not span the
    window: its support is counted over its own span and its chord must be at least this wide (the
    reported ``support`` stays the share of the whole window, so that it needs confirmation over time)."""
    cfg = config or SurfaceConfig()
    m = cfg.edge_margin * (hi_rad - lo_rad)
    win = window_indices(scan, lo_rad + m, hi_rad - m)
    n_win = int(win.size)
    if n_win < 2 * cfg.min_beams:  # a coarse scanner or a far person: the fewest beams the body can give
        cfg = replace(cfg, min_beams=max(3, min(cfg.min_beams, int(0.6 * n_win))))
    scans = same_beams_scans(scan, context)
    distinct = distinct_beams(n_win, len(scans), cfg)
    if n_win < distinct:
        return []
    pos_l, r_l = [], []
    for sc in scans:
        valid = sc.valid[win]
        pos_l.append(np.flatnonzero(valid))  # position in the window (monotone in bearing)
        r_l.append(sc.ranges[win[valid]])
    if len(scans) == 1 and local_min_width_m is None:
        fast = _one_clean_run(scan, win, pos_l[0], r_l[0], cfg)
        if fast is not None:
            return [fast]
    sid_l = [np.full(p.size, k) for k, p in enumerate(pos_l)]
    pos, r, sid = np.concatenate(pos_l), np.concatenate(r_l), np.concatenate(sid_l)
    order = np.argsort(pos, kind="stable")
    pos, r, sid = pos[order], r[order], sid[order]
    n = pos.size
    if n < cfg.min_beams:
        return []
    gap = link_gap_beams(scan, n_win, cfg)
    dt_s = np.array([(sc.stamp_ns - scan.stamp_ns) * 1e-9 for sc in scans])[sid]
    # links to the next K echoes in bearing order, all at once (n, K)
    n_off = min((gap + 1) * len(scans), n - 1)
    if n_off < 1:
        return []
    i = np.arange(n)[:, None]
    j = np.minimum(i + np.arange(1, n_off + 1)[None, :], n - 1)
    tol = np.maximum(cfg.link_tol_m, link_tol_rel(scan, cfg) * np.minimum(r[i], r[j]))
    if len(scans) > 1:
        tol = tol + cfg.link_speed_mps * np.abs(dt_s[j] - dt_s[i])
    ok = (j > i) & (pos[j] - pos[i] <= gap) & (np.abs(r[j] - r[i]) <= tol)
    ri, ci = np.broadcast_to(i, ok.shape)[ok], j[ok]
    n_comp, comp = connected_components(n, ri, ci)
    sizes = np.bincount(comp, minlength=n_comp)
    n_all = n_win * len(scans)
    out: list[Surface] = []
    for c in np.argsort(-sizes, kind="stable"):
        k = int(sizes[c])
        if k < cfg.min_beams or (local_min_width_m is None and k < cfg.min_support * n_all):
            break
        sel = np.flatnonzero(comp == c)
        t_s = dt_s if len(scans) > 1 else None
        surf = _judge(scan, win, pos, r, sid, sel, n_win, len(scans), cfg, local_min_width_m, t_s, distinct)
        if surf is None and sel.size >= 2 * cfg.min_beams:
            # smoke echoes at similar ranges chain to the body: its thin shell of ranges, if that is solid
            shell = _shell(r, sel, cfg)
            surf = _judge(
                scan, win, pos, r, sid, shell, n_win, len(scans), cfg, local_min_width_m, t_s, distinct
            )
        if surf is not None:
            out.append(surf)
            if len(out) >= limit:
                break
    return out


def _shell(r: FloatArray, sel: IntArray, cfg: SurfaceConfig) -> IntArray:
    """The members of ``sel`` within ``max(2 link_tol_m, 3 % r)`` of the densest range (the most echoes
    inside one link tolerance): a body's front inside a chain of smoke echoes."""
    rs = np.sort(r[sel])
    w = max(cfg.link_tol_m, cfg.link_tol_rel * float(rs[rs.size // 2]))
    counts = np.searchsorted(rs, rs + w, side="right") - np.arange(rs.size)
    j = int(np.argmax(counts))
    mode = float(rs[j]) + 0.5 * w
    half = max(2 * cfg.link_tol_m, 0.03 * mode)
    return np.asarray(sel[np.abs(r[sel] - mode) <= half], dtype=np.intp)


def _judge(
    scan: LaserScan,
    win: IntArray,
    pos: IntArray,
    r: FloatArray,
    sid: IntArray,
    sel: IntArray,
    n_win: int,
    n_scans: int,
    cfg: SurfaceConfig,
    local_min_width_m: float | None,
    t_s: FloatArray | None = None,
    distinct: int | None = None,
) -> Surface | None:
    """The surface of the echoes ``sel`` (positions into ``pos``/``r``/``sid``) if it is solid, else None.
    ``t_s``: each echo's time (s) from the paired scan's, where the echoes are of several scans: the body
    moves between them (:func:`_moved_to_now`), its profile is judged at the paired scan's time.
    ``distinct``: the fewest distinct beams (:func:`distinct_beams`; default ``min_beams``)."""
    k = int(sel.size)
    n_all = n_win * n_scans
    upos = np.unique(pos[sel])
    if k < cfg.min_beams or upos.size < (cfg.min_beams if distinct is None else distinct):
        return None
    extent = int(upos[-1] - upos[0] + 1)
    if local_min_width_m is None:
        big = k >= cfg.min_support * n_all and extent / n_win >= cfg.min_span
    else:
        big = k >= cfg.min_support * extent * n_scans and (
            median(r[sel]) * abs(scan.angle_increment) * (extent - 1) >= local_min_width_m
        )
    if not big:
        return None
    a = scan.angle_min + scan.angle_increment * win[pos[sel]].astype(np.float64)
    rr = r[sel]
    o = np.argsort(a, kind="stable")
    a, rr = a[o], rr[o]
    # a weakly supported surface's profile at the paired scan's time (the echoes' own ranges are the
    # surface's: the frame history finds them in its scans), where two scans give it three echoes each (the
    # range rate is then the scans' offset, not a free parameter for a few smoke echoes to fit; without that
    # gate the Koschmieder member's dense wrong ranges went 0.3 -> 0.6 %); a strong one is judged as is,
    # except in a small window (SMALL_WINDOW) where two of its beams are each seen by two scans
    moving = t_s is not None and (
        (
            k < cfg.strong_support * n_all
            and np.count_nonzero(np.bincount(sid[sel], minlength=n_scans) >= 3) >= 2
        )
        or (n_win < SMALL_WINDOW and _beams_seen_twice(pos[sel], sid[sel]) >= 2)
    )
    r_now = _moved_to_now(a, rr, t_s[sel][o], cfg.link_speed_mps) if moving and t_s is not None else rr
    # smoke echoes just in front of the body link to it: judge the profile on its inliers, which must be
    # most of the set
    keep, res = _inliers_res(a, r_now)
    if np.count_nonzero(keep) < max(cfg.min_beams, 0.6 * keep.size):
        return None
    rms = _profile_rms(a[keep], r_now[keep], res)
    weak = k < cfg.strong_support * n_all or cfg.check_all
    if rms > cfg.max_rms_m + cfg.max_rms_rel * median(rr) or (
        weak
        and (
            _behind_share(pos, r, upos, rr[keep], cfg) > cfg.max_behind
            or not _stands_out(pos, r, upos, rr[keep], cfg)
        )
    ):
        return None  # wandering in range, beams pass it, or no more echoes than smoke gives there: not a body
    rng, bearing = nearest_point(a[keep], r_now[keep], cfg.front_depth_m)
    a0, a1, r0, r1 = float(a[0]), float(a[-1]), float(rr[0]), float(rr[-1])
    width = float(np.sqrt(max(r0 * r0 + r1 * r1 - 2 * r0 * r1 * np.cos(a1 - a0), 0.0)))
    main_idx = np.unique(win[pos[sel][sid[sel] == 0]]).astype(np.intp)
    agreeing = int(np.count_nonzero(np.bincount(sid[sel], minlength=n_scans) >= 2))
    return Surface(
        rng, bearing, win[upos].astype(np.intp), k / n_all, rms, width, a[keep], rr[keep], main_idx, agreeing
    )


#: Windows of fewer beams than this (a 1° scanner's view of a body 3–6.5 m away) fit the range rate over the
#: scans where two of their beams are each seen by two scans, also for a strongly supported surface
#: (:func:`_judge`): half of a 3-beam window's 12 draws over four frames is strong support, and the body
#: walks up to 0.3 m in their 0.3 s.
SMALL_WINDOW = 8


def _beams_seen_twice(pos: IntArray, sid: IntArray) -> int:
    """How many distinct beams (window positions ``pos``) have echoes from at least two scans (``sid``)."""
    pairs = np.unique(np.stack([pos, sid]), axis=1)
    return int(np.count_nonzero(np.bincount(pairs[0]) >= 2))


def distinct_beams(n_win: int, n_scans: int, cfg: SurfaceConfig) -> int:
    """The fewest distinct beams of a solid surface in a window of ``n_win`` beams with the echoes of
    ``n_scans`` scans: ``cfg.min_beams`` (already shrunk for a small window, :func:`solid_surfaces`), but 2
    where the window holds at most 3 beams and the echoes come from at least 3 scans. A body the scanner sees
    with 2–3 beams (a 1° scanner, a torso 5–6.5 m away) gives 3 distinct beams only when every beam of a
    frame's scans reaches it; two neighbouring beams that agree over three scans (frames) are a run
    consistent over scans and frames, not an isolated echo (at least ``min_beams`` echoes in all)."""
    if n_scans >= 3 and n_win <= 3:
        return min(cfg.min_beams, 2)
    return cfg.min_beams


def _moved_to_now(a: FloatArray, r: FloatArray, t: FloatArray, max_speed_mps: float) -> FloatArray:
    """Ranges ``r`` (at bearings ``a``, times ``t`` s from the paired scan's) moved to ``t = 0``: less
    ``v t``, ``v`` the range rate of the least-squares ``r = c0 + c1 a + c2 a² + v t`` clipped to
    ``±max_speed_mps`` (the link rule's body speed). A person walking at 1 m/s moves 5 cm between the
    scans of a 20 Hz scanner, as much as the profile RMS allows; unchanged with one scan time or too few
    echoes for the fit."""
    if r.size < 5 or t.max() == t.min():
        return r
    x = a - a.mean()
    design = np.stack([np.ones_like(x), x, x * x, t], axis=1)
    coef, *_ = np.linalg.lstsq(design, r, rcond=None)
    v = min(max(float(coef[3]), -max_speed_mps), max_speed_mps)
    return np.asarray(r - v * t, dtype=np.float64)


#: Beam spacing above which a scanner counts as coarse (smoke_fraction's slanted-wall test), radians.
_COARSE_RAD = float(np.radians(0.3))


def link_tol_rel(scan: LaserScan, config: SurfaceConfig) -> float:
    """The relative link tolerance for this scan: ``max(link_tol_rel, link_tol_slope · |angle_increment|)``.
    Two neighbouring beams on a body's side sloping away at up to 45° (``link_tol_slope`` 1) differ by up to
    ``r · Δθ``: more than ``link_tol_rel · r`` for a scanner coarser than 0.57° (1° at 4.4 m: 7.7 cm); for
    finer scanners the tolerance is ``link_tol_rel``'s unchanged."""
    return max(config.link_tol_rel, config.link_tol_slope * abs(scan.angle_increment))


def link_gap_beams(scan: LaserScan, n_win: int, config: SurfaceConfig) -> int:
    """Largest index step between two linked beams of a window of ``n_win`` beams: the larger of
    ``link_gap_deg`` and ``link_gap_frac`` of the window (at most ``link_gap_max_beams`` beams: over more,
    smoke echoes chain the body to the smoke), config docstring."""
    by_window = min(math.ceil(config.link_gap_frac * n_win), config.link_gap_max_beams)
    return max(angle_gap_beams(scan, config), by_window)


def angle_gap_beams(scan: LaserScan, config: SurfaceConfig) -> int:
    """Largest index step between two linked beams by angle: ``link_gap_deg`` in beam steps, at least
    ``link_gap_min_beams`` (one lost beam bridged where 1° is a single beam) unless ``link_gap_max_beams``
    is smaller (only neighbouring beams, :mod:`.legs`), at least 1."""
    by_angle = beam_steps(math.radians(config.link_gap_deg), scan.angle_increment)
    return max(1, by_angle, min(config.link_gap_min_beams, config.link_gap_max_beams))


def _stands_out(pos: IntArray, r: FloatArray, upos: IntArray, r_surf: FloatArray, cfg: SurfaceConfig) -> bool:
    """Does the surface hold clearly more echoes than smoke gives at its range? Smoke echoes (all scans, over
    the surface's bearing span) within ``±background_m`` of its range but outside its shell estimate the
    smoke's echo density there; the expected count in the shell is ``λ``. A body: at least
    ``λ + excess_sigmas √λ + excess_min`` echoes; a chance cluster of smoke echoes is not."""
    lo, hi = float(np.min(r_surf)) - 0.01, float(np.max(r_surf)) + 0.01
    mid = 0.5 * (lo + hi)
    span = (pos >= upos[0]) & (pos <= upos[-1])
    near = span & (np.abs(r - mid) <= cfg.background_m)
    shell = near & (r >= lo) & (r <= hi)
    width = hi - lo
    lam = float(np.count_nonzero(near & ~shell)) * width / max(2 * cfg.background_m - width, 1e-6)
    return bool(r_surf.size >= lam + cfg.excess_sigmas * np.sqrt(lam) + cfg.excess_min)


def _behind_share(
    pos: IntArray, r: FloatArray, upos: IntArray, r_surf: FloatArray, cfg: SurfaceConfig
) -> float:
    """Share of the echoes (all scans) between the surface's inner first and last beam (its central 80 %)
    that lie more than ``max(behind_m, 10 % r)`` behind the surface: 0 for a body, which is opaque; a
    pile-up of smoke echoes lets beams pass."""
    lo_p, hi_p = float(upos[0]), float(upos[-1])
    m = 0.1 * (hi_p - lo_p)
    inside = (pos >= lo_p + m) & (pos <= hi_p - m)
    if not np.any(inside):
        return 0.0
    far = float(np.max(r_surf))
    behind = r[inside] > far + max(cfg.behind_m, 0.1 * far)
    return float(np.count_nonzero(behind)) / float(np.count_nonzero(inside))


def runs_on_surfaces(scan: LaserScan, index: IntArray, config: SurfaceConfig | None = None) -> list[IntArray]:
    """Split scan indices (increasing) into runs of neighbouring beams with nearly equal ranges (gaps up to
    ``link_gap_deg``, steps up to the link tolerance); runs shorter than ``min_beams`` are dropped."""
    cfg = config or SurfaceConfig()
    if index.size == 0:
        return []
    r = scan.ranges[index]
    gap = angle_gap_beams(scan, cfg)
    tol = np.maximum(cfg.link_tol_m, link_tol_rel(scan, cfg) * np.minimum(r[1:], r[:-1]))
    brk = (np.diff(index) > gap) | (np.abs(np.diff(r)) > tol)
    runs = np.split(index, np.flatnonzero(brk) + 1)
    return [run for run in runs if run.size >= cfg.min_beams]


def smoke_fraction(scan: LaserScan, index: IntArray, config: SurfaceConfig | None = None) -> float:
    """Share of the beams ``index`` (e.g. those in the camera's field of view) that look like smoke: no
    return, or an isolated echo (no beam within two positions on either side at a range within the link
    tolerance). Clear air in a closed room gives about 0; open space beyond the scanner's reach counts too."""
    cfg = config or SurfaceConfig()
    if index.size == 0:
        return 0.0
    n = scan.n_beams
    r = np.where(scan.valid, scan.ranges, np.nan)
    ri = r[index]
    linked = np.zeros(index.size, dtype=bool)
    # (ri: finite valid ranges or NaN, no infinity: np.nan_to_num's values)
    tol = np.maximum(cfg.link_tol_m, link_tol_rel(scan, cfg) * np.where(np.isnan(ri), 0.0, ri))
    with np.errstate(invalid="ignore"):
        for k in (-2, -1, 1, 2):
            linked |= np.abs(r[(index + k) % n] - ri) <= tol
        if abs(scan.angle_increment) > _COARSE_RAD:
            # a coarse scanner sees a slanted wall as steps larger than the tolerance: a beam on a straight
            # line through both neighbours (second difference within the tolerance) is a surface too
            linked |= np.abs(r[(index - 1) % n] - 2.0 * ri + r[(index + 1) % n]) <= tol
    return float(np.count_nonzero(~linked)) / float(index.size)


def extend_run(
    scan: LaserScan, index: IntArray, max_extra: int, config: SurfaceConfig | None = None
) -> IntArray:
    """``index`` (increasing scan indices of a surface) grown outward over neighbouring valid beams that link
    to its end beams (gap and range step as in :func:`solid_surface`), at most ``max_extra`` positions each
    side: the whole body in clear air, where the bearing window was shrunk at its edges."""
    cfg = config or SurfaceConfig()
    if index.size == 0:
        return index
    gap = angle_gap_beams(scan, cfg)
    n = scan.n_beams
    index = np.asarray(index, dtype=np.intp)
    grown: list[IntArray] = []  # [beams added below index[0] (descending), beams added above index[-1]]
    for step in (-1, 1):
        end = int(index[0] if step < 0 else index[-1])
        # the beams from the end outward, up to max_extra positions, inside the scan
        stop_at = max(end - max_extra, 0) - 1 if step < 0 else min(end + max_extra, n - 1) + 1
        cand = np.arange(end, stop_at, step)
        cand = cand[scan.valid[cand]]
        if cand.size < 2 or cand[0] != end:
            grown.append(cand[:0])
            continue
        r = scan.ranges[cand]
        tol = np.maximum(cfg.link_tol_m, link_tol_rel(scan, cfg) * np.minimum(r[1:], r[:-1]))
        # (differences by slicing: np.diff's values; nonzero()[0] of a 1-D mask: np.flatnonzero's)
        brk = ((np.abs(cand[1:] - cand[:-1]) > gap) | (np.abs(r[1:] - r[:-1]) > tol)).nonzero()[0]
        stop = int(brk[0]) if brk.size else cand.size - 1  # the first link that breaks
        grown.append(cand[1 : stop + 1])
    if index.size > 1 and (index[1:] <= index[:-1]).any():
        return np.asarray(np.unique(np.concatenate([grown[0], index, grown[1]])), dtype=np.intp)
    # increasing index: the beams below, the index, the beams above are already sorted and distinct
    return np.concatenate([grown[0][::-1], index, grown[1]])
