"""Persons in smoke scored against the simulator's truth: seen, right range, wrong range, false persons.

One definition for ``benchmarks/smoke.py``, the demo's smoke section and a user's own evaluation. Per fused
frame, with the truth row of its scan (:func:`lasertherm.sim.smoke.simulate_smoke`'s ``truth_rows``, or the
session's ``truth.jsonl``) and the reported persons as ``(bearing_deg, range_m or None)``:

- *seen*: of the persons in the thermal view (``bearings_deg``: standing ones at their nearest point and,
  where the truth gives it, at their body's centre, ``standing_centre_bearings_deg``; lying ones at the
  body's centre), those with a reported person within 3° of either bearing (:func:`score_smoke_frame`);
- *right range*: of the frames whose nearest standing person is in view (``nearest_range_m`` finite), those
  where the reported person nearest in bearing within 3° of it has a range within 0.3 m of the truth;
  *no range*: those where that person is reported without a range (``range_m`` null);
- *wrong range*: frames with any reported range more than 0.3 m from every standing person within 5° of its
  bearing (``standing_bearings_deg`` / ``standing_ranges_m``), or a range where no standing person is (a
  person lying on the floor is below the scan plane: a range for it is wrong);
- *false persons*: frames with a reported person more than 5° from every true person; in frames without a
  person in view (*empty* frames) that is any reported person at all. A person reported inside the bearing
  extent of a body in the room (``body_extents_deg``, when the truth has it) is not false: a body whose
  nearest point is just outside the image shows part of itself at the image's edge (a narrow lens).

*Body echoes*: :func:`body_echo_fraction` is the share of a scan's beams on the person (within the body's
half-width of the true nearest point's bearing) that return within 0.3 m of its range: how much of the body
the laser saw through the smoke; at 0 a range for that person cannot come from that scan.

Bearings are compared on the circle (degrees, REP-103). Pure Python and numpy: no IO.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from lasertherm.sensors import LaserScan

__all__ = [
    "FALSE_DEG",
    "RANGE_TOL_M",
    "SEEN_DEG",
    "SmokeTally",
    "angle_diff_deg",
    "body_echo_fraction",
    "score_smoke",
    "score_smoke_frame",
]

#: A reported person within this bearing (degrees) of a true one has seen it.
SEEN_DEG = 3.0
#: A range within this distance (metres) of the truth is right; farther from every candidate it is wrong.
RANGE_TOL_M = 0.3
#: A reported person farther than this (degrees) from every true person is false; candidates for a range.
FALSE_DEG = 5.0

#: A reported person: (bearing in degrees, range in metres or None).
Reported = tuple[float, float | None]


def angle_diff_deg(a: float, b: float) -> float:
    """``|a - b|`` on the circle, degrees in [0, 180]."""
    return abs((a - b + 180.0) % 360.0 - 180.0)


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


@dataclass
class SmokeTally:
    """Counts over fused frames (module docstring for the definitions).

    Attributes:
        frames: fused frames. persons: persons in view summed over frames; seen: of them, seen.
        range_frames: frames whose nearest standing person is in view; right: of them, with the right range;
            no_range: of them, that person reported without a range.
        wrong: frames with a wrong range. false: frames with a false person.
        empty_frames: frames without a person in view; false_empty: of them, with a person reported.
    """

    frames: int = 0
    persons: int = 0
    seen: int = 0
    range_frames: int = 0
    right: int = 0
    no_range: int = 0
    wrong: int = 0
    false: int = 0
    empty_frames: int = 0
    false_empty: int = 0

    def add(self, other: SmokeTally) -> None:
        """Add ``other``'s counts to these."""
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))

    @staticmethod
    def _pct(a: int, b: int) -> float:
        return 100.0 * a / b if b else math.nan

    @property
    def seen_pct(self) -> float:
        """Persons seen, % of the persons in view (NaN without any)."""
        return self._pct(self.seen, self.persons)

    @property
    def right_pct(self) -> float:
        """Frames with the right range, % of the frames with a standing person in view."""
        return self._pct(self.right, self.range_frames)

    @property
    def no_range_pct(self) -> float:
        """Frames with the nearest person seen without a range, % of those with a standing person in view."""
        return self._pct(self.no_range, self.range_frames)

    @property
    def wrong_pct(self) -> float:
        """Frames with a wrong range, % of all frames."""
        return self._pct(self.wrong, self.frames)

    @property
    def false_pct(self) -> float:
        """Frames with a false person, % of all frames."""
        return self._pct(self.false, self.frames)

    def to_dict(self) -> dict[str, float]:
        """The counts and the percentages (NaN where the denominator is 0)."""
        d: dict[str, float] = {f.name: float(getattr(self, f.name)) for f in fields(self)}
        for name in ("seen_pct", "right_pct", "no_range_pct", "wrong_pct", "false_pct"):
            d[name] = float(getattr(self, name))
        return d


#: A person's bearings (degrees): the nearest point's and, for a standing person, the body centre's.
Bearings = tuple[float, ...]


