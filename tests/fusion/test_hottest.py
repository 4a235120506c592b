"""The paper's hottest-target rule (simulated data: hand-made beams)."""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.fusion.hottest import hottest_target
from lasertherm.fusion.projection import ProjectedBeams


def _beams(ranges: list[float], temps: list[float]) -> ProjectedBeams:
    n = len(ranges)
    r = np.asarray(ranges, dtype=float)
    a = np.linspace(0.2, -0.2, n)
    p = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(n)], axis=1)
    return ProjectedBeams(np.arange(n), a, r, p, np.zeros((n, 2)), np.asarray(temps, dtype=np.float32))


def test_minimum_range_inside_the_window() -> None:
    b = _beams([5.0, 4.0, 3.0, 2.0, 6.0, 7.0], [20.0, 33.5, 34.0, 30.9, 35.0, 34.1])
    h = hottest_target(b, window_c=3.0)
    assert h is not None
    # t_max = 35; window [32, 35] holds beams 1, 2, 4, 5 -> min range 3.0 (beam 3 at 30.9 °C is outside)
    assert h.temperature_c == pytest.approx(35.0)
    assert h.range_m == 3.0
    assert h.beam_index == 2
    assert h.n_in_window == 4
    assert h.to_json_dict()["bearing_deg"] == pytest.approx(np.degrees(b.angle_rad[2]), abs=1e-3)


def test_no_temperature_gives_none() -> None:
    assert hottest_target(_beams([1.0, 2.0], [np.nan, np.nan])) is None
    assert hottest_target(ProjectedBeams.empty()) is None
