"""Pairing at the exposure instant, the scan turned (synthetic scans of test_motion's room, not the sim)."""

from __future__ import annotations

import numpy as np
import pytest
from test_motion import make_scan

from lasertherm.errors import InputError
from lasertherm.fusion.exposure import (
    ExposureAligner,
    ExposurePairer,
    NearestScanPairer,
    make_pairer,
    widened_tolerance_ns,
)
from lasertherm.fusion.pairing import Paired, StreamPairer, TimeJump, pair_nearest
from lasertherm.sensors import ThermalFrame

W = np.radians(50.0)


def _yaw(t):
    return W * np.asarray(t)


def _scans(n: int = 30, dt_beam: float = 0.02 / 720) -> list:
    return [make_scan(_yaw, round(k * 0.02e9), n=720, dt=dt_beam, sigma=0.0) for k in range(n)]


def _frames(latency_s: float, n: int = 5) -> list[ThermalFrame]:
    img = np.zeros((4, 4), np.float32)
    return [ThermalFrame(round((0.1 + 0.1 * j + latency_s) * 1e9), img) for j in range(n)]


def test_pairs_as_the_one_pairing_rule_with_the_frame_delay() -> None:
    scans, frames = _scans(), _frames(0.065)
    p = ExposurePairer(15_000_000, 0.065)
    events = []
    stream = sorted(
        [(s.stamp_ns, 0, s) for s in scans] + [(f.stamp_ns, 1, f) for f in frames], key=lambda x: (x[0], x[1])
    )
    for _, kind, item in stream:  # as they arrive: in stamp order
        events += p.add_scan(item) if kind == 0 else p.add_frame(item)
    events += p.flush()
    got = [(e.frame.stamp_ns, e.scan.stamp_ns) for e in events if isinstance(e, Paired) and e.scan]
    ref = pair_nearest(scans, frames, 15_000_000, frame_delay_ns=65_000_000)
    assert [f.stamp_ns for _, f in ref] == [g[0] for g in got] and len(got) == len(frames)
    # the scan of each pair is the rule's scan turned to the exposure instant (stamped with it)
    assert all(t_scan == f_stamp - 65_000_000 for f_stamp, t_scan in got)


def test_turned_scan_sees_the_room_as_at_the_exposure() -> None:
    scans = _scans()
    al = ExposureAligner(0.065)
    for s in scans:
        al.add_scan(s)
    frame_stamp = round(0.3e9) + 65_000_000
    t = al.exposure_ns(frame_stamp)
    nearest = min(scans, key=lambda s: abs(s.stamp_ns - t))
    turned = al.at_exposure(nearest, frame_stamp)
    fresh = make_scan(_yaw, t, n=720, dt=0.0, sigma=0.0)  # an instantaneous scan at the exposure instant
    # compare the turned beams with the room seen at t: same range at the same angle (interpolated)
    a, r = turned.angles, turned.ranges
    ok = np.isfinite(r)
    r_fresh = np.interp(a[ok], fresh.angles, fresh.ranges)
    smooth = np.abs(np.gradient(r_fresh)) < 0.02
    assert np.median(np.abs(r[ok][smooth] - r_fresh[smooth])) < 2e-3


def test_time_jump_resets_and_passes_through() -> None:
    p = make_pairer(15_000_000, 0.0)
    assert isinstance(p, ExposurePairer)
    for s in _scans(10):
        p.add_scan(s)
    ev = p.add_scan(_scans(1)[0])
    assert any(isinstance(e, TimeJump) for e in ev)
    assert isinstance(make_pairer(15_000_000, None), NearestScanPairer)


def test_latency_must_be_below_a_second() -> None:
    with pytest.raises(InputError, match="below 1 s"):
        ExposureAligner(1.5)


