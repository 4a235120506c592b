"""Track IDs for persons across frames: gated nearest-neighbour assignment.

Each track keeps the last position of its person in the laser frame (metres) and the stamp it was seen.
At a new frame, the cost between track ``j`` and detection ``i`` is the Euclidean distance of their centroids
when the detection has a range; without one (smoke, a person below the scan plane) it is the arc
``r_j · |Δbearing|`` at the track's last range ``r_j`` (3 m for a track that never had one). A pair is allowed
only if that cost is at most ``gate_m + max_speed_mps * dt`` (``dt`` = time since the track was last seen).
The globally cheapest one-to-one assignment (Hungarian method, ``scipy.optimize.linear_sum_assignment``) keeps
IDs; unmatched detections open new tracks with the next ID (1, 2, ...); tracks unseen for longer than
``max_age_s`` are dropped. Deterministic: ties resolve by order.

A track also remembers the last laser range *candidate* of its person and when it was seen
(``candidate_m``, ``candidate_ns``): the pipeline accepts a weakly supported surface only when it agrees with
the previous frame's (:mod:`lasertherm.fusion.surface`), and its last reported range and when
(``range_m``, ``range_ns``): a weakly supported surface may not jump from it faster than a body moves.

**History.** A track keeps its person's image bearing and range (NaN without one) of the last
``HISTORY_S`` seconds (``history``): where the body was in earlier frames (:meth:`Track.bearing_at`) and how
fast its range changes (:meth:`Track.range_rate`), so that echoes gathered over several frames can be moved to
the present (:mod:`lasertherm.fusion.frame_history`). A track's position kept from an older range
(``ranged_ns``: when its centroid last came from one) gates a detection with a range by the time since then:
a person walking on without a range for a while has moved further than one frame's gate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from lasertherm.fusion import stats
from lasertherm.fusion.persons import PersonDetection
from lasertherm.sensors import LaserScan

UNKNOWN_RANGE_M = 3.0
#: Seconds of a track's history (bearing, range) kept.
HISTORY_S = 1.0
#: Seconds of history the bearing rate of a track's motion is fitted to (:meth:`Track.bearing_rate`).
RATE_S = 0.5
#: Longest time (s) a track's position is moved ahead by its rates (:meth:`Track.predicted`): a walker
#: turns or stops within about that.
PREDICT_MAX_S = 0.5


@dataclass
class Track:
    track_id: int
    centroid_laser: npt.NDArray[np.float64]
    last_stamp_ns: int
    hits: int = 1
    temperature_c: float = float("nan")
    has_range: bool = False
    candidate_m: float = float("nan")
    candidate_ns: int = 0
    range_m: float = float("nan")
    range_ns: int = 0
    ranged_ns: int | None = None
    history: list[tuple[int, float, float]] = field(default_factory=list)
    #: the stamp of the frame whose range the frame history gave (:mod:`.frame_history`), or None: where it
    #: equals ``range_ns``, the last range rests on the scans of the last ``history_s``, not the frame's own
    history_range_ns: int | None = None
    #: how far back (s) the scans the frame history gathered for that range reached
    #: (:func:`.frame_history.reach_s`)
    history_span_s: float = 0.0
    #: the angular width (rad) of the last detection's image extent (NaN without one)
    width_rad: float = float("nan")

    def remember(self, stamp_ns: int, bearing_rad: float, range_m: float | None) -> None:
        """Add the person's image bearing (rad) and range (m, ``None`` without one) at ``stamp_ns``; entries
        older than ``HISTORY_S`` are dropped."""
        self.history.append((stamp_ns, bearing_rad, float("nan") if range_m is None else range_m))
        while self.history and (stamp_ns - self.history[0][0]) * 1e-9 > HISTORY_S:
            self.history.pop(0)

    def bearing_at(self, stamp_ns: int, within_s: float = 0.06) -> float | None:
        """The image bearing (rad) of the history entry nearest to ``stamp_ns``, if within ``within_s``."""
        if not self.history:
            return None
        t, b, _ = min(self.history, key=lambda h: abs(h[0] - stamp_ns))
        return b if abs(t - stamp_ns) * 1e-9 <= within_s else None

    def range_rate(self, stamp_ns: int, max_speed_mps: float, min_span_s: float = 0.15) -> float | None:
        """Least-squares slope (m/s) of the ranges in the history (the last second before ``stamp_ns``),
        clipped to ``±max_speed_mps``; ``None`` with fewer than two ranges or spanning < ``min_span_s``."""
        pts = [(t, r) for t, _, r in self.history if math.isfinite(r) and 0 <= stamp_ns - t <= 1_000_000_000]
        if len(pts) < 2:
            return None
        t_s = [(t - stamp_ns) * 1e-9 for t, _ in pts]
        if max(t_s) - min(t_s) < min_span_s:
            return None
        # numpy's arithmetic on Python floats (fusion.stats: the same sums, bit for bit)
        rate = stats.slope(t_s, [r for _, r in pts])
        return float(min(max(rate, -max_speed_mps), max_speed_mps))

    def bearing_rate(self, stamp_ns: int, max_speed_mps: float, min_span_s: float = 0.15) -> float | None:
        """Least-squares slope (rad/s) of the image bearings in the history up to ``stamp_ns``, over the
        ``RATE_S`` before its newest entry (a track unseen for a while keeps the rate it had), clipped to
        the angular speed ``max_speed_mps / r`` a body at the track's range ``r`` (3 m without one) can
        have; ``None`` with fewer than three entries or spanning < ``min_span_s``."""
        past = [(t, b) for t, b, _ in self.history if t <= stamp_ns]
        if not past:
            return None
        newest = past[-1][0]
        pts = [(t, b) for t, b in past if newest - t <= round(RATE_S * 1e9)]
        if len(pts) < 3:
            return None
        t_s = [(t - stamp_ns) * 1e-9 for t, _ in pts]
        if max(t_s) - min(t_s) < min_span_s:
            return None
        rate = stats.slope(t_s, stats.unwrap([b for _, b in pts]))
        r = float(np.hypot(*self.centroid_laser)) if self.has_range else UNKNOWN_RANGE_M
        w = max_speed_mps / max(r, 0.3)
        return float(min(max(rate, -w), w))

    def predicted(self, stamp_ns: int, max_speed_mps: float) -> npt.NDArray[np.float64]:
        """The track's laser-frame position (m) moved from its last one to ``stamp_ns`` by its bearing rate
        and range rate (:meth:`bearing_rate`, :meth:`range_rate`; each 0 where there is none), over at most
        ``PREDICT_MAX_S``: where two persons meet in the image, each track is continued by the detection
        its own motion leads to, not by the one nearest to where it was."""
        h = min(max(stamp_ns - self.last_stamp_ns, 0) * 1e-9, PREDICT_MAX_S)
        if h <= 0:
            return self.centroid_laser
        w = self.bearing_rate(stamp_ns, max_speed_mps)
        v = self.range_rate(stamp_ns, max_speed_mps) if self.has_range else None
        if w is None and v is None:
            return self.centroid_laser
        r = float(np.hypot(*self.centroid_laser))
        b = float(np.arctan2(self.centroid_laser[1], self.centroid_laser[0]))
        r = max(r + (v or 0.0) * h, 0.0)
        b += (w or 0.0) * h
        return np.array([r * np.cos(b), r * np.sin(b)])


def _gated_pairs(cost: npt.NDArray[np.float64], within: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The (detection, track) pairs within the gate of the cheapest one-to-one assignment, by detection
    (``cost`` and ``within``: (D, T), :meth:`PersonTracker._costs`).

    The assignment is ``scipy.optimize.linear_sum_assignment`` of the cost with every pair outside the gate
    at 10⁶ m, its pairs at that cost left out. Where no detection has two tracks within its gate and no track
    two detections (persons apart: nearly every frame), the pairs within the gate are all disjoint and that
    assignment holds every one of them (leaving one out costs 10⁶ m more), so they are the answer without
    SciPy, whose ``optimize`` package is then not imported at all (≈ 0.2 s of a command's start-up)."""
    if within.sum(axis=0).max(initial=0) <= 1 and within.sum(axis=1).max(initial=0) <= 1:
        rows, cols = np.nonzero(within)
        return [(int(i), int(j)) for i, j in zip(rows, cols, strict=True)]
    from scipy.optimize import linear_sum_assignment

    big = 1e6
    cost_g = np.where(within, cost, big)
    rows, cols = linear_sum_assignment(cost_g)
    return [(int(i), int(j)) for i, j in zip(rows, cols, strict=True) if cost_g[i, j] < big]


