"""CARMEN FLASER reader on the real office logs in shared/ (real data)."""

from __future__ import annotations

import itertools

import numpy as np

from lasertherm.io.carmen import read_flaser
from realdata import real_data


def test_real_aces_log_no_return_readings_become_inf() -> None:
    scans = list(itertools.islice(read_flaser(real_data("carmen/aces-corrected.log.gz")), 300))
    assert len(scans) == 300
    s = scans[0]
    assert s.n_beams == 180
    assert np.rad2deg(s.angle_min) == -90.0
    assert np.rad2deg(s.angle_min + 179 * s.angle_increment) == 90.0
    ranges = np.concatenate([x.ranges for x in scans])
    # the logger writes 50 m for "no return": none of them may become a point at 50 m
    assert np.isposinf(ranges).sum() > 100
    finite = ranges[np.isfinite(ranges)]
    assert finite.max() < 50.0
    stamps = [x.stamp_ns for x in scans]
    assert stamps == sorted(stamps)


def test_real_intel_log_reads() -> None:
    scans = list(itertools.islice(read_flaser(real_data("carmen/intel-corrected.log.gz")), 50))
    assert len(scans) == 50
    assert all(np.isfinite(s.points()[s.valid]).all() for s in scans)
