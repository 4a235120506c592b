"""A person the image's left or right edge cuts (issue 16; family member "camera 382×288 30° (narrow
lens)"): its image extent is no measure of its width, the laser's run past the edge is
(``FusionPipeline._wide_past_edge``). Simulated data: the synthetic rig of fusion_scenes.py with a 30° lens,
smoke drawn here."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth, rig_extrinsics

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.geometry.camera import CameraModel
from lasertherm.sensors import LaserScan, ThermalFrame


def _narrow() -> CameraModel:
    return CameraModel.from_fov(382, 288, np.radians(30.0), np.radians(23.0))


def _smoky(scan: LaserScan, rng: np.random.Generator, mean_m: float = 10.0, from_m: float = 2.2) -> LaserScan:
    """``scan`` with smoke from ``from_m`` on (behind the body: the rule judged here is the width test, not
    the surface rule in smoke): a first echo ``from_m`` plus an exponential with mean ``mean_m``, in front of
    a beam's surface, reported with probability 0.8, else the beam returns nothing. The frame is smoky
    (its smoke indicator on), so every surface must pass the smoke checks and the width test."""
    d = from_m + rng.exponential(mean_m, scan.n_beams)
    hit = d < scan.ranges
    r = np.where(hit, np.where(rng.random(scan.n_beams) < 0.8, d, np.inf), scan.ranges)
    return LaserScan(scan.stamp_ns, scan.angle_min, scan.angle_increment, r, range_min=0.05, range_max=30.0)


def _frame(scene: Scene, camera: CameraModel, seed: int) -> tuple[list[float | None], list[float]]:
    """The reported ranges and bearings (°) of one smoky frame of ``scene`` (three scans)."""
    rng = np.random.default_rng(seed)
    T = rig_extrinsics()
    scans = [_smoky(make_scan(scene, rng, stamp_ns=k * 40_000_000), rng) for k in range(3)]
    img = make_thermal(scene, camera, T, rng, blur_px=1.0, stamp_ns=40_000_000).temperature_c
    pipe = FusionPipeline(camera, T, FusionConfig())
    res = pipe.process(scans[1], ThermalFrame(scans[1].stamp_ns, img), scans)
    assert res.smoke_detected
    return [p.range_m for p in res.persons], [p.bearing_deg for p in res.persons]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("x", "y"), [(1.847, -0.444), (1.847, 0.444)])
def test_a_near_body_the_images_edge_cuts_gets_its_range(seed: int, x: float, y: float) -> None:
    # a body (radius 0.14 m) 1.9 m away at ±13.5°, its nearest point in the 30° view, its outer flank out
    # of it: its image extent (5.5°) is < 0.2 m at its range, which the width test took for smoke near the
    # rig on a far person's pixels (no range before)
    scene = Scene(wall_x=6.0, persons=[(x, y, 0.14)])
    ranges, bearings = _frame(scene, _narrow(), seed)
    truth = person_truth(x, y, 0.14)
    assert len(ranges) == 1, (ranges, bearings)
    assert ranges[0] is not None and abs(ranges[0] - truth) < 0.05, (ranges, truth)


@pytest.mark.parametrize("seed", range(4))
def test_a_body_whose_nearest_point_is_out_of_view_gets_no_range(seed: int) -> None:
    # farther out (its nearest point at -16.5°, out of the view's -15°): only its flank is in the image,
    # the laser's surface is nearest beyond the edge; the image cannot say it is the person's nearest point
    x, y = 1.822, -0.539
    scene = Scene(wall_x=6.0, persons=[(x, y, 0.14)])
    ranges, _bearings = _frame(scene, _narrow(), seed)
    assert all(r is None for r in ranges), ranges
