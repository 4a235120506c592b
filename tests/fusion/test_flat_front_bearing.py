"""A near body's flat front gives its range, and its bearing from the image (simulated data made here:
tests/fusion/fusion_scenes.py's wall and cylinder bodies, a 1° scanner with 1.5 cm range noise).

At 0.6–0.9 m a broad body's front spans 25–35° of a 1° scanner and is flat against the range noise: the
parabola's vertex fell anywhere within a quarter of the span of its middle, 3–5° off the body
(benchmarks/smoke_scenes.py ``near``, 1° 10 Hz, seen 90.1 % in dense smoke)."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scenes import Scene, _ray_hits_2d, make_thermal, rig_camera, rig_extrinsics

from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.sensors import LaserScan


def _scan(scene: Scene, rng: np.random.Generator, n: int = 360, sigma: float = 0.015) -> LaserScan:
    inc = 2 * np.pi / n
    a = -np.pi + inc * np.arange(n)
    r, _ = _ray_hits_2d(np.zeros(2), np.stack([np.cos(a), np.sin(a)], axis=1), scene)
    r = r + rng.normal(0.0, sigma, r.size)
    return LaserScan(0, -np.pi, inc, np.where(np.isfinite(r), r, np.inf), range_min=0.05, range_max=30.0)


@pytest.mark.parametrize(("dist_m", "bearing_deg"), [(0.95, -4.0), (1.1, 3.0), (1.2, 0.0)])
def test_a_near_flat_front_is_reported_at_the_bodys_bearing(dist_m: float, bearing_deg: float) -> None:
    radius = 0.4  # a broad, flat front (a body in a bulky jacket, seen from 0.55-0.8 m)
    b = np.radians(bearing_deg)
    scene = Scene(wall_x=6.0, persons=[(dist_m * np.cos(b), dist_m * np.sin(b), radius)])
    rng = np.random.default_rng(7)
    frame = make_thermal(scene, rig_camera(), rig_extrinsics(), rng)
    off = []
    for _ in range(30):
        pipe = FusionPipeline(rig_camera(), rig_extrinsics())
        res = pipe.process(_scan(scene, rng), frame)
        ranged = [p for p in res.persons if p.range_m is not None]
        assert len(ranged) == 1
        assert ranged[0].range_m == pytest.approx(dist_m - radius, abs=0.03)
        off.append(abs(ranged[0].bearing_deg - bearing_deg))
    # the nearest point of a cylinder is on the line to its axis: at the body's bearing
    assert max(off) < 2.0, sorted(off)[-5:]
