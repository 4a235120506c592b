"""A thermal frame paired with the scan of the frame before it: that scan's ranges again.

A camera faster than the scanner pairs two or three frames with one scan (``fuse`` pairs each frame with
its nearest scan): an Optris PI at 27 Hz beside a 25 Hz scanner twice a second, a 27 Hz camera beside a
10 Hz one in nearly every frame. The rules over frames and tracks measure time by the scan's stamp, so for
the second frame of a scan every Δt is 0: a range from the very scan that had given the track its range in
the frame before was refused as a jump (the rules ask ``0 < Δt``), a weak surface had no earlier candidate
to agree with, and the frame history and the tracks' histories held the scan twice. Measured on the smoke
family's base member with a 27 Hz camera (benchmarks/smoke_family.py; 3 seeds, before this module): right
range 93.6 % in light smoke against 100.0 % with the 10 Hz camera; the 1° 10 Hz member with it 61.8 %
against 98.6 %.

The laser has nothing new for such a frame. Its persons come from its own image (bearing extent,
temperature; the tracker continues their tracks at the scan's stamp), and a person whose track had a range
from this scan in the frame before gets that range again, with what belongs to it (the range's bearing,
width, beams, age, blind-zone flag); a person without one gets none, as the same scan gave none. The
frame's scans are not added to the frame history or the tracks' histories again: one entry per scan, so
the rates and the counts over frames are those of one frame per scan. Pure: no IO.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from lasertherm.fusion.persons import PersonDetection

__all__ = ["ScanRanges", "reuse_ranges"]


@dataclass
class ScanRanges:
    """The ranged persons of the last frame fused with a new scan, by track ID.

    Attributes:
        stamp_ns: that scan's stamp (``None`` before the first frame).
        by_track: a copy of each person with a range (``range_m`` not None) and a track, by ``track_id``.
    """

    stamp_ns: int | None = None
    by_track: dict[int, PersonDetection] = field(default_factory=dict)

    @classmethod
    def of(cls, stamp_ns: int, persons: Sequence[PersonDetection]) -> ScanRanges:
        """The ranged, tracked persons of a frame fused with the scan stamped ``stamp_ns``."""
        by_track = {p.track_id: copy.copy(p) for p in persons if p.range_m is not None and p.track_id >= 0}
        return cls(stamp_ns, by_track)

    def is_repeat(self, stamp_ns: int) -> bool:
        """Is ``stamp_ns`` the stamp of the scan these ranges came from (a frame paired with it again)?"""
        return self.stamp_ns is not None and stamp_ns == self.stamp_ns


#: The fields of a person that come with its range (:meth:`FusionPipeline._set_range`, the held ranges).
_RANGE_FIELDS = (
    "range_m",
    "range_source",
    "range_age_s",
    "bearing_rad",
    "width_m",
    "beam_first",
    "beam_last",
    "n_beams",
    "raw_min_range_m",
    "in_blind_zone",
)


def reuse_ranges(persons: Sequence[PersonDetection], last: ScanRanges) -> list[PersonDetection]:
    """Give each of ``persons`` (tracked: ``track_id`` set) whose track is in ``last`` that person's range
    and the fields that come with it (in place; ``centroid_laser`` as a copy). Returns the persons that got
    one."""
    got = []
    for p in persons:
        prev = last.by_track.get(p.track_id)
        if prev is None:
            continue
        for name in _RANGE_FIELDS:
            setattr(p, name, getattr(prev, name))
        p.centroid_laser = None if prev.centroid_laser is None else np.array(prev.centroid_laser, dtype=float)
        got.append(p)
    return got
