"""sensor_msgs/MultiEchoLaserScan: written by the simulator, read back (ROS 1 and ROS 2) as the echo on a
solid surface (simulated data: a short lasertherm.sim.smoke session)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lasertherm.io.bags import open_bag
from lasertherm.io.sessions import MULTI_ECHO_TOPIC, write_session
from lasertherm.sim import default_rig
from lasertherm.sim.smoke import SmokeSession, simulate_smoke


@pytest.fixture(scope="module")
def session() -> SmokeSession:
    return simulate_smoke(
        default_rig(), "dense", scenario="walk", seed=2, duration_s=0.06, write_multi_echo=True
    )


@pytest.mark.parametrize("fmt", ["bag", "db3"])
def test_multi_echo_round_trip_gives_the_last_echo(session: SmokeSession, tmp_path: Path, fmt: str) -> None:
    files = write_session(session, tmp_path, fmt, name="smoke")
    with open_bag(files.bag) as bag:
        assert bag.topics()[MULTI_ECHO_TOPIC] == "sensor_msgs/msg/MultiEchoLaserScan"
        solid = list(bag.scans(MULTI_ECHO_TOPIC))
    with open_bag(files.bag) as bag:
        first = list(bag.scans("/scan"))
    assert len(solid) == len(session.multi_echo) == len(first) == 4
    for got, multi, fr in zip(solid, session.multi_echo, first, strict=True):
        want = multi.solid_echo().ranges
        assert np.array_equal(np.isfinite(got.ranges), np.isfinite(want))
        ok = np.isfinite(want)
        assert np.allclose(got.ranges[ok], want[ok], atol=1e-6)
        # dense smoke: the first echo is often smoke, the last one the surface behind it
        smoke = np.isfinite(multi.ranges[:, 0]) & np.isfinite(multi.ranges[:, 1])
        assert np.count_nonzero(smoke) > 100
        assert np.all(got.ranges[smoke] > fr.ranges[smoke])
