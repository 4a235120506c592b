"""A person's echoes gathered over several frames: ranges for slow and coarse scanners in smoke.

A 1° scanner at 10 Hz paired with 10 Hz frames has one scan in a frame's ±50 ms context and 2–7 beams on a
person; through smoke only some of them reach the body, too few for a solid surface in one scan. The body is
still there in the next frames, at a range that changes no faster than a person walks, while smoke echoes are
drawn anew for every beam and scan. So the pipeline gathers, for a tracked person without a range, the scans
of its last frames (the tracker's ``FrameHistory``, at most ``history_s`` old and ``history_scans`` of them)
and moves each to the present (:func:`moved_to`):

- **bearing**: turned by the change of the person's image bearing since then (the camera sees the person in
  every frame: :meth:`.tracking.Track.bearing_at`), rounded to whole beams;
- **range**: shifted by the track's range rate times the age (:meth:`.tracking.Track.range_rate`, from the
  ranges it had in the last second; 0 without), and stamped so that the surface rule's link tolerance still
  grows with ``link_speed_mps`` times half the age (times the whole age without a rate) for what the
  compensation misses.

The moved scans join the frame's own as context of the surface rule (:func:`.surface.solid_surfaces`), with
every check it makes in smoke (opacity, echoes above the smoke's, the image width, echoes on the person's
pixels). The pipeline takes the range only if at least two scans give the surface two echoes each, the frame's
own scan gives it one, and it does not jump from the track's last range: a smoke clump persisting in front of
the body (pile-up sheets live 0.2–1.5 s) is as consistent over frames as the body, but beams pass it.

Where the scanner puts few beams on the person (:func:`history_span`: a 1° scanner, a body beyond 2.5 m) the
reach is ``history_coarse_s`` (0.5 s) instead of ``history_s``, the previous frame's scan counts as one of
now for the echo the surface must have (for a body moving slowly enough, :func:`_if_steady`), and the scans
are moved only by a rate not made of the frame history's own overlapping ranges (:func:`moving_rate`):
through medium smoke such a body gives about one echo a scan, and time is what a coarse scanner has in
place of neighbouring beams.

Where the scan plane may cross the body's legs (:func:`.legs.legs_plane_of`) the legs are looked for in the
gathered scans too (:func:`.legs.legs_of`: a far body's legs are 2–4 beams each, in dense smoke too few
echoes in one frame's scans even judged together); a pair found is taken with the same checks, its passing
beams counted inside each leg's own bearing span (beams through the gap between the legs and beside them
reach the wall).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from lasertherm.fusion.coarse_reach import history_span, moving_rate, near_range, steady
from lasertherm.fusion.config import FusionConfig, SurfaceConfig
from lasertherm.fusion.history_front import (
    MAX_PASSED,
    MAX_RESIDUAL,
    _passed,
    _passed_legs,
    beams_now,
    deleted_residual,
    echoes_needed,
    front_now,
    without_echoes_in_front,
)
from lasertherm.fusion.legs import legs_of, legs_plane_of
from lasertherm.fusion.scan_angles import is_full_turn
from lasertherm.fusion.surface import Surface
from lasertherm.fusion.tracking import FrameHistory, Track
from lasertherm.sensors import LaserScan

if TYPE_CHECKING:
    from lasertherm.fusion.persons import PersonDetection
    from lasertherm.fusion.pipeline import FusionPipeline
    from lasertherm.fusion.projection import ProjectedBeams
    from lasertherm.fusion.thermal_persons import ThermalBlob, ThermalPersons

__all__ = [
    "FrameHistory",
    "beams_now",
    "deleted_residual",
    "echoes_needed",
    "front_now",
    "history_span",
    "moved_to",
    "moving_rate",
    "not_behind_now",
    "past_scans",
    "range_given",
    "range_over_frames",
    "ranges_over_frames",
    "remember_frame",
    "without_echoes_in_front",
]


def moved_to(scan: LaserScan, shift_beams: int, dr_m: float, stamp_ns: int) -> LaserScan:
    """``scan`` with beam ``i``'s range moved to beam ``i + shift_beams`` (wrapped for a full circle, else
    no return where nothing moves in), ``dr_m`` added to every valid range, stamped ``stamp_ns``. An invalid
    beam stays one: it is no return (+inf) here (a range at ``range_max``, which drivers write for no return,
    would otherwise become an echo when moved nearer)."""
    r = np.where(scan.valid, scan.ranges, np.inf)
    n = r.size
    full = is_full_turn(scan)
    if shift_beams:
        r = np.roll(r, shift_beams)
        if not full:
            if shift_beams > 0:
                r[: min(shift_beams, n)] = np.inf
            else:
                r[max(n + shift_beams, 0) :] = np.inf
    if dr_m:
        r = np.where(np.isfinite(r), r + dr_m, r)
    return LaserScan(
        stamp_ns,
        scan.angle_min,
        scan.angle_increment,
        r,
        range_min=scan.range_min,
        range_max=scan.range_max,
        frame_id=scan.frame_id,
    )


def past_scans(
    history: FrameHistory,
    track: Track,
    stamp_ns: int,
    bearing_rad: float,
    exclude: Sequence[LaserScan],
    config: FusionConfig,
    *,
    history_s: float | None = None,
    max_scans: int | None = None,
) -> list[LaserScan]:
    """The scans of the track's last frames (newest first, at most ``config.history_scans`` within
    ``history_s``, default ``config.history_s``; ``max_scans`` instead of ``history_scans``) moved to
    ``stamp_ns`` and to the person's present image bearing ``bearing_rad`` (module docstring); scans of frames
    the track has no bearing for are left out."""
    rate = moving_rate(track, stamp_ns, config, history_s)
    out: list[LaserScan] = []
    for s, b_then in _past(
        history, track, stamp_ns, exclude, config, history_s=history_s, max_scans=max_scans
    ):
        age_ns = stamp_ns - s.stamp_ns
        shift = round((bearing_rad - b_then) / s.angle_increment)
        dr = 0.0 if rate is None else rate * age_ns * 1e-9
        left_ns = age_ns if rate is None else age_ns // 2  # what the link tolerance still allows for
        out.append(moved_to(s, shift, dr, stamp_ns - left_ns))
    return out


def _past(
    history: FrameHistory,
    track: Track,
    stamp_ns: int,
    exclude: Sequence[LaserScan],
    config: FusionConfig,
    *,
    history_s: float | None = None,
    max_scans: int | None = None,
) -> list[tuple[LaserScan, float]]:
    """The scans :func:`past_scans` moves (as recorded, newest first), each with the track's image bearing
    (rad) of its frame."""
    out: list[tuple[LaserScan, float]] = []
    span_s = config.history_s if history_s is None else history_s
    for s in history.before(stamp_ns, span_s, exclude):
        b_then = track.bearing_at(s.stamp_ns)
        if b_then is None:
            continue
        out.append((s, b_then))
        if len(out) >= (config.history_scans if max_scans is None else max_scans):
            break
    return out


def reach_s(
    history: FrameHistory,
    track: Track,
    stamp_ns: int,
    exclude: Sequence[LaserScan],
    config: FusionConfig,
    *,
    history_s: float | None = None,
    max_scans: int | None = None,
) -> float:
    """How far back (s) the scans :func:`past_scans` gathers reach: the age of the oldest (0 without)."""
    past = _past(history, track, stamp_ns, exclude, config, history_s=history_s, max_scans=max_scans)
    return (stamp_ns - min(s.stamp_ns for s, _ in past)) * 1e-9 if past else 0.0


def range_given(
    surf: Surface | None,
    scans: Sequence[LaserScan],
    extent_rad: tuple[float, float],
    track: Track,
    stamp_ns: int,
    config: FusionConfig,
    *,
    n_now: int = 1,
    legs: bool = False,
) -> float | None:
    """The range (m) the surface found over the frames' ``scans`` (this frame's ``n_now`` first: the paired
    scan, then its context) in the person's image extent ``extent_rad`` gives, or None. One of this frame's
    scans gives it an echo (the body is there now; the paired scan alone is a third of a 20 Hz scanner's
    frame: through a pile-up its few body echoes are often in the other two); it has ``agreeing_echoes``
    echoes, to which two scans give two each or three scans one each (independent smoke draws do not agree
    on one surface so often); no more than ``MAX_PASSED`` times as many echoes pass it (a clump of smoke
    persisting in front of the body; :func:`_passed`, strict where the paired scan gives it none); its
    echoes follow one steadily moving front (:func:`front_now`, whose nearest point now is the range); and
    that does not jump from the track's last range (``confirm_m + track_max_speed · Δt``). ``legs``: the
    surface is a pair of legs (:mod:`.legs`), whose passing beams are counted inside each leg's bearing span
    only (:func:`_passed_legs`). :func:`range_over_frames` counts the previous frame's scan among the
    ``n_now`` where the scanner puts few beams on the body (:func:`history_span`): a surface seen in that
    scan and in older ones, whose beams now all end in smoke in front of it (none passing it), is the body
    now as much as one the paired scan gives a single echo."""
    if surf is None:
        return None
    sc = config.surface
    n = surf.points_range_m.size
    if (
        (surf.main_index.size < 1 and beams_now(surf, scans[: max(n_now, 1)]).size < 1)
        or n < echoes_needed(scans[0], extent_rad, sc)
        or (
            _passed_legs(surf, scans, sc, strict=surf.main_index.size < 1)
            if legs
            else _passed(surf, scans, extent_rad, sc, strict=surf.main_index.size < 1)
        )
        > MAX_PASSED * n
    ):
        return None
    if surf.scans_agreeing < 2:
        same = [s for s in scans if s.n_beams == scans[0].n_beams]
        if sum(bool(np.isin(s.ranges[surf.index], surf.points_range_m).any()) for s in same) < 3:
            return None
    r_now = front_now(surf, scans, sc, echoes_needed(scans[0], extent_rad, sc))
    dt = (stamp_ns - track.range_ns) * 1e-9
    if r_now is None or (
        np.isfinite(track.range_m)
        and 0 < dt <= config.track_max_age_s
        and abs(r_now - track.range_m) > sc.confirm_m + config.track_max_speed_mps * dt
    ):
        return None
    return r_now


def range_over_frames(
    pipe: FusionPipeline,
    scan: LaserScan,
    beams: ProjectedBeams,
    found: ThermalPersons,
    blob: ThermalBlob,
    p: PersonDetection,
) -> None:
    """Give ``p`` (a tracked person of ``pipe``'s frame of ``scan`` without a range, the only one of its image
    region ``blob``) the range :func:`range_given` gives from its echoes in the scans of its last frames moved
    to now; its bearing is the image's, clipped to the bearings of this frame's scan's echoes on the surface
    (the echoes of several frames, moved by the image's bearing, do not fix the nearest point's; the image's
    bearing is the middle of the whole body, not of the part the scan plane cuts)."""
    tr, own = pipe.tracker.track_of(p), pipe._context
    if tr is None or not tr.history or p.bearing_extent_rad is None:
        return
    span_s = history_span(scan, p.bearing_extent_rad, tr.range_m, pipe.config, len(own) + 1)
    got = _over_frames(pipe, scan, beams, found, blob, p, span_s=span_s)
    if got is None:
        return
    surf, verdict, r_now, gathered = got
    if (
        span_s > pipe.config.history_s
        and r_now is not None
        and surf is not None
        and near_range(surf.range_m, scan)
    ):
        # the longer reach is for a body the scanner puts few beams on: a surface where it puts more (a crate
        # 2 m in front of a person 3.1-3.5 m away stepping out beside it, its echoes turned into the
        # person's extent by the image bearing's change) is judged by the frames' usual reach
        span_s = pipe.config.history_s
        got = _over_frames(pipe, scan, beams, found, blob, p, span_s=span_s)
        if got is None:
            return
        surf, verdict, r_now, gathered = got
    max_scans = None
    if not (verdict == "person" and r_now is not None and surf is not None) and _further_back(pipe, span_s):
        # behind a thick pile-up: the scans of the last history_long_s (not behind this frame's echoes)
        span_s, max_scans = pipe.config.history_long_s, pipe.config.history_long_scans
        got = _over_frames(pipe, scan, beams, found, blob, p, span_s=span_s, max_scans=max_scans)
        if got is None:
            return
        surf, verdict, r_now, gathered = got
        r_now = _not_behind(surf, r_now, gathered[: len(own) + 1], pipe.config)
    if verdict == "person" and r_now is not None and surf is not None:
        image_bearing = p.bearing_rad
        pipe._set_range(scan, p, surf)
        p.range_m = r_now
        now = surf.main_index if surf.main_index.size else beams_now(surf, gathered[: len(own) + 1])
        if now.size == 0:  # an echo of the previous frame's scan only (a coarse scanner)
            now = beams_now(surf, gathered[: len(own) + 2])
        a = scan.angle_min + scan.angle_increment * now.astype(np.float64)
        p.bearing_rad = float(np.clip(image_bearing, np.min(a), np.max(a)))
        tr.centroid_laser = np.asarray(p.centroid_laser, dtype=np.float64)
        tr.has_range, tr.ranged_ns = True, scan.stamp_ns
        tr.history_range_ns = scan.stamp_ns
        frames = pipe.tracker.frames
        own_all = [scan, *own]
        cfg = pipe.config
        tr.history_span_s = reach_s(
            frames, tr, scan.stamp_ns, own_all, cfg, history_s=span_s, max_scans=max_scans
        )


#: Fewest scans of a frame's own (the paired one and its context) for the search further back
#: (``history_long_s``, :func:`range_over_frames`): a scanner at least twice as fast as the frames.
LONG_MIN_SCANS = 3


def _further_back(pipe: FusionPipeline, span_s: float) -> bool:
    """Is the frame's person, which the last ``span_s`` of scans gave no range, searched over the last
    ``history_long_s``? Where that reaches further, the frame has at least ``LONG_MIN_SCANS`` scans of its
    own and ``span_s`` was the usual ``history_s`` (a slow coarse scanner's longer reach is
    :mod:`.coarse_reach`'s)."""
    cfg = pipe.config
    return (
        cfg.history_long_s > span_s and span_s <= cfg.history_s and len(pipe._context) + 1 >= LONG_MIN_SCANS
    )


def _not_behind(
    surf: Surface | None, r_now: float | None, scans_now: Sequence[LaserScan], config: FusionConfig
) -> float | None:
    """``r_now``, or None where it is behind this frame's echoes on the surface (:func:`not_behind_now`)."""
    if r_now is None or surf is None or not not_behind_now(surf, r_now, scans_now, config.surface):
        return None
    return r_now


def _over_frames(
    pipe: FusionPipeline,
    scan: LaserScan,
    beams: ProjectedBeams,
    found: ThermalPersons,
    blob: ThermalBlob,
    p: PersonDetection,
    *,
    span_s: float,
    max_scans: int | None = None,
) -> tuple[Surface | None, str, float | None, list[LaserScan]] | None:
    """:func:`range_over_frames`'s surface over the scans of the last ``span_s``: (surface, verdict, the range
    :func:`range_given` gives or None, the scans gathered), or None without past scans. ``max_scans``: at
    most so many past scans (default ``history_scans``), the search further back behind a thick pile-up
    (:func:`_further_back`), which is no coarse scanner's reach."""
    tr, own = pipe.tracker.track_of(p), pipe._context
    assert tr is not None and p.bearing_extent_rad is not None  # (range_over_frames checked)
    mid = 0.5 * sum(p.bearing_extent_rad)
    gathered = [
        scan,
        *own,
        *past_scans(
            pipe.tracker.frames,
            tr,
            scan.stamp_ns,
            mid,
            [scan, *own],
            pipe.config,
            history_s=span_s,
            max_scans=max_scans,
        ),
    ]
    if len(gathered) == len(own) + 1:
        return None
    pipe._context = gathered[1:]
    legs = False
    try:
        surf, verdict = pipe._surface_in(scan, beams, found, blob, *blob.extent_rad)
        if legs_plane_of(pipe, found, blob) is not False:
            # at leg height: the two legs over the frames' scans (a far body's legs are 2-4 beams each)
            pair = legs_of(pipe, scan, found, blob, surf if verdict == "person" else None, len(own))
            if pair is not None:
                surf, verdict, legs = pair, "person", True
    finally:
        pipe._context = own
    coarse = span_s > pipe.config.history_s and max_scans is None
    r_now = range_given(
        surf,
        gathered,
        blob.extent_rad,
        tr,
        scan.stamp_ns,
        pipe.config,
        n_now=len(own) + 1 + coarse,  # (coarse: and the previous frame's)
        legs=legs,
    )
    if r_now is not None and surf is not None and coarse:
        r_now = _if_steady(surf, gathered[: len(own) + 1], tr, scan.stamp_ns, pipe.config, r_now)
    return surf, verdict, r_now, gathered


def _if_steady(
    surf: Surface,
    scans_now: Sequence[LaserScan],
    track: Track,
    stamp_ns: int,
    config: FusionConfig,
    r_now: float,
) -> float | None:
    """``r_now`` (m), or None where the surface has no echo in this frame's scans ``scans_now`` (only in the
    previous frame's, :func:`range_given` with it among ``n_now``) and the body is not slow enough for that
    (:func:`.coarse_reach.steady`)."""
    if surf.main_index.size or beams_now(surf, scans_now).size:
        return r_now
    return r_now if steady(track, stamp_ns, config) else None


def not_behind_now(surf: Surface, r_now: float, scans_now: Sequence[LaserScan], sc: SurfaceConfig) -> bool:
    """Is ``r_now`` (m), the nearest point now of a surface found over the last frames' scans, at most
    ``MAX_RESIDUAL`` profile RMS (``max_rms_m + max_rms_rel r``) behind the farthest of its echoes in this
    frame's scans ``scans_now`` (same beam geometry as the first)? A body's nearest point is not behind its
    whole front; over 0.5 s of scans the front's fitted range rate extrapolates to now, and a few smoke
    echoes in the older scans can tilt it (a body 3.2 m away whose echoes now lay at 3.06-3.18 m was put at
    3.51 m). The farthest, not the nearest: a smoke echo just in front of the body may be among them."""
    r = [s.ranges[surf.index] for s in scans_now if s.n_beams == scans_now[0].n_beams]
    mine = np.concatenate(r) if r else np.zeros(0)
    mine = mine[np.isin(mine, surf.points_range_m)]
    if mine.size == 0:
        return False
    farthest = float(np.max(mine))
    return r_now <= farthest + MAX_RESIDUAL * (sc.max_rms_m + sc.max_rms_rel * farthest)


def ranges_over_frames(
    pipe: FusionPipeline,
    scan: LaserScan,
    beams: ProjectedBeams,
    found: ThermalPersons,
    persons: Sequence[PersonDetection],
    of_blobs: Sequence[tuple[ThermalBlob, Sequence[tuple[PersonDetection, object]]]],
) -> None:
    """:func:`range_over_frames` for each of the frame's ``persons`` still without a range that is the only
    person of its image region (``of_blobs``: each region with its persons), unless ``history_s`` is 0."""
    if pipe.config.history_s <= 0:
        return
    blob_of = {id(of[0][0]): blob for blob, of in of_blobs if len(of) == 1}
    for p in persons:
        if p.range_m is None and id(p) in blob_of:
            range_over_frames(pipe, scan, beams, found, blob_of[id(p)], p)


def remember_frame(pipe: FusionPipeline, scan: LaserScan, persons: Sequence[PersonDetection]) -> None:
    """After a frame: each tracked person's image bearing (the middle of its extent) and range in its
    track's history (a held range, :mod:`.held_range`, as none), the frame's scans (``scan`` and its
    context) in ``pipe``'s frame history."""
    for p in persons:
        tr = pipe.tracker.track_of(p)
        if tr is not None and p.bearing_extent_rad is not None:
            # a held range (:mod:`.held_range`) is no measurement: the range rate is made of measured ones
            measured = p.range_m if p.range_age_s == 0 else None
            tr.remember(scan.stamp_ns, 0.5 * sum(p.bearing_extent_rad), measured)
    pipe.tracker.frames.add([scan, *pipe._context])
