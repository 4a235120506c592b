"""Pairing at the exposure instant, the scan turned (synthetic scans of test_motion's room, not the sim)."""

from __future__ import annotations

import numpy as np
import pytest
from test_motion import make_scan

from lasertherm.errors import InputError
from lasertherm.fusion.exposure import ExposureAligner, ExposurePairer, make_pairer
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
    assert isinstance(make_pairer(15_000_000, None), StreamPairer)


def test_latency_must_be_below_a_second() -> None:
    with pytest.raises(InputError, match="below 1 s"):
        ExposureAligner(1.5)
