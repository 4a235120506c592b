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
from scipy.optimize import linear_sum_assignment

from lasertherm.fusion.persons import PersonDetection
from lasertherm.sensors import LaserScan

UNKNOWN_RANGE_M = 3.0
#: Seconds of a track's history (bearing, range) kept.
HISTORY_S = 1.0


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
        pts = [(t, r) for t, _, r in self.history if np.isfinite(r) and 0 <= stamp_ns - t <= 1_000_000_000]
        if len(pts) < 2:
            return None
        t_s = np.array([(t - stamp_ns) * 1e-9 for t, _ in pts])
        if t_s.max() - t_s.min() < min_span_s:
            return None
        r = np.array([r for _, r in pts])
        x = t_s - t_s.mean()
        slope = float(np.sum(x * (r - r.mean())) / np.sum(x * x))
        return float(np.clip(slope, -max_speed_mps, max_speed_mps))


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
        self.frames = FrameHistory()  # the last frames' scans (:mod:`.frame_history`)

    def reset(self) -> None:
        self.tracks = []
        self._next_id = 1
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
        track.hits += 1

    def continue_track(self, track: Track, detection: PersonDetection, stamp_ns: int) -> None:
        """Attach a detection found by other means (e.g. laser only, in the blind zone) to ``track``."""
        self._attach(track, detection, stamp_ns)

    def update(self, stamp_ns: int, detections: list[PersonDetection]) -> None:
        """Set ``track_id`` on every detection (in place) and update the tracks."""
        if stamp_ns < max((tr.last_stamp_ns for tr in self.tracks), default=stamp_ns):
            self.reset()  # time went backwards (a new bag or a loop): start over
        self.tracks = [tr for tr in self.tracks if (stamp_ns - tr.last_stamp_ns) * 1e-9 <= self.max_age_s]
        matched_det: set[int] = set()
        if self.tracks and detections:
            cost = np.empty((len(detections), len(self.tracks)))
            for j, tr in enumerate(self.tracks):
                r_tr = float(np.hypot(*tr.centroid_laser)) if tr.has_range else UNKNOWN_RANGE_M
                b_tr = float(np.arctan2(tr.centroid_laser[1], tr.centroid_laser[0]))
                for i, d in enumerate(detections):
                    if d.centroid_laser is not None and tr.has_range:
                        # np.linalg.norm of a vector: the square root of its dot product with itself
                        dxy = np.asarray(d.centroid_laser) - tr.centroid_laser
                        cost[i, j] = math.sqrt(float(dxy.dot(dxy)))
                    else:
                        db = abs(float(np.angle(np.exp(1j * (d.bearing_rad - b_tr)))))
                        cost[i, j] = r_tr * db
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
                gate = np.where(
                    ranged[:, None], self.gate_m + self.max_speed_mps * np.maximum(dt, dt_r), gate
                )
            big = 1e6
            cost_g = np.where(cost <= gate, cost, big)
            rows, cols = linear_sum_assignment(cost_g)
            for i, j in zip(rows, cols, strict=True):
                if cost_g[i, j] >= big:
                    continue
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
            tr.has_range = d.centroid_laser is not None
            tr.ranged_ns = stamp_ns if tr.has_range else None
            self.tracks.append(tr)
            self._next_id += 1
