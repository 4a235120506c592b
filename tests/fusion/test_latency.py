"""The thermal delay estimate (simulated data: short turning-rig sessions of the project simulator)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from turning_sessions import light_rig, static_session, turning_session

from lasertherm.errors import InputError
from lasertherm.fusion.latency import (
    LatencyConfig,
    LatencyUnobservableError,
    depth_edges,
    estimate_thermal_latency,
)
from lasertherm.fusion.motion import YawTrack
from lasertherm.sensors import LaserScan

# turning_sessions caches its sessions in the process: these tests run on one xdist worker (tests/conftest.py)
pytestmark = pytest.mark.shares("turning_sessions")


def _estimate(s, **kw):
    rig = light_rig()
    return estimate_thermal_latency(rig.thermal, rig.T_camera_laser, s.scans, s.thermal, **kw)


def test_delay_of_a_turning_rig_with_sweeping_scans() -> None:
    """63 deg/s, 65 ms late, per-beam times: within 3 ms, and the truth within 4 sigma + 1 ms."""
    est = _estimate(turning_session())
    assert est.thermal_latency_s == pytest.approx(0.065, abs=0.003)
    assert abs(est.thermal_latency_s - 0.065) <= 4 * est.sigma_s + 0.001
    assert est.peak_turn_deg_s == pytest.approx(63.0, rel=0.1)
    assert est.score.size == est.delays_s.size
    # the score at the truth is far above the score 30 ms off (a sharp peak)
    i_true = int(np.argmin(np.abs(est.delays_s - 0.065)))
    i_off = int(np.argmin(np.abs(est.delays_s - 0.035)))
    assert est.score[i_true] > 2 * est.score[i_off]


def test_delay_with_instantaneous_scans_and_another_latency() -> None:
    est = _estimate(turning_session(turn_deg_s=40.0, latency_s=0.03, sweep=False))
    assert est.thermal_latency_s == pytest.approx(0.03, abs=0.003)


def test_delay_of_a_rig_turning_about_a_point_behind_the_laser() -> None:
    """The robot turns about its centre 35 cm behind the scanner (the laser moves 0.4 m/s sideways): the
    scan matching tracks the translation too."""
    s = turning_session(turn_deg_s=50.0, latency_s=0.08, pivot=(-0.35, 0.0))
    est = _estimate(s)
    assert est.thermal_latency_s == pytest.approx(0.08, abs=0.003)


def test_ignoring_the_sweep_time_shows() -> None:
    """The same sweeping session with time_increment dropped (scans taken as instantaneous) is biased by
    about the time the scanner needs to reach the camera's sector (~10 ms of a 20 ms sweep)."""
    from dataclasses import replace

    s = turning_session()
    rig = light_rig()
    scans = [replace(sc, time_increment=0.0) for sc in s.scans]
    est = estimate_thermal_latency(rig.thermal, rig.T_camera_laser, scans, s.thermal)
    assert abs(est.thermal_latency_s - 0.065) > 0.005


def test_static_recording_is_refused_naming_what_to_record() -> None:
    with pytest.raises(LatencyUnobservableError, match="turning on the spot for 10 s"):
        _estimate(static_session())


def test_given_yaw_track_is_used() -> None:
    """A yaw track from elsewhere (here: the simulator's truth, as odometry would give it)."""
    s = turning_session()
    rows = s.truth_rows
    track = YawTrack.from_samples([r["stamp_ns"] for r in rows], [np.radians(r["yaw_deg"]) for r in rows])
    est = _estimate(s, track=track, yaw_source="given")
    assert est.yaw_source == "given"
    assert est.thermal_latency_s == pytest.approx(0.065, abs=0.003)


def test_depth_edges_include_no_return_and_skip_invalid() -> None:
    r = np.array([3.0, 3.0, 1.0, 1.0, np.inf, np.inf, 2.0, np.nan, 2.0, 2.05])
    scan = LaserScan(0, 0.0, 0.01, r, range_min=0.1, range_max=10.0, time_increment=1e-4)
    a, rng, dt = depth_edges(scan)
    np.testing.assert_allclose(rng, [1.0, 1.0, 2.0])
    np.testing.assert_allclose(a, [0.015, 0.035, 0.055])
    np.testing.assert_allclose(dt, [1.5e-4, 3.5e-4, 5.5e-4])


def test_config_rejects_an_empty_search() -> None:
    with pytest.raises(InputError, match="LOW < HIGH"):
        LatencyConfig(search_s=(0.1, 0.0))
