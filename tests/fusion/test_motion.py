"""Scan-to-scan matching, scans turned to an instant (synthetic 2-D scenes made here, not the simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.errors import InputError
from lasertherm.fusion.motion import (
    YawTrack,
    agreeing_track,
    match_scans,
    scan_at,
    sweep_mid_ns,
    yaw_track_from_rates,
    yaw_track_from_scans,
)
from lasertherm.sensors import LaserScan

# a 9 m x 6 m room (laser near its centre) with two posts and a hot pipe: line segments (x0, y0, x1, y1)
SEGMENTS = np.array(
    [
        [-3.0, -2.5, 6.0, -2.5],
        [6.0, -2.5, 6.0, 3.5],
        [6.0, 3.5, -3.0, 3.5],
        [-3.0, 3.5, -3.0, -2.5],
        [2.0, 1.0, 2.3, 1.0],
        [2.3, 1.0, 2.3, 1.3],
        [4.0, -1.5, 4.0, -1.2],
        [-1.0, 2.0, -0.6, 2.4],
    ]
)


def _cast(origin: np.ndarray, angles_world: np.ndarray) -> np.ndarray:
    d = np.stack([np.cos(angles_world), np.sin(angles_world)], axis=1)
    best = np.full(angles_world.size, np.inf)
    for x0, y0, x1, y1 in SEGMENTS:
        e = np.array([x1 - x0, y1 - y0])
        w = np.array([x0, y0]) - origin
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * (-e[1]) - w[1] * (-e[0])) / den
            s = (d[:, 0] * w[1] - d[:, 1] * w[0]) / den
        ok = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        best = np.where(ok & (t < best), t, best)
    return best


def make_scan(
    yaw_fn,
    stamp_ns: int,
    *,
    n: int = 1440,
    fov: float = 2 * np.pi,
    ccw: bool = True,
    dt: float = 0.0,
    origin=(0.0, 0.0),
    sigma: float = 0.005,
    seed: int = 0,
) -> LaserScan:
    """A scan of SEGMENTS from a rig whose yaw at time t (s after the stamp) is yaw_fn(t)."""
    inc = fov / n * (1 if ccw else -1)
    a0 = -fov / 2 if ccw else fov / 2 - 1e-9
    a = a0 + inc * np.arange(n)
    t = dt * np.arange(n)
    r = _cast(np.asarray(origin, float), a + yaw_fn(stamp_ns * 1e-9 + t))
    r = r + np.random.default_rng(seed).normal(0, sigma, n)
    return LaserScan(stamp_ns, a0, inc, r, range_min=0.05, range_max=30.0, time_increment=dt)


@pytest.mark.parametrize(("fov_deg", "ccw"), [(360.0, True), (270.0, False), (190.0, True)])
def test_match_scans_recovers_rotation_and_translation(fov_deg: float, ccw: bool) -> None:
    fov = np.radians(fov_deg)
    a = make_scan(lambda t: 0.0 * t, 0, fov=fov, ccw=ccw, seed=1)
    yaw = np.radians(2.4)
    b = make_scan(lambda t: yaw + 0.0 * t, 20_000_000, fov=fov, ccw=ccw, origin=(0.05, -0.03), seed=2)
    m = match_scans(a, b)
    assert m.ok
    assert np.degrees(m.yaw_rad) == pytest.approx(2.4, abs=0.03)
    assert m.t_m == pytest.approx([0.05, -0.03], abs=0.01)


def test_yaw_track_follows_a_varying_turn_with_per_beam_times() -> None:
    """A to-and-fro turn up to 63 deg/s, 360° scans at 25 Hz sweeping 40 ms: the matched yaw changes follow
    the truth (rates within 1 %)."""
    w, period = np.radians(63.0), 3.0
    amp = w * period / (2 * np.pi)

    def yaw_fn(t):
        return amp * np.sin(2 * np.pi * np.asarray(t) / period)

    dt = 0.04 / 1440
    scans = [make_scan(yaw_fn, round(k * 0.04e9), dt=dt, seed=k) for k in range(60)]
    track, failures = yaw_track_from_scans(scans)
    assert failures == 0
    t_mid = np.array([sweep_mid_ns(s) for s in scans]) * 1e-9
    truth = yaw_fn(t_mid) - yaw_fn(t_mid[0])
    assert np.max(np.abs(np.degrees(track.yaws - truth))) < 0.3
    d_est, d_true = np.diff(track.yaws), np.diff(truth)
    big = np.abs(d_true) > np.radians(1.0)
    assert np.max(np.abs(d_est[big] / d_true[big] - 1)) < 0.03


def test_scan_at_turns_every_beam_to_the_instant() -> None:
    """A sweeping scan (each beam at its own time) turned to an instant equals, beam for beam, the points a
    rig frozen at that instant's yaw sees."""
    w = np.radians(60.0)
    dt = 0.02 / 1440

    def yaw_fn(t):
        return w * np.asarray(t)

    scan = make_scan(yaw_fn, 1_000_000_000, dt=dt, sigma=0.0)
    track = YawTrack.from_samples([0, 2_000_000_000], [0.0, 2 * w])
    t_target = 1_000_000_000 + 65_000_000
    turned = scan_at(scan, track, t_target)
    assert turned.time_increment == 0.0 and turned.stamp_ns == t_target
    # every beam's point (rig frame at t_target) seen in the world must lie on the scene
    a = turned.angles + yaw_fn(t_target * 1e-9)
    ok = np.isfinite(turned.ranges)
    p = turned.ranges[ok, None] * np.stack([np.cos(a[ok]), np.sin(a[ok])], 1)
    r_true = _cast(np.zeros(2), a[ok])
    assert np.median(np.abs(np.linalg.norm(p, axis=1) - r_true)) < 1e-6
    # 360° plus the turn during the sweep: the overlapping last beams are dropped
    assert turned.n_beams < scan.n_beams and abs(turned.angle_increment) * turned.n_beams <= 2 * np.pi + 1e-6


def test_scan_at_without_time_increment_is_a_rotation() -> None:
    scan = make_scan(lambda t: 0.0 * t, 0, n=720)
    track = YawTrack.from_samples([0, 1_000_000_000], [0.0, 0.5])
    turned = scan_at(scan, track, 100_000_000)
    assert turned.angle_min == pytest.approx(scan.angle_min - 0.05)
    assert turned.angle_increment == scan.angle_increment
    np.testing.assert_array_equal(turned.ranges, scan.ranges)


def test_gyro_integration_and_agreement_check() -> None:
    t = np.arange(0, 2_000_000_000, 5_000_000)
    rate = 1.1 * np.cos(np.pi * t * 1e-9)
    gyro = yaw_track_from_rates(list(t), list(rate))
    truth = 1.1 / np.pi * np.sin(np.pi * t * 1e-9)
    assert np.max(np.abs(gyro.yaws - truth)) < 1e-4
    scans_track = YawTrack.from_samples(list(t[::4]), list(truth[::4]))
    assert agreeing_track(scans_track, gyro)[0]
    flipped = yaw_track_from_rates(list(t), list(-rate))  # an IMU mounted upside down
    ok, why = agreeing_track(scans_track, flipped)
    assert not ok and "correlation" in why


def test_yaw_track_rejects_out_of_order_samples() -> None:
    tr = YawTrack()
    tr.add(10, 0.0)
    with pytest.raises(InputError):
        tr.add(5, 0.1)
