"""Obstacles in smoke recordings and the truth of persons the laser sees only in part (simulated data)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertherm.sim import default_rig
from lasertherm.sim.session_fusion import PersonPath
from lasertherm.sim.smoke import Obstacle, SmokeSpec, simulate_smoke

CLEAR = SmokeSpec(1e9, drift=0.0, dropout=0.0, clumps_per_s=0.0, lwir_ratio=0.0)


def _still(range_m: float, bearing_deg: float) -> PersonPath:
    return PersonPath(((range_m, bearing_deg),), pause_s=1.0)


def _beam(scan: object, bearing_deg: float) -> float:
    a = scan.angle_min + scan.angle_increment * np.arange(scan.ranges.size)  # type: ignore[attr-defined]
    return float(scan.ranges[int(np.argmin(np.abs(a - math.radians(bearing_deg))))])  # type: ignore[attr-defined]


def test_a_person_behind_a_crate_is_in_view_without_a_range_to_expect() -> None:
    rig = default_rig()
    crate = Obstacle((2.0, 2.45), (-0.4, 0.4), 1.15)
    kw = {"paths": [_still(3.5, 0.0)], "obstacles": [crate], "seed": 0, "duration_s": 0.2, "radiator": False}
    old = simulate_smoke(rig, CLEAR, **kw)  # type: ignore[arg-type]
    new = simulate_smoke(rig, CLEAR, occlusion_truth=True, **kw)  # type: ignore[arg-type]
    # the laser hits the crate's front at 2.0 m, not the body
    assert _beam(new.scans[0], 0.0) == pytest.approx(2.0, abs=0.05)
    assert old.truth_rows[0]["standing_ranges_m"] == []  # the nearest point's beam is blocked: left out
    row = new.truth_rows[0]
    assert row["n_hidden_in_plane"] == 1 and row["n_persons"] == 0
    assert math.isnan(row["nearest_range_m"])  # no range can be right
    (r,) = row["standing_ranges_m"]  # but the body's own range is not a wrong one
    assert r == pytest.approx(3.5, abs=0.01)
    assert row["bearings_deg"] == row["standing_bearings_deg"]
    assert new.truth["obstacles"][0]["height_m"] == 1.15


def test_a_crate_below_the_camera_line_of_sight_hides_nobody_from_the_camera_alone() -> None:
    """A crate taller than the person hides it from both sensors: not in view."""
    rig = default_rig()
    wall = Obstacle((2.0, 2.1), (-0.8, 0.8), 2.5)
    s = simulate_smoke(
        rig, CLEAR, paths=[_still(3.5, 0.0)], obstacles=[wall], occlusion_truth=True, seed=0, duration_s=0.2
    )
    row = s.truth_rows[0]
    assert row["standing_ranges_m"] == [] and row["n_hidden_in_plane"] == 0


def test_a_half_hidden_person_is_at_its_nearest_seen_point() -> None:
    rig = default_rig()
    # the crate's left edge at y = 0.05 m, 2 m away: the body at 3.5 m, 0 deg is hidden right of ~1.4 deg
    crate = Obstacle((2.0, 2.45), (-0.8, 0.05), 1.15)
    s = simulate_smoke(
        rig, CLEAR, paths=[_still(3.5, 0.0)], obstacles=[crate], occlusion_truth=True, seed=0, duration_s=0.2
    )
    row = s.truth_rows[0]
    (r,), (b,) = row["standing_ranges_m"], row["standing_bearings_deg"]
    assert row["n_persons"] == 1 and row["nearest_range_m"] == r
    shadow_edge = math.degrees(math.atan2(0.05, 2.0))
    assert b > shadow_edge  # left of the crate's shadow
    assert 3.5 < r < 3.6  # on the body's side, farther than its (hidden) nearest point
    assert _beam(s.scans[0], b + 0.5) == pytest.approx(r, abs=0.05)  # the laser sees the body there


def test_without_occlusion_the_truth_is_the_nearest_point() -> None:
    rig = default_rig()
    kw = {"scenario": "multi", "seed": 1, "duration_s": 0.3}
    a = simulate_smoke(rig, CLEAR, **kw)  # type: ignore[arg-type]
    b = simulate_smoke(rig, CLEAR, occlusion_truth=True, **kw)  # type: ignore[arg-type]
    for ra, rb in zip(a.truth_rows, b.truth_rows, strict=True):
        assert ra["standing_ranges_m"] == rb["standing_ranges_m"]
        assert ra["standing_bearings_deg"] == pytest.approx(rb["standing_bearings_deg"], abs=1e-9)
        assert rb["n_hidden_in_plane"] == 0