def _width(d: PersonDetection) -> float:
    """The angular width (rad) of the detection's image extent, NaN without one."""
    ext = d.bearing_extent_rad
    return float("nan") if ext is None else float(ext[1] - ext[0])


def _position(d: PersonDetection, track: Track | None) -> npt.NDArray[np.float64]:
    """The detection's laser-frame position: its centroid, else its bearing at the track's (or 3 m) range."""
    if d.centroid_laser is not None:
        return np.asarray(d.centroid_laser, dtype=np.float64)
    r = float(np.hypot(*track.centroid_laser)) if track is not None else UNKNOWN_RANGE_M
    return np.array([r * np.cos(d.bearing_rad), r * np.sin(d.bearing_rad)])


class FrameHistory:
    """The scans of the last frames (paired and context scans), newest last, at most ``keep_s`` old."""

    def __init__(self, keep_s: float = 0.5) -> None:
        self.keep_s = keep_s
        self._scans: list[LaserScan] = []

    def reset(self) -> None:
        self._scans = []

    def add(self, scans: Sequence[LaserScan]) -> None:
        """Remember the scans of a frame (each once); time going backwards starts over."""
        if not scans:
            return
        newest = max(s.stamp_ns for s in scans)
        if self._scans and newest < self._scans[-1].stamp_ns - round(self.keep_s * 1e9):
            self._scans = []
        seen = {id(s) for s in self._scans}
        for s in sorted(scans, key=lambda s: s.stamp_ns):
            if id(s) not in seen:
                self._scans.append(s)
                seen.add(id(s))
        self._scans.sort(key=lambda s: s.stamp_ns)
        cut = newest - round(self.keep_s * 1e9)
        self._scans = [s for s in self._scans if s.stamp_ns >= cut]

    def before(self, stamp_ns: int, max_age_s: float, exclude: Sequence[LaserScan] = ()) -> list[LaserScan]:
        """Scans older than ``stamp_ns`` by at most ``max_age_s``, not in ``exclude``, newest first."""
        ex = {id(s) for s in exclude}
        lo = stamp_ns - round(max_age_s * 1e9)
        return [s for s in reversed(self._scans) if lo <= s.stamp_ns < stamp_ns and id(s) not in ex]


