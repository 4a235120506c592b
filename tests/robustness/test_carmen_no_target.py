"""Real office scans with no calibration target (shared/data/carmen: the Intel lab and ACES logs, 1350
FLASER scans of 180 beams over 180°, room corners, door frames, furniture): the V detection must not take
clutter for the target. Real data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from robust_common import all_finite, camera

from lasertherm.calibration.laser_features import NOMINAL_T_CAMERA_LASER, detect_v
from lasertherm.calibration.target import default_target
from lasertherm.errors import InputError
from lasertherm.io.carmen import read_flaser
from lasertherm.sensors import LaserScan
from realdata import real_data

LOGS = ("intel", "aces")


@pytest.fixture(scope="module")
def carmen_scans() -> dict[str, list[LaserScan]]:
    out = {name: list(read_flaser(real_data(f"carmen/{name}-corrected.log.gz"))) for name in LOGS}
    assert len(out["intel"]) == 910
    assert len(out["aces"]) == 440
    return out


def test_no_target_in_the_camera_view(carmen_scans: dict[str, list[LaserScan]]) -> None:
    """Within the thermal camera's field of view (as the calibration searches), no scan of either log
    yields a V."""
    target, cam = default_target(), camera()
    for name, scans in carmen_scans.items():
        found = [s.stamp_ns for s in scans if detect_v(s, target, cam, NOMINAL_T_CAMERA_LASER) is not None]
        assert found == [], f"{name}: {len(found)} false V detections"


def test_whole_scan_false_positive_rate(carmen_scans: dict[str, list[LaserScan]]) -> None:
    """Searching all 180° of every scan: V-like clutter is rare (measured 2 of 1350 scans) and what is
    found is finite."""
    target = default_target()
    n, hits = 0, 0
    for scans in carmen_scans.values():
        for s in scans:
            n += 1
            obs = detect_v(s, target, None, None)
            if obs is not None:
                hits += 1
                assert all_finite(obs.apex_laser, obs.edge_points_laser, obs.opening_angle)
    assert n == 1350
    assert hits <= 5, f"{hits} of {n} office scans taken for the V target"


def test_carmen_scans_have_no_nan_points(carmen_scans: dict[str, list[LaserScan]]) -> None:
    for scans in carmen_scans.values():
        for s in scans[::50]:
            pts = s.points()
            assert all_finite(pts[s.valid])
            assert np.all(np.isnan(pts[~s.valid, 0]))


@pytest.mark.parametrize(
    "text",
    [
        "FLASER 3 1 2\n",  # fewer ranges than n
        "FLASER -2 1 2 3 4 5 6 7 8 9 10\n",
        "FLASER 2 1 2 0 0 0 0 0 0 nan host 5.0\n",  # NaN stamp
        "FLASER 2 1 2 0 0 0 0 0 0 1e300 host 5.0\n",  # stamp beyond any clock
        "FLASER x\n",
    ],
)
def test_malformed_flaser_lines(tmp_path: Path, text: str) -> None:
    p = tmp_path / "bad.log"
    p.write_text(text)
    with pytest.raises(InputError, match="line 1"):
        list(read_flaser(p))


def test_cut_off_gzip_log(tmp_path: Path) -> None:
    """A download that broke off: the scans before the cut are read, then a one-line InputError."""
    data = real_data("carmen/intel-corrected.log.gz").read_bytes()
    p = tmp_path / "cut.log.gz"
    p.write_bytes(data[:50_000])
    got: list[LaserScan] = []
    with pytest.raises(InputError, match="cut off or damaged after line"):
        got.extend(read_flaser(p))
    assert len(got) > 10
    assert all(s.n_beams == 180 for s in got)