def test_slow_scanner_widens_the_tolerance_to_the_scan_period() -> None:
    """A 20 Hz scanner: exposures 22 ms from the nearest scan are beyond a 15 ms tolerance; the turned scan
    is paired anyway (0.55 of the 50 ms period), the plain rule leaves them unpaired."""
    scans = [make_scan(_yaw, round(k * 0.05e9), n=720, sigma=0.0) for k in range(40)]
    frames = [
        ThermalFrame(round((0.122 + 0.1 * j + 0.065) * 1e9), np.zeros((4, 4), np.float32)) for j in range(15)
    ]
    for pairer, expect in ((ExposurePairer(15_000_000, 0.065), len(frames)), (StreamPairer(15_000_000), 0)):
        stream = sorted([(s.stamp_ns, 0, s) for s in scans] + [(f.stamp_ns, 1, f) for f in frames],
                        key=lambda x: (x[0], x[1]))  # fmt: skip
        events = []
        for _, kind, item in stream:
            events += pairer.add_scan(item) if kind == 0 else pairer.add_frame(item)
        events += pairer.flush()
        paired = [e for e in events if isinstance(e, Paired) and e.scan is not None]
        if isinstance(pairer, ExposurePairer):
            assert len(paired) == expect
            assert all(abs(e.scan.stamp_ns - (e.frame.stamp_ns - 65_000_000)) == 0 for e in paired)
        else:
            # the plain rule at the stamps: frames 187 ms after a scan's multiple are 13 ms from one; at the
            # exposure instants (what matters) no scan is within 15 ms
            near = [e for e in paired if abs(e.scan.stamp_ns - (e.frame.stamp_ns - 65_000_000)) <= 15_000_000]
            assert len(near) == expect


def _feed(pairer, scans, frames) -> list:
    """Events of ``pairer`` fed with both streams in stamp order (scans first on a tie), then flushed."""
    stream = sorted([(s.stamp_ns, 0, s) for s in scans] + [(f.stamp_ns, 1, f) for f in frames],
                    key=lambda x: (x[0], x[1]))  # fmt: skip
    events = []
    for _, kind, item in stream:
        events += pairer.add_scan(item) if kind == 0 else pairer.add_frame(item)
    return events + pairer.flush()


def _still(t):
    return 0.0 * np.asarray(t)


@pytest.mark.parametrize(
    ("rate_hz", "phase_ms"), [(10.0, 50.0), (10.0, 16.0), (25.0, 0.0), (25.0, 20.0), (12.5, 37.0)]
)
def test_a_slow_scanner_pairs_every_frame_with_its_nearest_scan(rate_hz: float, phase_ms: float) -> None:
    """10-25 Hz scanners at camera phases where the plain 15 ms rule loses half the frames or all: every
    frame is paired with the scan nearest its stamp; on a still rig that scan is passed as it is."""
    period = 1.0 / rate_hz
    scans = [make_scan(_still, round(k * period * 1e9), n=720, sigma=0.0) for k in range(int(3.0 / period))]
    img = np.zeros((4, 4), np.float32)
    frames = [ThermalFrame(round((0.5 + 0.1 * j + phase_ms * 1e-3) * 1e9), img) for j in range(20)]
    plain = [e for e in _feed(StreamPairer(15_000_000), scans, frames) if isinstance(e, Paired) and e.scan]
    events = _feed(make_pairer(15_000_000, None), scans, frames)
    paired = [e for e in events if isinstance(e, Paired) and e.scan is not None]
    assert len(paired) == len(frames) > len(plain)
    stamps = [s.stamp_ns for s in scans]
    for e in paired:
        best = min(stamps, key=lambda t: (abs(t - e.frame.stamp_ns), t))
        assert e.scan.stamp_ns == best
        assert any(e.scan is s for s in scans)  # untouched: the rig did not turn
    # the plain rule when asked for
    strict = _feed(make_pairer(15_000_000, None, widen=False), scans, frames)
    assert [(e.frame.stamp_ns, e.scan.stamp_ns) for e in strict if isinstance(e, Paired) and e.scan] == [
        (e.frame.stamp_ns, e.scan.stamp_ns) for e in plain
    ]


