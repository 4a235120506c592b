"""Acceptance of the fusion on the project simulator's recordings (simulated data: lasertherm.sim).

Static persons at 0.6-10 m (the simulator's body: elliptic torso, clothing 31 °C, skin 34 °C, optical blur,
NETD noise, 8 mm range noise, mixed pixels at depth edges, the 55 °C radiator in view at the far wall):
nearest-person range against the noiseless truth (Bland–Altman bias and 95 % limits of agreement), the
detection rate, and no person where only the radiator is. benchmarks/fusion_accuracy.py runs the same on
long walking sessions.
"""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.fusion.pairing import pair_nearest
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.sim import Session, default_rig
from lasertherm.sim import sessions as sim

DISTANCES = [(0.6, 0.0), (1.0, 12.0), (2.0, -15.0), (3.5, 18.0), (5.0, -8.0), (7.0, 6.0), (10.0, -4.0)]


def _fuse(session: Session) -> list[tuple[dict[str, float], list[float]]]:
    rig = session.rig
    pipe = FusionPipeline(rig.thermal, rig.T_camera_laser)
    truth = {r["stamp_ns"]: r for r in session.truth_rows}
    out = []
    for scan, frame in pair_nearest(session.scans, session.thermal, 15_000_000):
        res = pipe.process(scan, frame)
        out.append((truth[scan.stamp_ns], [p.range_m for p in res.persons]))
    return out


@pytest.fixture(scope="module")
def static_persons() -> list[tuple[dict[str, float], list[float]]]:
    rig = default_rig()
    rows = []
    for k, (d, b) in enumerate(DISTANCES):
        session = sim.simulate_fusion(rig, paths=[sim.PersonPath(((d, b),))], seed=k, duration_s=0.5)
        rows += _fuse(session)
    return rows


def test_nearest_person_range_agrees_with_truth(
    static_persons: list[tuple[dict[str, float], list[float]]],
) -> None:
    diffs = np.array(
        [found[0] - t["nearest_range_m"] for t, found in static_persons if t["n_persons"] and found]
    )
    assert diffs.size >= 30
    bias = float(np.mean(diffs))
    sd = float(np.std(diffs, ddof=1))
    assert abs(bias) <= 0.01
    assert abs(bias - 1.96 * sd) <= 0.03 and abs(bias + 1.96 * sd) <= 0.03
    assert np.max(np.abs(diffs)) < 0.03


def test_person_reported_whenever_in_view(static_persons: list[tuple[dict[str, float], list[float]]]) -> None:
    in_view = [found for t, found in static_persons if t["n_persons"] >= 1]
    assert len(in_view) >= 30
    rate = sum(1 for f in in_view if f) / len(in_view)
    assert rate >= 0.99
    assert all(len(f) == 1 for f in in_view)  # one person in the room: never a second (halo, radiator rim)


def test_radiator_only_gives_no_person() -> None:
    session = sim.simulate_fusion(default_rig(), scenario="radiator_only", seed=3, duration_s=1.0)
    rows = _fuse(session)
    assert len(rows) >= 8
    assert all(found == [] for _, found in rows)