class PersonTracker:
    """Assigns ``track_id`` to :class:`PersonDetection` objects frame by frame (see module docstring)."""

    def __init__(self, gate_m: float = 0.5, max_speed_mps: float = 2.5, max_age_s: float = 1.0) -> None:
        self.gate_m = gate_m
        self.max_speed_mps = max_speed_mps
        self.max_age_s = max_age_s
        self.tracks: list[Track] = []
        self._next_id = 1
        #: IDs of the tracks whose last association was ambiguous (:meth:`update`)
        self.ambiguous: set[int] = set()
        self.frames = FrameHistory()  # the last frames' scans (:mod:`.frame_history`)

    def reset(self) -> None:
        self.tracks = []
        self._next_id = 1
        self.ambiguous = set()
        self.frames.reset()

    def gate(self, track: Track, stamp_ns: int) -> float:
        """Largest centroid distance (m) at which a detection at ``stamp_ns`` may continue ``track``."""
        return self.gate_m + self.max_speed_mps * max(stamp_ns - track.last_stamp_ns, 0) * 1e-9

    def track_of(self, detection: PersonDetection) -> Track | None:
        for tr in self.tracks:
            if tr.track_id == detection.track_id:
                return tr
        return None

    def _attach(self, track: Track, detection: PersonDetection, stamp_ns: int) -> None:
        detection.track_id = track.track_id
        track.centroid_laser = _position(detection, track)
        track.has_range = track.has_range or detection.centroid_laser is not None
        if detection.centroid_laser is not None:
            track.ranged_ns = stamp_ns
        track.last_stamp_ns = stamp_ns
        track.width_rad = _width(detection)
        track.hits += 1

    def continue_track(self, track: Track, detection: PersonDetection, stamp_ns: int) -> None:
        """Attach a detection found by other means (e.g. laser only, in the blind zone) to ``track``."""
        self._attach(track, detection, stamp_ns)

    def _costs(
        self, stamp_ns: int, detections: list[PersonDetection], candidates: Sequence[float | None] | None
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """The assignment cost of each (detection, track) pair (m; :meth:`update`) and whether the pair is
        within the track's gate (judged by the distance alone, before the width and candidate terms)."""
        cost = np.empty((len(detections), len(self.tracks)))
        extra = np.zeros_like(cost)
        widths = [_width(d) for d in detections]
        ats = [tr.predicted(stamp_ns, self.max_speed_mps) for tr in self.tracks]
        for j, tr in enumerate(self.tracks):
            at = ats[j]
            r_tr = float(np.hypot(*at)) if tr.has_range else UNKNOWN_RANGE_M
            b_tr = float(np.arctan2(at[1], at[0]))
            for i, d in enumerate(detections):
                if d.centroid_laser is not None and tr.has_range:
                    # np.linalg.norm of a vector: the square root of its dot product with itself
                    dxy = np.asarray(d.centroid_laser) - at
                    cost[i, j] = math.sqrt(float(dxy.dot(dxy)))
                else:
                    db = abs(float(np.angle(np.exp(1j * (d.bearing_rad - b_tr)))))
                    cost[i, j] = r_tr * db
                    if widths[i] > 0 and tr.width_rad > 0:
                        # the image extent's width scales as 1 / range: a far body is narrower
                        extra[i, j] = self.gate_m * abs(math.log(widths[i] / tr.width_rad))
        dt = np.array([(stamp_ns - tr.last_stamp_ns) * 1e-9 for tr in self.tracks])
        gate = np.broadcast_to(self.gate_m + self.max_speed_mps * dt, cost.shape)
        # a ranged detection against a position kept from an older range: the time since that range
        dt_r = np.array(
            [
                (stamp_ns - (tr.last_stamp_ns if tr.ranged_ns is None else tr.ranged_ns)) * 1e-9
                for tr in self.tracks
            ]
        )
        ranged = np.array([d.centroid_laser is not None for d in detections])
        if np.any(ranged) and np.any(dt_r > dt):
            gate = np.where(ranged[:, None], self.gate_m + self.max_speed_mps * np.maximum(dt, dt_r), gate)
        within = cost <= gate
        if candidates is not None:
            cand = np.array([np.nan if c is None else c for c in candidates], dtype=np.float64)
            pairs = zip(self.tracks, ats, strict=True)
            r_pred = np.array([float(np.hypot(*at)) if t.has_range else np.nan for t, at in pairs])
            off = np.abs(cand[:, None] - r_pred[None, :]) > gate  # False where either is NaN
            extra += np.where(off, float(gate.max()), 0.0)
        return cost + extra, within

    def update(
        self,
        stamp_ns: int,
        detections: list[PersonDetection],
        candidates: Sequence[float | None] | None = None,
    ) -> None:
        """Set ``track_id`` on every detection (in place) and update the tracks. ``candidates``: per
        detection without a centroid, the range (m) of the surface that may give it one once its track is
        known (a weakly supported surface, judged against the track's last range), else None: a pair whose
        track's predicted range it does not match (off by more than the pair's gate) costs the largest gate
        more, so that of two tracks within the gate of one detection the one whose range it continues is
        chosen (the gate itself stays the bearing's: the candidate may be a smoke echo). Afterwards
        ``ambiguous`` holds the IDs of tracks continued by a detection within whose gate another track
        found no detection of its own (two persons may be in that one image region)."""
        self.ambiguous = set()
        if stamp_ns < max((tr.last_stamp_ns for tr in self.tracks), default=stamp_ns):
            self.reset()  # time went backwards (a new bag or a loop): start over
        self.tracks = [tr for tr in self.tracks if (stamp_ns - tr.last_stamp_ns) * 1e-9 <= self.max_age_s]
        matched_det: set[int] = set()
        if self.tracks and detections:
            cost, within = self._costs(stamp_ns, detections, candidates)
            pairs = _gated_pairs(cost, within)
            found = {j for _, j in pairs}
            for i, j in pairs:
                if any(within[i, k] and k not in found for k in range(len(self.tracks)) if k != j):
                    self.ambiguous.add(self.tracks[j].track_id)
                tr = self.tracks[j]
                self._attach(tr, detections[i], stamp_ns)
                if not detections[i].in_blind_zone:
                    tr.temperature_c = detections[i].temperature_c
                matched_det.add(int(i))
        for i, d in enumerate(detections):
            if i in matched_det:
                continue
            d.track_id = self._next_id
            tr = Track(self._next_id, _position(d, None), stamp_ns, temperature_c=d.temperature_c)
            tr.width_rad = _width(d)
            tr.has_range = d.centroid_laser is not None
            tr.ranged_ns = stamp_ns if tr.has_range else None
            self.tracks.append(tr)
            self._next_id += 1