def test_a_fast_scanner_pairs_exactly_as_the_plain_rule() -> None:
    """A 50 Hz scanner with jittered stamps: the same pairs (the same scan objects), frame by frame."""
    rng = np.random.default_rng(3)
    scans = [
        make_scan(_still, round((k * 0.02 + rng.normal(0, 0.002)) * 1e9), n=360, sigma=0.0)
        for k in range(150)
    ]
    scans.sort(key=lambda s: s.stamp_ns)
    img = np.zeros((4, 4), np.float32)
    frames = [ThermalFrame(round((0.1 + j / 27.0 + rng.uniform(0, 0.02)) * 1e9), img) for j in range(70)]
    ref = _feed(StreamPairer(15_000_000, context_ns=50_000_000), scans, frames)
    got = _feed(make_pairer(15_000_000, None, context_ns=50_000_000), scans, frames)
    assert len(got) == len(ref) == len(frames)
    for a, b in zip(got, ref, strict=True):
        assert a.frame is b.frame and a.scan is b.scan
        assert [c.stamp_ns for c in a.context] == [c.stamp_ns for c in b.context]


def test_a_slow_scanner_on_a_turning_rig_pairs_as_it_is_or_turned_with_a_latency() -> None:
    """A 10 Hz scanner on a rig turning at 50 °/s, frames 40 ms after a scan: paired with that scan as it is
    (2° off the frame's room: no ICP turn by default, smoke fools it); ``--thermal-latency 0`` (the
    ExposurePairer) turns it to the frame's stamp."""
    scans = [make_scan(_yaw, round(k * 0.1e9), n=720, dt=0.1 / 720, sigma=0.0) for k in range(30)]
    img = np.zeros((4, 4), np.float32)
    frames = [ThermalFrame(round((0.54 + 0.2 * j) * 1e9), img) for j in range(8)]
    pairer = make_pairer(15_000_000, None)
    assert isinstance(pairer, NearestScanPairer)
    paired = [e for e in _feed(pairer, scans, frames) if isinstance(e, Paired) and e.scan is not None]
    assert len(paired) == len(frames) == pairer.widened_pairs
    assert all(any(e.scan is s for s in scans) for e in paired)
    turned = [
        e for e in _feed(make_pairer(15_000_000, 0.0), scans, frames) if isinstance(e, Paired) and e.scan
    ]
    assert len(turned) == len(frames)
    for e in turned:
        assert e.scan.stamp_ns == e.frame.stamp_ns  # stamped with the frame's (exposure) instant
        fresh = make_scan(_yaw, e.frame.stamp_ns, n=720, dt=0.0, sigma=0.0)
        a, r = e.scan.angles, e.scan.ranges
        ok = np.isfinite(r)
        r_fresh = np.interp(a[ok], fresh.angles, fresh.ranges)
        smooth = np.abs(np.gradient(r_fresh)) < 0.02
        assert np.median(np.abs(r[ok][smooth] - r_fresh[smooth])) < 3e-3


def test_widened_tolerance_follows_the_scan_period() -> None:
    ms = 1_000_000
    assert widened_tolerance_ns(15 * ms, [0, 20 * ms]) == 15 * ms  # too few stamps to tell
    assert widened_tolerance_ns(15 * ms, [0, 20 * ms, 40 * ms, 60 * ms]) == 15 * ms  # 50 Hz
    assert widened_tolerance_ns(15 * ms, [0, 40 * ms, 80 * ms, 120 * ms]) == 22 * ms  # 25 Hz
    assert widened_tolerance_ns(15 * ms, [0, 100 * ms, 200 * ms]) == 55 * ms  # 10 Hz
    assert widened_tolerance_ns(15 * ms, [0, 500 * ms, 1000 * ms]) == 60 * ms  # 2 Hz: at most 60 ms
    assert widened_tolerance_ns(80 * ms, [0, 500 * ms, 1000 * ms]) == 80 * ms  # never below the tolerance


def test_widened_tolerance_is_numpys_median_of_the_periods() -> None:
    # the plain-Python median must give np.median's value for any jittered stamps (odd and even counts)
    rng = np.random.default_rng(7)
    tol = 15_000_000
    for n in range(3, 12):
        for _ in range(40):
            periods = rng.integers(5_000_000, 120_000_000, size=n - 1)
            stamps = np.concatenate([[10**18], 10**18 + np.cumsum(periods)]).tolist()
            period = float(np.median(np.diff(np.asarray(stamps, dtype=np.int64))))
            want = int(min(max(float(tol), 0.55 * period), max(float(tol), 60_000_000)))
            assert widened_tolerance_ns(tol, stamps) == want
