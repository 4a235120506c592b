"""Person detection on the scan line (simulated data: synthetic scenes of fusion_scenes.py)."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth

from lasertherm.fusion.persons import ClusterVerdict, detect_persons, nearest_point
from lasertherm.fusion.pipeline import FusionConfig, FusionPipeline
from lasertherm.fusion.projection import ProjectedBeams
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan


def test_nearest_point_fit_is_unbiased_where_the_raw_minimum_is_not() -> None:
    rng = np.random.default_rng(7)
    fit_err, raw_err = [], []
    for _ in range(200):
        d, rad = 3.0, 0.2
        a = np.arange(-0.08, 0.08, 2 * np.pi / 3600)
        # exact ranges to a circle of radius rad centred at distance d on bearing 0
        r = d * np.cos(a) - np.sqrt(np.maximum(rad**2 - (d * np.sin(a)) ** 2, 0.0))
        keep = np.abs(d * np.sin(a)) < rad
        r_noisy = r[keep] + rng.normal(0, 0.01, keep.sum())
        est, _ = nearest_point(a[keep], r_noisy, 0.04)
        fit_err.append(est - (d - rad))
        raw_err.append(r_noisy.min() - (d - rad))
    assert abs(np.mean(fit_err)) < 0.002
    assert np.std(fit_err) < 0.006
    assert np.mean(raw_err) < -0.015  # biased short by 2-3 sigma


@pytest.mark.parametrize("dist", [0.6, 1.5, 3.0, 6.0, 10.0])
def test_person_range_and_bearing(camera: CameraModel, T_camera_laser: RigidTransform, dist: float) -> None:
    rng = np.random.default_rng(int(dist * 10))
    pipe = FusionPipeline(camera, T_camera_laser)
    errs = []
    for k in range(4):
        y = (k - 1.5) * 0.08 * dist
        scene = Scene(wall_x=dist + 1.0, persons=[(dist, y, 0.2)])
        res = pipe.process(make_scan(scene, rng), make_thermal(scene, camera, T_camera_laser, rng))
        assert len(res.persons) == 1, [(v.reason, v.extra) for v in res.verdicts]
        p = res.persons[0]
        errs.append(p.range_m - person_truth(dist, y, 0.2))
        bearing = np.arctan2(y, dist)
        assert p.bearing_rad == pytest.approx(bearing, abs=np.radians(0.6))
        assert 30.0 < p.temperature_c < 35.0
        assert 0.25 < p.width_m < 0.45
        assert not p.in_blind_zone
    assert np.max(np.abs(errs)) < 0.02


def _strip_scene(halo_px: float) -> list[float]:
    """Two warm bodies at 2 m with a narrow strip of wall (3 m) between them, the strip reading warm."""
    n = 3600
    inc = 2 * np.pi / n
    r = np.full(n, 3.0)
    r[1750:1790] = 2.0
    r[1810:1850] = 2.0
    scan = LaserScan(0, -np.pi, inc, r, range_max=30.0)
    idx = np.arange(1700, 1900)
    a = scan.angles[idx]
    temps = np.full(idx.size, 20.0, dtype=np.float32)
    temps[(idx >= 1750) & (idx < 1850)] = 33.0  # the wall strip 1790..1809 is painted warm by the bodies
    p = np.stack([r[idx] * np.cos(a), r[idx] * np.sin(a), np.zeros(idx.size)], axis=1)
    beams = ProjectedBeams(idx, a, r[idx], p, np.zeros((idx.size, 2)), temps)
    cfg = FusionConfig(halo_px=halo_px)
    return [round(d.range_m, 1) for d in detect_persons(scan, beams, cfg, px_per_beam=318 * inc)]


def test_halo_on_the_wall_between_bodies_is_not_a_person() -> None:
    assert _strip_scene(halo_px=6.0) == [2.0, 2.0]
    # without halo rejection the warm strip of wall becomes a false person at the wall's range
    assert _strip_scene(halo_px=0.0) == [2.0, 2.0, 3.0]


def test_wide_blur_reports_only_the_body(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    rng = np.random.default_rng(11)
    pipe = FusionPipeline(camera, T_camera_laser)
    scene = Scene(wall_x=2.4, persons=[(2.0, 0.0, 0.2)], t_person=37.0)
    res = pipe.process(make_scan(scene, rng), make_thermal(scene, camera, T_camera_laser, rng, blur_px=3.0))
    assert len(res.persons) == 1
    assert res.persons[0].range_m == pytest.approx(1.8, abs=0.02)


@pytest.mark.parametrize("depth", [0.05, 0.3])
def test_radiator_is_hottest_but_no_person(
    camera: CameraModel, T_camera_laser: RigidTransform, depth: float
) -> None:
    rng = np.random.default_rng(5)
    pipe = FusionPipeline(camera, T_camera_laser)
    for wall in (1.5, 3.0, 6.0):
        scene = Scene(wall_x=wall, radiator=(-0.4, 0.4, depth))
        res = pipe.process(make_scan(scene, rng), make_thermal(scene, camera, T_camera_laser, rng, 2.0))
        assert res.persons == []
        assert res.hottest is not None
        assert res.hottest.temperature_c > 50.0
        assert res.hottest.range_m == pytest.approx(wall - depth, abs=0.05)


def test_person_next_to_radiator(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    rng = np.random.default_rng(9)
    pipe = FusionPipeline(camera, T_camera_laser)
    scene = Scene(wall_x=4.0, persons=[(2.5, -0.6, 0.2)], radiator=(0.0, 0.8, 0.1))
    res = pipe.process(make_scan(scene, rng), make_thermal(scene, camera, T_camera_laser, rng))
    assert len(res.persons) == 1
    assert res.persons[0].range_m == pytest.approx(person_truth(2.5, -0.6, 0.2), abs=0.02)
    assert res.hottest is not None and res.hottest.temperature_c > 50.0  # the paper's rule finds the radiator


def test_two_persons_one_behind_the_other(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    rng = np.random.default_rng(13)
    pipe = FusionPipeline(camera, T_camera_laser)
    scene = Scene(wall_x=7.0, persons=[(2.0, 0.1, 0.2), (4.0, -0.35, 0.2)])
    res = pipe.process(make_scan(scene, rng), make_thermal(scene, camera, T_camera_laser, rng))
    ranges = [p.range_m for p in res.persons]
    assert ranges == pytest.approx([person_truth(2.0, 0.1, 0.2), person_truth(4.0, -0.35, 0.2)], abs=0.03)


def test_cold_scene_and_too_narrow_objects(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    rng = np.random.default_rng(17)
    pipe = FusionPipeline(camera, T_camera_laser)
    cold = Scene(wall_x=3.0, persons=[(2.0, 0.0, 0.2)], t_person=22.0)
    assert pipe.process(make_scan(cold, rng), make_thermal(cold, camera, T_camera_laser, rng)).persons == []
    pole = Scene(wall_x=3.0, persons=[(2.0, 0.0, 0.025)])  # a warm 5 cm pipe
    assert pipe.process(make_scan(pole, rng), make_thermal(pole, camera, T_camera_laser, rng)).persons == []


def test_person_against_a_wall_is_found_by_its_warm_bulge(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """Close to the wall with a jump threshold above the body-wall step: one cluster with the wall (as when
    mixed pixels bridge the step far away)."""
    rng = np.random.default_rng(23)
    pipe = FusionPipeline(camera, T_camera_laser, FusionConfig(jump_abs_m=0.5))
    scene = Scene(wall_x=3.0, persons=[(2.75, 0.2, 0.2)])
    scan = make_scan(scene, rng)
    frame = make_thermal(scene, camera, T_camera_laser, rng)
    res = pipe.process(scan, frame)
    assert len(res.persons) == 1
    # the laser-only detector finds it as a warm run bulging out of the wall cluster
    verdicts: list[ClusterVerdict] = []
    beams = pipe.projector.project(scan, frame.temperature_c)
    detect_persons(scan, beams, pipe.config, camera.fx * abs(scan.angle_increment), verdicts)
    assert [v.reason for v in verdicts if v.accepted] == ["person (warm run)"]
    assert res.persons[0].range_m == pytest.approx(person_truth(2.75, 0.2, 0.2), abs=0.02)


def test_warm_patch_on_a_flat_wall_is_no_person() -> None:
    n = 3600
    inc = 2 * np.pi / n
    r = np.full(n, 3.0)
    scan = LaserScan(0, -np.pi, inc, r, range_max=30.0)
    idx = np.arange(1700, 1900)
    a = scan.angles[idx]
    temps = np.full(idx.size, 20.0, dtype=np.float32)
    temps[80:140] = 32.0  # a warm panel flush with the wall: warm, plausible width, but no bulge
    p = np.stack([r[idx] * np.cos(a), r[idx] * np.sin(a), np.zeros(idx.size)], axis=1)
    beams = ProjectedBeams(idx, a, r[idx], p, np.zeros((idx.size, 2)), temps)
    assert detect_persons(scan, beams, FusionConfig(), px_per_beam=318 * inc) == []
