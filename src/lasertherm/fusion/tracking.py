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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from lasertherm.fusion.persons import PersonDetection

UNKNOWN_RANGE_M = 3.0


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


def _position(d: PersonDetection, track: Track | None) -> npt.NDArray[np.float64]:
    """The detection's laser-frame position: its centroid, else its bearing at the track's (or 3 m) range."""
    if d.centroid_laser is not None:
        return np.asarray(d.centroid_laser, dtype=np.float64)
    r = float(np.hypot(*track.centroid_laser)) if track is not None else UNKNOWN_RANGE_M
    return np.array([r * np.cos(d.bearing_rad), r * np.sin(d.bearing_rad)])


class PersonTracker:
    """Assigns ``track_id`` to :class:`PersonDetection` objects frame by frame (see module docstring)."""

    def __init__(self, gate_m: float = 0.5, max_speed_mps: float = 2.5, max_age_s: float = 1.0) -> None:
        self.gate_m = gate_m
        self.max_speed_mps = max_speed_mps
        self.max_age_s = max_age_s
        self.tracks: list[Track] = []
        self._next_id = 1

    def reset(self) -> None:
        self.tracks = []
        self._next_id = 1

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
                        cost[i, j] = float(np.linalg.norm(np.asarray(d.centroid_laser) - tr.centroid_laser))
                    else:
                        db = abs(float(np.angle(np.exp(1j * (d.bearing_rad - b_tr)))))
                        cost[i, j] = r_tr * db
            dt = np.array([(stamp_ns - tr.last_stamp_ns) * 1e-9 for tr in self.tracks])
            gate = self.gate_m + self.max_speed_mps * dt
            big = 1e6
            cost_g = np.where(cost <= gate[None, :], cost, big)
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
            self.tracks.append(tr)
            self._next_id += 1
