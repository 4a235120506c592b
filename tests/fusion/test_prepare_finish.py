"""FusionPipeline.prepare / finish: preparing is independent of the tracks, so frames prepared ahead, out of
order (as the frame worker and the pass do, lasertherm.api.frame_worker) and finished in order give what
process() gives frame by frame.

Simulated data: lasertherm.sim.smoke sessions (a person walking in medium and dense smoke, where the
tracks, the frame history and the held range decide ranges) and clear air of tests/fusion/fusion_scenes.py.
"""

from __future__ import annotations

import json
import pickle

import pytest

from lasertherm.fusion.pairing import pair_nearest
from lasertherm.fusion.pipeline import FusionPipeline


def _records(results: list) -> list[str]:  # type: ignore[type-arg]
    return [json.dumps(r.to_json_dict()) for r in results]


@pytest.mark.parametrize("density", ["light", "medium", "dense"])
def test_prepared_ahead_and_out_of_order_then_finished_in_order_is_process(density: str) -> None:
    from lasertherm.sim import default_rig
    from lasertherm.sim.sessions import PersonPath
    from lasertherm.sim.smoke import simulate_smoke

    paths = [
        PersonPath(((1.4, -6.0), (1.8, 4.0)), speed=0.8),
        PersonPath(((4.5, 3.0), (3.5, -3.0)), speed=1.0),
    ]
    s = simulate_smoke(default_rig(), density, paths=paths, seed=3, duration_s=2.0)
    pairs = list(pair_nearest(s.scans, s.thermal, 15_000_000))
    assert len(pairs) >= 18

    def context(scan):  # type: ignore[no-untyped-def]  # the frame's other scans: those within 50 ms
        return [c for c in s.scans if c is not scan and abs(c.stamp_ns - scan.stamp_ns) <= 50_000_000]

    one = FusionPipeline(s.rig.thermal, s.rig.T_camera_laser)
    reference = [one.process(scan, frame, context(scan)) for scan, frame in pairs]
    two = FusionPipeline(s.rig.thermal, s.rig.T_camera_laser)
    jobs = [(*two.frame_scans(scan, context(scan)), frame) for scan, frame in pairs]
    # half finished, then the rest all prepared first, last frame first (the extreme of preparing ahead),
    # then finished in order
    half = len(jobs) // 2
    results = [two.finish(two.prepare(scan, frame, ctx, canonical=True)) for scan, ctx, frame in jobs[:half]]
    tracks = pickle.dumps(two.tracker)
    preps = [two.prepare(scan, frame, ctx, canonical=True) for scan, ctx, frame in reversed(jobs[half:])]
    assert pickle.dumps(two.tracker) == tracks  # preparing left the tracks (and their frame history) alone
    results += [two.finish(p) for p in reversed(preps)]
    assert _records(results) == _records(reference)
    ranged = sum(p.range_m is not None for r in reference for p in r.persons)
    assert ranged >= 10  # the tracks' part had ranges to decide
    assert sum(r.smoke_detected for r in reference) >= len(reference) // 2
