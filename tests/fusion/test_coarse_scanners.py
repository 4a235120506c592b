"""Scanners coarser than our 0.1° one (1° Hokuyo/SICK-TiM class at 10 Hz, 0.5°): clear air must give ranges
and a clear smoke indicator. Simulated data: the synthetic rig of fusion_scenes.py, its 0.1° scan taken at
every 10th beam (1°) or 5th (0.5°)."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import link_tol_rel, smoke_fraction
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan


def coarse(scan: LaserScan, every: int) -> LaserScan:
    """The 0.1° scan as a scanner of ``every`` times its spacing would see it (every ``every``-th beam)."""
    return LaserScan(
        scan.stamp_ns,
        scan.angle_min,
        scan.angle_increment * every,
        scan.ranges[::every],
        range_min=scan.range_min,
        range_max=scan.range_max,
    )


def _slanted_wall(inc_deg: float, sigma: float, rng: np.random.Generator) -> LaserScan:
    """A straight wall 2 m from the scanner whose normal points 50° to the left: seen at -31…+31° of bearing
    at incidences of 19-81° (12.8 m away at -31°)."""
    a = np.radians(np.arange(-180.0, 180.0, inc_deg))
    phi = np.radians(50.0)
    with np.errstate(divide="ignore"):
        r = 2.0 / np.cos(a - phi)
    r = np.where((r > 0) & (r < 25.0), r + rng.normal(0.0, sigma, a.size), np.inf)
    return LaserScan(0, float(a[0]), np.radians(inc_deg), r, range_min=0.05, range_max=30.0)


def test_link_tolerance_grows_only_for_scanners_coarser_than_0_57_degrees() -> None:
    cfg = SurfaceConfig()
    fine = LaserScan(0, -np.pi, np.radians(0.1), np.full(3600, 5.0))
    half = LaserScan(0, -np.pi, np.radians(0.5), np.full(720, 5.0))
    one = LaserScan(0, -np.pi, np.radians(1.0), np.full(360, 5.0))
    assert link_tol_rel(fine, cfg) == cfg.link_tol_rel
    assert link_tol_rel(half, cfg) == cfg.link_tol_rel
    assert link_tol_rel(one, cfg) == pytest.approx(np.radians(1.0))  # 1.75 % of the range


@pytest.mark.parametrize("inc_deg", [0.5, 1.0])
def test_a_slanted_wall_is_no_smoke_for_a_coarse_scanner(inc_deg: float) -> None:
    """In clear air the indicator stays off: neighbouring beams on a slanted wall differ by more than the
    link tolerance, but lie on a straight line; smoke echoes in front of the same wall turn it on."""
    rng = np.random.default_rng(21)
    scan = _slanted_wall(inc_deg, 0.015, rng)
    view = np.flatnonzero(np.abs(scan.angles) <= np.radians(31.0))
    steps = np.abs(np.diff(scan.ranges[view]))
    assert np.max(steps[np.isfinite(steps)]) > 0.1  # steps beyond the link tolerance on the wall
    assert smoke_fraction(scan, view) < 0.05
    d = rng.exponential(4.0, scan.n_beams)
    smoky = LaserScan(0, scan.angle_min, scan.angle_increment, np.where(d < scan.ranges, d, scan.ranges))
    assert smoke_fraction(smoky, view) > 0.3


@pytest.mark.parametrize(("x", "y"), [(1.5, 0.1), (3.0, -0.4), (5.0, 0.5)])
def test_a_one_degree_scanner_at_10_hz_gives_a_range_in_clear_air(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float, y: float
) -> None:
    """A 1° scanner (2-13 beams on the person here) in clear air: a range in every frame, within 3 cm."""
    rng = np.random.default_rng(22)
    scene = Scene(wall_x=8.0, persons=[(x, y, 0.2)])
    pipe = FusionPipeline(camera, T_camera_laser)
    truth = person_truth(x, y, 0.2)
    for k in range(5):
        stamp = 100_000_000 * k
        scan = coarse(make_scan(scene, rng, sigma=0.015, stamp_ns=stamp), 10)
        res = pipe.process(scan, make_thermal(scene, camera, T_camera_laser, rng, stamp_ns=stamp), [scan])
        assert len(res.persons) == 1
        assert not res.smoke_detected
        assert res.persons[0].range_m == pytest.approx(truth, abs=0.03)
