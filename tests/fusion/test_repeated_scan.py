"""A camera faster than the scanner: two or three thermal frames paired with one scan
(fusion/repeated_scan.py).

Simulated data (lasertherm.sim.smoke): a 27 Hz camera (an Optris PI's rate) beside a 1° scanner at 10 Hz;
hand-made persons for the copy of a range."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lasertherm.fusion.pairing import pair_nearest
from lasertherm.fusion.persons import PersonDetection
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.repeated_scan import ScanRanges, reuse_ranges
from lasertherm.sim import default_rig
from lasertherm.sim.rig import LaserSpec
from lasertherm.sim.sessions import PersonPath
from lasertherm.sim.smoke import simulate_smoke


def _person(track_id: int, range_m: float | None) -> PersonDetection:
    return PersonDetection(
        range_m, 0.1 * track_id, 33.0, None if range_m is None else 0.4, None, -1, -1, 0, 0, np.nan, track_id
    )


def test_reuse_ranges_gives_a_tracks_range_from_the_same_scan_only() -> None:
    ranged = _person(3, 2.5)
    ranged.centroid_laser = np.array([2.6, 0.2])
    ranged.range_age_s, ranged.n_beams = 0.1, 7
    last = ScanRanges.of(1_000, [ranged, _person(4, None)])
    assert last.is_repeat(1_000) and not last.is_repeat(1_001) and not ScanRanges().is_repeat(0)
    assert set(last.by_track) == {3}  # a person without a range gives none
    ranged.range_m = 9.0  # the copy is the frame's, not the caller's object
    now = [_person(3, None), _person(4, None), _person(5, None)]
    got = reuse_ranges(now, last)
    assert got == [now[0]]
    assert now[0].range_m == 2.5 and now[0].range_age_s == 0.1 and now[0].n_beams == 7
    assert now[0].bearing_rad == pytest.approx(0.3)  # the range's bearing comes with it
    assert now[0].centroid_laser is not None and list(now[0].centroid_laser) == [2.6, 0.2]
    assert now[1].range_m is None and now[2].range_m is None


def test_a_27_hz_camera_beside_a_10_hz_scanner_keeps_the_scans_range_in_light_smoke() -> None:
    """Before repeated_scan: the second and third frame of a scan were refused their range (the rules'
    ``0 < Δt``: a range from the very scan of the frame before was a jump), 35 of the 68 frames here had the
    right range; now all 68."""
    rig = default_rig(range_sigma=0.015, thermal_rate_hz=27.0)
    laser = LaserSpec(n_beams=360, rate_hz=10.0, range_sigma=0.015, footprint=2 * np.pi / 360)
    rig = replace(rig, laser=laser)
    path = PersonPath(((2.0, -1.0), (4.0, 0.8)), speed=0.9)
    s = simulate_smoke(rig, "light", paths=[path], seed=3, duration_s=2.5)
    pipe = FusionPipeline(s.rig.thermal, s.rig.T_camera_laser)
    truth = {r["stamp_ns"]: r for r in s.truth_rows}
    by_scan: dict[int, list[float | None]] = {}
    right = frames = 0
    for scan, frame in pair_nearest(s.scans, s.thermal, 55_000_000):
        res = pipe.process(scan, frame, s.scans)
        t = truth[scan.stamp_ns]
        near = [p for p in res.persons if abs(p.bearing_deg - t["nearest_bearing_deg"]) <= 3.0]
        frames += 1
        for p in res.persons:
            if p.range_m is not None:
                assert abs(p.range_m - t["nearest_range_m"]) <= 0.3  # never a wrong range
        r = near[0].range_m if near else None
        right += r is not None
        by_scan.setdefault(scan.stamp_ns, []).append(r)
    repeated = [rs for rs in by_scan.values() if len(rs) >= 2]
    assert frames >= 60 and len(repeated) >= 20  # two or three frames per scan
    # a scan that gave the person a range gives it in each of its frames, the same one
    for rs in repeated:
        if rs[0] is not None:
            assert rs[1:] == [rs[0]] * (len(rs) - 1)
    assert right >= 0.9 * frames