def _persons(truth: Mapping[str, Any]) -> tuple[list[Bearings], list[tuple[float, Bearings]]]:
    """Every person in view as the bearings at which it is seen (degrees), and the standing ones as
    ``(range_m, bearings)``: a standing person at its nearest point's bearing and, where the truth gives
    it (``standing_centre_bearings_deg``), its body centre's; a lying person at its body's centre."""
    bearings = [float(b) for b in truth.get("bearings_deg") or []]
    near = [float(b) for b in truth.get("standing_bearings_deg") or []]
    ranges = [float(r) for r in truth.get("standing_ranges_m") or []]
    centres = [float(b) for b in truth.get("standing_centre_bearings_deg") or near]
    if not (len(centres) == len(ranges) == len(near)):
        raise ValueError("truth row: standing_* lists of different lengths")
    standing: list[tuple[float, Bearings]] = [
        (r, (b, c)) for r, b, c in zip(ranges, near, centres, strict=True)
    ]
    # bearings_deg lists the standing persons' nearest points first, then the lying persons
    n_st = len(near) if bearings[: len(near)] == near else 0
    persons: list[Bearings] = [bs for _, bs in standing[:n_st]] + [(b,) for b in bearings[n_st:]]
    return persons, standing


def _off_deg(rb: float, bearings: Sequence[float]) -> float:
    return min(angle_diff_deg(b, rb) for b in bearings)


def score_smoke_frame(reported: Sequence[Reported], truth: Mapping[str, Any]) -> SmokeTally:
    """The tally of one fused frame.

    A standing person counts as reported at its bearing if a reported person is near (3° or 5°, module
    docstring) its nearest point's bearing **or** its body centre's (``standing_centre_bearings_deg``, when
    the truth has it). Both are the person's: the range's bearing is the nearest point's (docs/fusion.md),
    the thermal image sees the whole body and gives its centre when there is no range. With the scan plane
    at leg height the nearest point is one leg's, and which leg is nearer (by millimetres, for a body facing
    the scanner) is arbitrary; at 1 m the legs are 11° apart, so the nearest point alone would count a body
    reported at its centre as missed and as a false person.

    Args:
        reported: the frame's persons as ``(bearing_deg, range_m or None)``.
        truth: the truth row of the frame's scan: ``bearings_deg``, ``nearest_range_m``,
            ``nearest_bearing_deg`` (NaN or None without a standing person), ``standing_bearings_deg``,
            ``standing_ranges_m`` (the last two may be absent: then no range can be right),
            ``standing_centre_bearings_deg`` (optional, parallel to ``standing_bearings_deg``),
            ``body_extents_deg`` (optional: ``[low, high]`` bearings of every body in the room, in view or
            not; a person reported inside one is not a false person).
    """
    t = SmokeTally(frames=1)
    persons, standing = _persons(truth)
    for bs in persons:
        t.persons += 1
        t.seen += any(_off_deg(rb, bs) <= SEEN_DEG for rb, _ in reported)
    # a person whose nearest point is out of view may show part of its body at the image's edge
    extents = [(float(lo), float(hi)) for lo, hi in truth.get("body_extents_deg") or []]
    false = [
        all(_off_deg(rb, bs) > FALSE_DEG for bs in persons)
        and not any(angle_diff_deg(rb, 0.5 * (lo + hi)) <= 0.5 * (hi - lo) for lo, hi in extents)
        for rb, _ in reported
    ]
    if not persons:
        t.empty_frames += 1
        t.false_empty += any(false)
    t.false += any(false)
    near_r, near_b = _num(truth.get("nearest_range_m")), _num(truth.get("nearest_bearing_deg"))
    if math.isfinite(near_r):
        t.range_frames += 1
        near_bs: Bearings = (near_b,)
        for tr, bs in standing:
            if tr == near_r and bs[0] == near_b:
                near_bs = bs
        close = [(_off_deg(rb, near_bs), i) for i, (rb, _) in enumerate(reported)]
        close = [c for c in close if c[0] <= SEEN_DEG]
        if close:
            r = reported[min(close)[1]][1]
            t.right += r is not None and abs(r - near_r) <= RANGE_TOL_M
            t.no_range += r is None
    for rb, r in reported:
        if r is None:
            continue
        cands = [tr for tr, bs in standing if _off_deg(rb, bs) <= FALSE_DEG]
        if not cands or min(abs(r - tr) for tr in cands) > RANGE_TOL_M:
            t.wrong = 1
            break
    return t


def score_smoke(frames: Iterable[tuple[Sequence[Reported], Mapping[str, Any]]]) -> SmokeTally:
    """The tally over ``(reported, truth_row)`` pairs (:func:`score_smoke_frame` summed)."""
    total = SmokeTally()
    for reported, truth in frames:
        total.add(score_smoke_frame(reported, truth))
    return total


def body_echo_fraction(
    scan: LaserScan,
    range_m: float,
    bearing_deg: float,
    half_width_m: float = 0.15,
    tol_m: float = RANGE_TOL_M,
) -> float:
    """The share of the beams of ``scan`` on the person whose nearest point is at ``range_m`` (m) and
    ``bearing_deg`` (laser frame) that returned from the body: beams within ``atan(half_width_m / range_m)``
    of the bearing (the body's half-width, 0.15 m: the narrowest torso) with a valid range within ``tol_m``
    of ``range_m``. NaN when the truth is not finite or no beam points there. 0: the laser did not see the
    body in this scan (smoke echoes or no return on every beam), so a range for it cannot come from it."""
    if not (math.isfinite(range_m) and math.isfinite(bearing_deg)) or range_m <= 0:
        return math.nan
    n = scan.ranges.size
    angles = np.degrees(scan.angle_min + scan.angle_increment * np.arange(n))
    half_deg = math.degrees(math.atan2(half_width_m, range_m))
    near = np.abs((angles - bearing_deg + 180.0) % 360.0 - 180.0) <= half_deg
    if not np.any(near):
        return math.nan
    r = scan.ranges[near]
    ok = np.isfinite(r) & (r >= scan.range_min) & (r < scan.range_max) & (np.abs(r - range_m) <= tol_m)
    return float(np.mean(ok))
