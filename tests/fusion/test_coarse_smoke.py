"""A coarse scanner in smoke (1° at 10 Hz): a far person is 2–4 beams wide, one scan per 10 Hz frame.

The surface rule's distinct beams relative to the window's (issue 16): a surface of two neighbouring beams
that agree over three or more scans (:func:`.surface.distinct_beams`). Simulated data: hand-made 1° scans.
"""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.surface import distinct_beams, solid_surfaces
from lasertherm.sensors import LaserScan

INC = np.radians(1.0)
FRAME_NS = 100_000_000  # 10 Hz


def _scan(stamp_ns: int, echoes: dict[int, float]) -> LaserScan:
    """A 1° scan (beam ``i`` at ``i - 180`` degrees) with only the given echoes (beam -> range, m)."""
    r = np.full(360, np.inf)
    for i, v in echoes.items():
        r[i + 180] = v
    return LaserScan(stamp_ns, -np.pi, INC, r, range_min=0.05, range_max=30.0)


def test_two_beams_agreeing_over_three_scans_are_a_surface() -> None:
    """A torso 5.8 m away in a window of 2 beams after the edge margin (2.6° of image extent): over the
    frame's scan and three past ones its two beams give 5 echoes at its range; a single scan, or echoes
    that each come from one scan only, give none."""
    lo, hi = np.radians(-0.7), np.radians(1.9)  # beams 0, 1 in the extent and after the margin
    body = {0: 5.80, 1: 5.82}
    scans = [
        _scan(0, body),
        _scan(-FRAME_NS, {0: 5.81}),
        _scan(-2 * FRAME_NS, {1: 5.83}),
        _scan(-3 * FRAME_NS, {0: 5.79}),
    ]
    found = solid_surfaces(scans[0], lo, hi, context=scans[1:])
    assert found
    assert found[0].range_m == pytest.approx(5.80, abs=0.03)
    assert distinct_beams(2, 4, SurfaceConfig()) == 2
    assert distinct_beams(2, 1, SurfaceConfig()) == SurfaceConfig().min_beams
    assert distinct_beams(5, 4, SurfaceConfig()) == SurfaceConfig().min_beams
    assert solid_surfaces(scans[0], lo, hi) == []  # one scan: two echoes of two beams
    # two echoes, each of one scan: no run consistent over scans
    assert solid_surfaces(_scan(0, {0: 5.8}), lo, hi, context=[_scan(-FRAME_NS, {1: 5.8})]) == []
