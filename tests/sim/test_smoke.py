"""The smoke model of the simulator (lasertherm.sim.smoke). Simulated data only."""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.errors import InputError
from lasertherm.sensors import LaserScan
from lasertherm.sim import default_rig
from lasertherm.sim.render import BeamCast
from lasertherm.sim.smoke import (
    SmokeSpec,
    SmokeState,
    parse_smoke,
    simulate_smoke,
    smoke_scan,
    smoke_thermal_values,
)


def _wall_scan(r: float, n: int = 20000) -> tuple[LaserScan, BeamCast]:
    ranges = np.full(n, r)
    scan = LaserScan(0, -np.pi, 2 * np.pi / n, ranges, np.full(n, 400.0), 0.05, 30.0)
    geom = BeamCast(ranges, ranges, np.full(n, 400.0), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool))
    return scan, geom


def test_parse_smoke_names_and_visibilities() -> None:
    assert parse_smoke("light").visibility_m == 10.0
    assert parse_smoke("dense").name == "dense"
    assert parse_smoke("6.5").visibility_m == 6.5
    with pytest.raises(InputError):
        parse_smoke("foggy")
    with pytest.raises(InputError):
        parse_smoke("-2")


@pytest.mark.parametrize("vis", [1.5, 4.0, 10.0])
def test_first_echo_is_exponential_in_the_visibility(vis: float) -> None:
    """Without clumps, the smoke echoes in front of a far wall follow Exp(mean V), truncated at the wall."""
    spec = SmokeSpec(vis, clumps_per_s=0.0, echo_sigma_m=0.0, dropout=0.0)
    scan, geom = _wall_scan(25.0)
    first, multi = smoke_scan(scan, geom, spec, vis, [], np.random.default_rng(1), 0.0)
    smoke = multi.ranges[:, 0]
    d = smoke[np.isfinite(smoke)]
    # share of beams with a smoke echo in [range_min, wall): exp(-0.05 / V) - exp(-25 / V)
    lo, hi = 0.05, 24.98
    assert d.size / scan.n_beams == pytest.approx(np.exp(-lo / vis) - np.exp(-hi / vis), abs=0.01)
    # the conditional mean of the exponential on [lo, hi)
    span = hi - lo
    expected = lo + vis - span * np.exp(-span / vis) / (1 - np.exp(-span / vis))
    assert float(np.mean(d)) == pytest.approx(expected, rel=0.03)
    # the first-return scan reports the smoke echo where there is one
    assert np.allclose(first.ranges[np.isfinite(smoke)], smoke[np.isfinite(smoke)], atol=1e-5)


def test_denser_smoke_hides_the_wall_and_weakens_echoes() -> None:
    scan, geom = _wall_scan(3.0)
    seen = []
    for vis in (10.0, 4.0, 1.5):
        first, multi = smoke_scan(scan, geom, SmokeSpec(vis), vis, [], np.random.default_rng(2), 0.008)
        on_wall = np.abs(first.ranges - 3.0) < 0.05
        seen.append(float(np.mean(on_wall)))
        smoke = np.isfinite(multi.ranges[:, 0])
        assert np.median(multi.intensities[smoke, 0]) < 0.2 * 400.0  # weak smoke echoes
    assert seen[0] > 0.7 > seen[1] > seen[2]
    # beyond the scanner's sensitivity the wall returns nothing, even without a smoke echo
    far, fgeom = _wall_scan(12.0)
    _, multi = smoke_scan(far, fgeom, SmokeSpec(1.5), 1.5, [], np.random.default_rng(3), 0.008)
    assert not np.any(np.isfinite(multi.ranges[:, 1]))


def test_multi_echo_solid_echo_is_the_surface() -> None:
    scan, geom = _wall_scan(3.0, 3600)
    _, multi = smoke_scan(scan, geom, SmokeSpec(4.0), 4.0, [], np.random.default_rng(4), 0.0)
    solid = multi.solid_echo()
    has_surface = np.isfinite(multi.ranges[:, 1])
    assert np.allclose(solid.ranges[has_surface], 3.0, atol=1e-5)
    assert np.all(np.isinf(solid.ranges[~has_surface & ~np.isfinite(multi.ranges[:, 0])]))


def test_thermal_contrast_falls_mildly_with_distance_and_hot_smoke_warms() -> None:
    t = np.full((1, 3), 31.0)
    d = np.array([[1.0, 4.0, 8.0]])
    app = smoke_thermal_values(t, d, SmokeSpec(1.5), 1.5)
    assert app[0, 0] > app[0, 1] > app[0, 2] > 26.0  # mild: LWIR extinction is 2 % of the laser's
    hot = smoke_thermal_values(
        np.full((1, 1), 20.0), np.full((1, 1), 10.0), SmokeSpec(1.5, smoke_temp_c=60.0), 1.5
    )
    assert hot[0, 0] > 25.0


def test_visibility_drifts_within_bounds() -> None:
    st = SmokeState(SmokeSpec(4.0, drift=0.25), 10.0, np.random.default_rng(0))
    v = np.array([st.visibility(t) for t in np.linspace(0, 10, 200)])
    assert 4.0 * np.exp(-0.26) <= v.min() < v.max() <= 4.0 * np.exp(0.26)
    assert v.max() / v.min() > 1.1


def test_simulate_smoke_session_truth() -> None:
    s = simulate_smoke(default_rig(), "medium", scenario="lying", seed=3, duration_s=0.2)
    assert len(s.scans) == len(s.multi_echo) == len(s.truth_rows) == 11
    row = s.truth_rows[0]
    assert row["n_below_plane"] == 1 and len(row["bearings_deg"]) == row["n_persons"] + 1
    assert 3.0 < row["visibility_m"] < 5.2
    assert s.truth["smoke"]["name"] == "medium"


def test_truth_has_body_centres_and_older_rows_get_them() -> None:
    """At leg height (0.6 m) the nearest point is a leg's, beside the body's centre; ``add_centre_bearings``
    gives rows made without the centres the same ones."""
    from lasertherm.sim.smoke import add_centre_bearings, scenario_persons

    rig = default_rig(laser_height=0.6)
    s = simulate_smoke(rig, "light", scenario="walk", seed=0, duration_s=0.3)
    rows = [r for r in s.truth_rows if r["standing_ranges_m"]]
    assert rows
    for row in rows:
        (b,), (c,) = row["standing_bearings_deg"], row["standing_centre_bearings_deg"]
        (r,) = row["standing_ranges_m"]
        # legs 0.075-0.12 m beside the axis: the nearest point is a leg's, 2-8 deg off the centre at ~1 m
        assert 2.0 < abs(b - c) < np.degrees(np.arctan2(0.125, r))
    old = [{k: v for k, v in row.items() if k != "standing_centre_bearings_deg"} for row in s.truth_rows]
    add_centre_bearings(rig, old, scenario_persons("walk", 0)[0])
    for a, b in zip(old, s.truth_rows, strict=True):
        assert a["standing_centre_bearings_deg"] == pytest.approx(b["standing_centre_bearings_deg"], abs=1e-9)
