"""The simulator's turning rig with late thermal stamps (simulated data)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from turning_sessions import light_rig, turning_session

from lasertherm.io.bags import open_bag
from lasertherm.io.sessions import write_session
from lasertherm.sim.turning import TurnProfile, _box_blur_u

# turning_sessions caches its sessions in the process: these tests run on one xdist worker (tests/conftest.py)
pytestmark = pytest.mark.shares("turning_sessions")


def test_frames_are_stamped_late_and_scans_sweep() -> None:
    s = turning_session()
    rig = light_rig()
    frames = s.truth["frames"]
    assert len(frames) == len(s.thermal) > 10
    for f, fr in zip(frames, s.thermal, strict=True):
        assert fr.stamp_ns - f["exposure_ns"] == 65_000_000
    dt = 1.0 / (rig.laser.rate_hz * rig.laser.n_beams)
    assert all(sc.time_increment == pytest.approx(dt) for sc in s.scans)
    assert s.truth["time_increment_s"] == pytest.approx(dt)


def test_truth_follows_the_turn() -> None:
    """The standing person's bearing in the laser frame moves against the rig's yaw, one for one."""
    s = turning_session()
    frames = [f for f in s.truth["frames"] if f["n_persons"] >= 1 and f["nearest_range_m"] > 2.8]
    assert len(frames) >= 4
    yaw = np.array([f["yaw_deg"] for f in frames])
    bearing = np.array([f["nearest_bearing_deg"] for f in frames])
    np.testing.assert_allclose(bearing + yaw, (bearing + yaw)[0], atol=0.05)
    p = TurnProfile(63.0)
    t = np.array([(f["exposure_ns"] - light_rig().stamp0_ns) * 1e-9 for f in s.truth["frames"]])
    np.testing.assert_allclose([f["yaw_deg"] for f in s.truth["frames"]], np.degrees(p.yaw(t)), atol=1e-9)
    assert np.degrees(np.max(np.abs(p.rate(np.linspace(0, 4, 400))))) == pytest.approx(63.0, rel=1e-3)


def test_box_blur_keeps_edges_in_place() -> None:
    img = np.zeros((5, 40))
    img[:, 20:] = 10.0
    out = _box_blur_u(img, 5.0)
    assert out[2, 19] == pytest.approx(10.0 - out[2, 20], abs=1e-9)  # symmetric about the edge
    assert 0 < out[2, 18] < out[2, 19] < out[2, 20] < out[2, 21] < 10.0


def test_bag_keeps_time_increment(tmp_path: Path) -> None:
    s = turning_session()
    files = write_session(s, tmp_path)
    with open_bag(files.bag) as bag:
        scans = list(bag.scans("/scan"))
    assert scans[0].time_increment == pytest.approx(s.scans[0].time_increment, rel=1e-6)
    assert scans[0].scan_time == pytest.approx(0.02, rel=1e-6)
    assert files.truth_csv is not None and files.truth_csv.read_text().startswith("stamp,")
