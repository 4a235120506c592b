"""Track IDs for persons across frames: gated nearest-neighbour assignment.

Each track keeps the last centroid of its person in the laser frame (metres) and the stamp it was seen.
At a new frame, the cost between track ``j`` and detection ``i`` is the Euclidean distance of their centroids;
a pair is allowed only if that distance is at most ``gate_m + max_speed_mps * dt`` (``dt`` = time since the
track was last seen). The globally cheapest one-to-one assignment (Hungarian method,
``scipy.optimize.linear_sum_assignment``) keeps IDs; unmatched detections open new tracks with the next ID
(1, 2, ...); tracks unseen for longer than ``max_age_s`` are dropped. Deterministic: ties resolve by order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from lasertherm.fusion.persons import PersonDetection


@dataclass
class Track:
    track_id: int
    centroid_laser: npt.NDArray[np.float64]
    last_stamp_ns: int
    hits: int = 1
    temperature_c: float = float("nan")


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

    def continue_track(self, track: Track, detection: PersonDetection, stamp_ns: int) -> None:
        """Attach a detection found by other means (e.g. laser only, in the blind zone) to ``track``."""
        detection.track_id = track.track_id
        track.centroid_laser = np.asarray(detection.centroid_laser, dtype=np.float64)
        track.last_stamp_ns = stamp_ns
        track.hits += 1

    def update(self, stamp_ns: int, detections: list[PersonDetection]) -> None:
        """Set ``track_id`` on every detection (in place) and update the tracks."""
        if stamp_ns < max((tr.last_stamp_ns for tr in self.tracks), default=stamp_ns):
            self.reset()  # time went backwards (a new bag or a loop): start over
        self.tracks = [tr for tr in self.tracks if (stamp_ns - tr.last_stamp_ns) * 1e-9 <= self.max_age_s]
        matched_det: set[int] = set()
        if self.tracks and detections:
            det = np.array([d.centroid_laser for d in detections])
            trk = np.array([tr.centroid_laser for tr in self.tracks])
            cost = np.linalg.norm(det[:, None, :] - trk[None, :, :], axis=2)
            dt = np.array([(stamp_ns - tr.last_stamp_ns) * 1e-9 for tr in self.tracks])
            gate = self.gate_m + self.max_speed_mps * dt
            big = 1e6
            cost_g = np.where(cost <= gate[None, :], cost, big)
            rows, cols = linear_sum_assignment(cost_g)
            for i, j in zip(rows, cols, strict=True):
                if cost_g[i, j] >= big:
                    continue
                tr = self.tracks[j]
                detections[i].track_id = tr.track_id
                tr.centroid_laser = np.asarray(detections[i].centroid_laser, dtype=np.float64)
                tr.last_stamp_ns = stamp_ns
                tr.hits += 1
                if not detections[i].in_blind_zone:
                    tr.temperature_c = detections[i].temperature_c
                matched_det.add(int(i))
        for i, d in enumerate(detections):
            if i in matched_det:
                continue
            d.track_id = self._next_id
            c = np.asarray(d.centroid_laser, dtype=np.float64)
            self.tracks.append(Track(self._next_id, c, stamp_ns, temperature_c=d.temperature_c))
            self._next_id += 1
