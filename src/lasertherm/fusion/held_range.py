"""A tracked person's range held over a short gap in its body echoes (dense smoke).

In dense smoke the laser reaches a body only now and then: the visibility drifts, a pile-up passes in front,
a person walking away crosses the range beyond which the body's echo falls below the scanner's sensitivity
(with Koschmieder extinction at V ≈ 1.5 m about 2.2–2.7 m). The thermal camera still sees the person in every
frame. For a frame whose scans give such a person no range (no surface in the frame's scans, nor over the
last frames' scans with one of this frame's echoes on it: :mod:`.frame_history`), its track's last laser
range is **held**: moved to now by the track's range rate.

What a held range rests on: the body echoes of the frame that gave the track's last range (``range_ns``;
that range came from a solid surface of the person by the rules of a frame's own scans or of its last
frames' scans with an echo of the body in it — never a held one: the track's last range and its history
keep only ranges measured in their own frame) and the track's range rate, the least-squares slope of its
ranges of the last second (:meth:`.tracking.Track.range_rate`; where the last range is the frame history's,
only from ranges spanning more than its scans reached, at least ``history_s``, else none and the range
held unmoved for at most ``hold_s / 2``: :func:`held_rate`). Its age, ``PersonDetection.range_age_s``, is
the time since that frame. ``range_source`` stays ``"laser"``.

It is taken only

- in a smoky frame (the smoke indicator on; in clear air a body the laser does not see now is not there,
  or below the scan plane);
- for the only person of its image region, whose track's last range is at most ``hold_s`` old (0.3 s, as
  ``history_s``: echoes that old, moved to now the same way, already give ranges with one echo of now);
- not for a track whose association in this frame was ambiguous (:attr:`.tracking.PersonTracker.ambiguous`:
  another track, unseen in this frame, was within the region's gate — two persons crossing, the far one
  hidden behind the near one: the near one's range was held on the far one where they came apart);
- not for a region cut by the image's left or right edge: part of the body, perhaps its nearest point, is
  out of view (a person walking out of a narrow lens's view kept a range for a body no longer in view);
- if the track had ranges in at least ``MIN_RANGES`` frames of the last ``RECENT_S`` (two ranges give a rate
  of whatever their noise makes);
- if the motion the rate predicts over the age is at most what the frame history's link tolerance allows
  for a moved scan, ``link_speed_mps · hold_s / 2`` (0.15 m): a walker may stop or turn at any moment, and
  then the held range is off by that motion (a body at 1.2 m/s is held for one 10 Hz frame, a standing
  one for ``hold_s``);
- in a frame of at least ``TURN_MIN_SCANS`` scans of its own (a scanner at least twice as fast as the
  frames), if it stays within ``link_speed_mps · hold_s`` (0.3 m) of the body even where the body turned
  back at ``link_speed_mps`` right after its last range: ``(|rate| + link_speed_mps) · age`` at most that
  (a standing body is held for ``hold_s``, one at 0.5 m/s for 0.2 s). A walker at the end of its path
  still has the old direction's rate: held for 0.3 s at 0.43 m/s its range went 0.33 m behind a body
  walking back at 0.8 m/s (the family's pile-ups member, medium smoke). With one scan per frame (a 10 Hz
  scanner) the held ranges of walkers after 0.2 s were right: the bound there cost the family's 1° 10 Hz
  member 2 / 6 / 6 right frames (light / medium / dense) and took no wrong one;
- if none of this frame's echoes inside the person's extent (``edge_margin`` left out at each edge) lies
  more than ``max(behind_m, 10 % r)`` behind the held range: a body is opaque, and a beam that passes where
  it should be says it is not there. **Where the scan plane crosses the legs** (:func:`.legs.legs_plane_of`)
  the body there is two legs, narrower than the image extent (the torso's and arms'), with a gap between
  them: beams through the gap and beside the legs pass by design. There the held range is refused only
  where the passing beams leave no room for the nearer leg (:func:`room_for_a_leg`): in one of this frame's
  scans no run of beams inside the whole extent (at leg height it ends at the legs' outer edges, as
  :func:`.legs.leg_pair` takes it) that does not pass is ``legs.MIN_NEAR_LEG_M`` wide at the held range
  (at least one beam); not for a region the image's edge cuts (a maybe: the image cannot tell the legs
  from a torso there). The family's leg-height member (0.5°, light smoke) gave the whole-extent test a
  passing beam in the legs' gap of nearly every frame: no range was ever held there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.legs import MIN_NEAR_LEG_M, PlaneByRange, legs_plane_of
from lasertherm.fusion.surface import window_indices
from lasertherm.fusion.tracking import Track
from lasertherm.sensors import LaserScan

if TYPE_CHECKING:
    from lasertherm.fusion.persons import PersonDetection
    from lasertherm.fusion.pipeline import FusionPipeline
    from lasertherm.fusion.thermal_persons import ThermalBlob, ThermalPersons

__all__ = [
    "HISTORY_SPAN_MARGIN_S",
    "MIN_RANGES",
    "RECENT_S",
    "TURN_MIN_SCANS",
    "held_range",
    "held_rate",
    "hold_ranges",
    "room_for_a_leg",
]

#: Fewest frames with a measured range in the track's last ``RECENT_S`` seconds for its range to be held.
MIN_RANGES = 3
#: Seconds counted for ``MIN_RANGES`` (what the frame history keeps of a track's scans).
RECENT_S = 0.5
#: How much longer (s) than ``history_s`` the ranges behind a rate must span where the last range is the
#: frame history's (:func:`held_rate`): more than the scans it gathers reach back.
HISTORY_SPAN_MARGIN_S = 0.05


#: Fewest scans of a frame's own (same beam geometry) for the bound on a walker's held range that turns back
#: (:func:`held_range`), as ``frame_history.LONG_MIN_SCANS``.
TURN_MIN_SCANS = 3


def held_rate(track: Track, stamp_ns: int, age_s: float, config: FusionConfig) -> float | None:
    """The range rate (m/s) that moves the track's last range over ``age_s``, or None. The least-squares slope
    of its ranges of the last second (:meth:`.tracking.Track.range_rate`); but a last range that the frame
    history gave (``history_range_ns``) rests on the scans of the last ``history_s``, as do the ranges before
    it within that time: their differences are in part the same echoes fitted again, their slope is no
    measured motion (a smoke echo in front of the body that one of them took in made a drift of 5-6 cm per
    frame, extrapolated by the held range to 19 cm in front of a standing body). Then the ranges must span
    more than ``history_s`` (the first and the last rest on different scans); without that the last range is
    held unmoved (rate 0), at most ``hold_s / 2`` old: a walker at ``link_speed_mps`` moves in that time the
    ``link_speed_mps · hold_s / 2`` a held range may be off by. Where the frame history reached further back
    for that range (``Track.history_span_s``: a coarse scanner), the ranges must span more than that."""
    max_v = config.track_max_speed_mps
    if track.history_range_ns != track.range_ns:
        return track.range_rate(stamp_ns, max_v)
    reach_s = max(config.history_s, track.history_span_s)  # how far back that range's scans reached
    rate = track.range_rate(stamp_ns, max_v, min_span_s=reach_s + HISTORY_SPAN_MARGIN_S)
    if rate is None and age_s <= 0.5 * config.hold_s:
        return 0.0
    return rate


def held_range(
    track: Track,
    stamp_ns: int,
    scans_now: Sequence[LaserScan],
    extent_rad: tuple[float, float],
    config: FusionConfig,
    legs: bool | Callable[[float], bool] = False,
) -> tuple[float, float] | None:
    """The track's last range (m) moved to ``stamp_ns`` by its range rate, and its age (s), or None (module
    docstring). ``scans_now``: this frame's scans (the paired one first, then its context); ``extent_rad``:
    the person's image extent (low, high), radians. ``legs``: does the scan plane cross the body's legs
    (:func:`.legs.legs_plane_of`: True, False, or a test of the range)? Where it is True, or a
    :class:`.legs.PlaneByRange` that says yes at the held range, the opacity test is :func:`room_for_a_leg`'s;
    a maybe (a region the image's edge cuts) keeps the whole extent's test (on the family's 1° 10 Hz member,
    plane at 1 m, a body 1.8 m away cut by the image's bottom kept a range 0.4 m short for two frames)."""
    if config.hold_s <= 0 or not np.isfinite(track.range_m) or not scans_now:
        return None
    age_ns = stamp_ns - track.range_ns
    if not 0 < age_ns <= round(config.hold_s * 1e9):
        return None
    age = age_ns * 1e-9
    recent_ns = round(RECENT_S * 1e9)
    n_ranges = sum(1 for t, _, r in track.history if np.isfinite(r) and 0 <= stamp_ns - t <= recent_ns)
    sc = config.surface
    rate = held_rate(track, stamp_ns, age, config)
    if n_ranges < MIN_RANGES or rate is None or abs(rate) * age > 0.5 * sc.link_speed_mps * config.hold_s:
        return None
    several = sum(1 for s in scans_now if s.n_beams == scans_now[0].n_beams) >= TURN_MIN_SCANS
    if several and (abs(rate) + sc.link_speed_mps) * age > sc.link_speed_mps * config.hold_s + 1e-9:
        return None  # a walker that turned back at link_speed_mps right after its last range: too far off
    r = float(track.range_m + rate * age)
    return (r, age) if _not_passed(scans_now, extent_rad, r, config, legs) else None


def _not_passed(
    scans_now: Sequence[LaserScan],
    extent_rad: tuple[float, float],
    r: float,
    config: FusionConfig,
    legs: bool | Callable[[float], bool],
) -> bool:
    """The held range's opacity test (module docstring): no echo of ``scans_now`` inside the extent
    (``edge_margin`` left out) more than ``max(behind_m, 10 % r)`` behind ``r``; where the scan plane crosses
    the legs (``legs``, :func:`held_range`) room for a leg instead (:func:`room_for_a_leg`)."""
    sc = config.surface
    lo, hi = extent_rad
    first = scans_now[0]
    limit = r + max(sc.behind_m, 0.1 * r)
    if legs is True or (isinstance(legs, PlaneByRange) and legs(r)):
        # (not for a maybe, a region the image's edge cuts: the image cannot tell the legs from a torso)
        idx = window_indices(first, lo, hi)
        return room_for_a_leg(scans_now, idx, limit, r)
    m = sc.edge_margin * (hi - lo)
    idx = window_indices(first, lo + m, hi - m)
    with np.errstate(invalid="ignore"):
        return not any(
            s.n_beams == first.n_beams and np.any(s.valid[idx] & (s.ranges[idx] > limit)) for s in scans_now
        )


def room_for_a_leg(
    scans: Sequence[LaserScan], idx: npt.NDArray[np.intp], limit_m: float, range_m: float
) -> bool:
    """Is there room for a leg at ``range_m`` in each of ``scans`` (those with the first one's beams) over
    its beams ``idx`` (a window of neighbouring beams): a run of beams none of which passes it (a valid echo
    beyond ``limit_m``) at least ``legs.MIN_NEAR_LEG_M`` wide at that range, and at least one beam? Smoke
    echoes in front and no returns leave room (the leg may be behind them); beams through the gap between
    the legs and beside them pass (module docstring)."""
    if idx.size == 0:
        return False
    first = scans[0]
    need = max(1, int(MIN_NEAR_LEG_M / (max(range_m, 1e-3) * abs(first.angle_increment))))
    for s in scans:
        if s.n_beams != first.n_beams:
            continue
        with np.errstate(invalid="ignore"):
            passes = s.valid[idx] & (s.ranges[idx] > limit_m)
        if _longest_false_run(passes) < need:
            return False
    return True


def _longest_false_run(mask: npt.NDArray[np.bool_]) -> int:
    """Length of the longest run of False in ``mask`` (0 if none)."""
    cuts = np.flatnonzero(np.concatenate(([True], mask, [True])))
    return int(np.max(np.diff(cuts)) - 1) if cuts.size > 1 else 0


def hold_ranges(
    pipe: FusionPipeline,
    scan: LaserScan,
    found: ThermalPersons,
    of_blobs: Sequence[tuple[ThermalBlob, Sequence[tuple[PersonDetection, object]]]],
) -> None:
    """Give each person of ``pipe``'s smoky frame of ``scan`` still without a range, the only person of its
    image region (``of_blobs``: each region with its persons), its track's :func:`held_range`: the range
    with ``range_age_s`` set, at the image's bearing. Call after the tracks' last ranges are updated from
    this frame's measured ranges (a held range does not update them). ``found``: the frame's image persons
    (where the scan plane crosses a body's legs, :func:`.legs.legs_plane_of`)."""
    if pipe.config.hold_s <= 0 or not pipe._sc.check_all:
        return
    now = [scan, *pipe._context]
    width = pipe.camera.width
    for blob, of in of_blobs:
        if len(of) != 1 or blob.bbox[0] <= 0 or blob.bbox[2] >= width - 1:
            continue  # (a region cut by the image's left or right edge: its nearest point may be out of view)
        p = of[0][0]
        tr = pipe.tracker.track_of(p)
        if p.range_m is not None or tr is None or p.bearing_extent_rad is None:
            continue
        if tr.track_id in pipe.tracker.ambiguous:
            continue  # another track unseen in this frame is within the region's gate: which body is it?
        legs = legs_plane_of(pipe, found, blob)
        got = held_range(tr, scan.stamp_ns, now, p.bearing_extent_rad, pipe.config, legs)
        if got is None:
            continue
        r, age = got
        b = p.bearing_rad
        p.range_m, p.range_source, p.range_age_s = r, "laser", age
        p.centroid_laser = np.array([r * np.cos(b), r * np.sin(b)])
        p.in_blind_zone = bool(r < pipe.blind_zone_at(b))
