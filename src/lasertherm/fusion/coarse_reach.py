"""How far back a slow, coarse scanner's person gathers echoes over frames (issue 16), for
:mod:`.frame_history`.

A scanner like those rescue robots carry (1° between beams, 5–10 Hz) gives a 10 Hz frame one scan and a body
4–6 m away 2–4 beams; through medium smoke about one of them reaches the body in a scan. Side by side that is
too few for a surface; over time it is enough. Where a frame has only its paired scan and the scanner puts
few beams on the person (:func:`history_span`), :func:`.frame_history.range_over_frames` gathers the scans
of the last ``history_coarse_s`` (0.5 s) instead of ``history_s``, counts the previous frame's scan as one of
now for a body moving slowly enough (:func:`steady`), and moves the past scans by a rate not made of its own
overlapping ranges (:func:`moving_rate`).
"""

from __future__ import annotations

import numpy as np

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.held_range import HISTORY_SPAN_MARGIN_S
from lasertherm.fusion.surface import SMALL_WINDOW, window_indices
from lasertherm.fusion.tracking import Track
from lasertherm.sensors import LaserScan

__all__ = ["TORSO_M", "history_span", "moving_rate", "near_range", "steady"]


#: Width (m) of a torso: where the scanner puts fewer than ``surface.SMALL_WINDOW`` beams on one at the
#: track's range, the person is far for that scanner (:func:`history_span`).
TORSO_M = 0.35


def history_span(
    scan: LaserScan,
    extent_rad: tuple[float, float],
    track_range_m: float,
    config: FusionConfig,
    frame_scans: int = 1,
) -> float:
    """How far back (s) the frame history reaches for a person with the image extent ``extent_rad`` (rad)
    whose track's last range is ``track_range_m`` (NaN without one), in a frame of ``frame_scans`` scans (the
    paired one and its context): ``history_coarse_s`` where the scanner is slow and puts few beams on the
    body — the frame has only its paired scan (a scanner at 10 Hz or slower: no other within
    ``surface.context_ms``), the window (``edge_margin`` left out at each edge) holds fewer than
    ``SMALL_WINDOW`` beams and, at the track's range, a torso (``TORSO_M``) spans fewer too (1°: beyond
    2.5 m) — else ``history_s``. A faster scanner gives the frame two or more scans of now already (at 20 Hz
    and 0.5°, with the longer reach, a pile-up sheet's echoes made two wrong ranges more in the family's
    "many thick pile-ups" medium smoke). Through medium smoke a 1° scanner at 10 Hz gets about one echo
    a scan from a body 4–6 m away (2–4 beams on it, two thirds of them scattered by the smoke first):
    0.3 s are four scans, too few for the ``echoes_needed`` a surface over frames must have; 0.5 s are
    six. A near person keeps the short reach: its image may be narrow (turned, half hidden) while it
    starts walking, and the older scans then hold its echoes where it stood (a range 0.3 m short of a body
    1.6 m away starting to walk, family 1° dense)."""
    lo, hi = extent_rad
    m = config.surface.edge_margin * (hi - lo)
    n_win = int(window_indices(scan, lo + m, hi - m).size)
    near = bool(np.isfinite(track_range_m)) and near_range(track_range_m, scan)
    if frame_scans <= 1 and n_win < SMALL_WINDOW and not near:
        return max(config.history_s, config.history_coarse_s)
    return config.history_s


def near_range(range_m: float, scan: LaserScan) -> bool:
    """Does the scanner put at least ``SMALL_WINDOW`` beams on a torso (``TORSO_M``) at ``range_m``?"""
    return TORSO_M / (max(range_m, 1e-3) * abs(scan.angle_increment)) >= SMALL_WINDOW


def moving_rate(
    track: Track, stamp_ns: int, config: FusionConfig, history_s: float | None = None
) -> float | None:
    """The range rate (m/s) :func:`past_scans` moves the scans of the last ``history_s`` (default
    ``config.history_s``) by: the track's (:meth:`.tracking.Track.range_rate`); but for a reach beyond
    ``config.history_s`` (:func:`history_span`) where the track's last range is the frame history's, only one
    from ranges spanning more than that range's scans reached (``Track.history_span_s``, at least
    ``history_s``) plus ``HISTORY_SPAN_MARGIN_S``, else None (the scans are not moved, the link tolerance
    grows with their whole age). Ranges the frame history gives from overlapping scans share echoes: their
    slope is in part the drift a smoke echo in front of the body puts into their fronts, and scans moved by
    it drift the next range further (a pile-up sheet 1.3 m in front of a body 3.3 m away, 1° scanner:
    3.31, 3.29, 3.25, 3.08 m over 0.5 s in four frames; ``held_range.held_rate`` is the same guard)."""
    max_v = config.track_max_speed_mps
    reach = config.history_s if history_s is None else history_s
    if reach <= config.history_s or track.history_range_ns != track.range_ns:
        return track.range_rate(stamp_ns, max_v)
    span = max(config.history_s, track.history_span_s) + HISTORY_SPAN_MARGIN_S
    return track.range_rate(stamp_ns, max_v, min_span_s=span)


def steady(track: Track, stamp_ns: int, config: FusionConfig) -> bool:
    """May a surface over frames whose newest echo is the previous frame's scan give the range now? Only
    where the track's range rate moves the body over that frame's age by at most what a held range may be
    off by (``link_speed_mps · hold_s / 2``, :mod:`.held_range`), and the track has a rate: the front fitted
    over the frames is moved past its newest echo, and a body that turns or stops there is not where it
    points (a runner turning 5.7 m away at 1.6 m/s, 0.3 m off one frame later; benchmarks/smoke_scenes.py
    ``run``)."""
    rate = track.range_rate(stamp_ns, config.track_max_speed_mps)
    ages = [(stamp_ns - t) * 1e-9 for t, _, _ in track.history if t < stamp_ns]  # the frames before
    limit_m = 0.5 * config.surface.link_speed_mps * config.hold_s
    return rate is not None and bool(ages) and abs(rate) * min(ages) <= limit_m
