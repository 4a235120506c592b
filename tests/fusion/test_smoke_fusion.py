"""Fusion in smoke: persons from the thermal image, ranges only from solid surfaces (simulated data: the
synthetic rig of fusion_scenes.py with smoke echoes drawn here, and short lasertherm.sim.smoke sessions)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.hottest import hottest_target
from lasertherm.fusion.pairing import pair_nearest
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.projection import ProjectedBeams
from lasertherm.fusion.surface import smoke_fraction, solid_surface
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan


def _smoky(scan: LaserScan, rng: np.random.Generator, visibility: float, keep: float) -> LaserScan:
    """Replace beams by exponential smoke echoes (mean ``visibility``) or no return; ``keep`` of the beams
    that have no smoke echo in front of their surface still return it."""
    r = scan.ranges.copy()
    d = rng.exponential(visibility, r.size)
    smoke = d < r
    r = np.where(smoke, d, np.where(rng.random(r.size) < keep, r, np.inf))
    r = np.where(r < scan.range_min, np.inf, r)
    return LaserScan(scan.stamp_ns, scan.angle_min, scan.angle_increment, r, range_min=0.05, range_max=30.0)


def test_solid_surface_finds_a_body_through_smoke_and_nothing_in_pure_smoke() -> None:
    rng = np.random.default_rng(3)
    scene = Scene(wall_x=8.0, persons=[(2.2, 0.0, 0.2)])
    truth = person_truth(2.2, 0.0, 0.2)
    half = np.arcsin(0.2 / 2.2)
    hits = 0
    for _ in range(20):
        scan = _smoky(make_scan(scene, rng), rng, visibility=2.0, keep=0.9)
        surf = solid_surface(scan, -half, half)
        if surf is not None:
            hits += 1
            assert surf.range_m == pytest.approx(truth, abs=0.05)  # never a smoke echo
    assert hits >= 15
    # the same smoke without a body: echoes scattered in range, piling up now and then, never a surface
    empty = Scene(wall_x=25.0)
    for _ in range(30):
        scan = _smoky(make_scan(empty, rng), rng, visibility=1.5, keep=0.0)
        assert solid_surface(scan, -half, half) is None


def test_smoke_fraction_clear_and_smoky(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    rng = np.random.default_rng(4)
    scene = Scene(wall_x=6.0, persons=[(3.0, 0.2, 0.2)])
    pipe = FusionPipeline(camera, T_camera_laser)
    clear = make_scan(scene, rng)
    idx = pipe.projector.project(clear, None).index
    assert smoke_fraction(clear, idx) < 0.01
    assert smoke_fraction(_smoky(clear, rng, 4.0, 0.9), idx) > 0.4


def test_hottest_range_only_from_a_solid_run() -> None:
    """A smoke echo in front of the hot object inherits its pixel: the paper's rule reports it, the
    solid-surface rule reports the object's run."""
    n = 3600
    r = np.full(n, 6.0)
    r[1795:1805] = 4.0  # a hot object, ten beams wide
    r[1800] = 0.8  # a smoke echo on it
    scan = LaserScan(0, -np.pi, 2 * np.pi / n, r, range_min=0.05, range_max=30.0)
    idx = np.arange(1780, 1820)
    a = scan.angles[idx]
    rr = r[idx]
    temps = np.full(idx.size, 20.0, np.float32)
    temps[15:25] = 55.0
    p = np.stack([rr * np.cos(a), rr * np.sin(a), np.zeros(idx.size)], axis=1)
    beams = ProjectedBeams(idx, a, rr, p, np.zeros((idx.size, 2)), temps)
    paper = hottest_target(beams, 3.0)
    assert paper is not None and paper.range_m == pytest.approx(0.8)
    solid = hottest_target(beams, 3.0, scan)
    assert solid is not None and solid.range_m == pytest.approx(4.0, abs=0.01)
    # all echoes on it smoke: no range, but still a temperature and a bearing
    r2 = r.copy()
    r2[1795:1805] = np.linspace(0.5, 3.0, 10)[::-1] * np.array([1, -1] * 5) % 3.1 + 0.3
    scan2 = LaserScan(0, -np.pi, 2 * np.pi / n, r2, range_min=0.05, range_max=30.0)
    rr2 = r2[idx]
    p2 = np.stack([rr2 * np.cos(a), rr2 * np.sin(a), np.zeros(idx.size)], axis=1)
    beams2 = ProjectedBeams(idx, a, rr2, p2, np.zeros((idx.size, 2)), temps)
    none = hottest_target(beams2, 3.0, scan2)
    assert none is not None and none.range_m is None and none.temperature_c == pytest.approx(55.0)
    assert none.to_json_dict()["range_source"] == "none"


def test_person_below_the_scan_plane_has_a_bearing_and_no_range(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """A warm body low in the image (lying on the floor): the beams in its extent hit the wall behind, which
    lands on cold pixels: bearing and extent from the image, range null."""
    rng = np.random.default_rng(5)
    scene = Scene(wall_x=5.0)
    scan = make_scan(scene, rng)
    img = np.array(make_thermal(scene, camera, T_camera_laser, rng).temperature_c)
    img[230:262, 120:220] = 31.0  # below the scan line (row ~ 150 for a wall at 5 m)
    pipe = FusionPipeline(camera, T_camera_laser)
    res = pipe.process(scan, img)
    assert len(res.persons) == 1
    p = res.persons[0]
    assert p.range_m is None and p.width_m is None
    rec = json.loads(json.dumps(res.to_json_dict()))["persons"][0]
    assert rec["range_m"] is None and rec["range_source"] == "none"
    lo, hi = rec["bearing_extent_deg"]
    # columns 120..220 of a 62° camera centred on column 190.5: bearings about +12° .. -5°
    assert 9.0 < hi < 15.0 and -8.0 < lo < -2.0 and lo < rec["bearing_deg"] < hi


@pytest.mark.parametrize("density", ["medium", "dense"])
def test_simulated_smoke_person_seen_and_no_wrong_range(density: str) -> None:
    from lasertherm.sim import default_rig
    from lasertherm.sim.sessions import PersonPath
    from lasertherm.sim.smoke import simulate_smoke

    path = PersonPath(((1.4, -6.0), (1.8, 4.0)), speed=0.8)
    s = simulate_smoke(default_rig(), density, paths=[path], seed=7, duration_s=1.2)
    pipe = FusionPipeline(s.rig.thermal, s.rig.T_camera_laser)
    truth = {r["stamp_ns"]: r for r in s.truth_rows}
    seen = ranged = 0
    frames = 0
    for scan, frame in pair_nearest(s.scans, s.thermal, 15_000_000):
        res = pipe.process(scan, frame)
        t = truth[scan.stamp_ns]
        frames += 1
        near = [p for p in res.persons if abs(p.bearing_deg - t["nearest_bearing_deg"]) <= 3.0]
        seen += bool(near)
        for p in res.persons:
            if p.range_m is not None:
                assert abs(p.range_m - t["nearest_range_m"]) <= 0.3  # a range is never a smoke echo
                ranged += 1
        assert res.smoke_detected
    assert frames >= 10 and seen == frames
    assert ranged >= frames // 3  # a person 1.4-1.8 m away gets a range in medium and dense smoke


def _coarse(ranges: np.ndarray, stamp_ns: int, inc_deg: float) -> LaserScan:
    n = ranges.size
    inc = np.radians(inc_deg)
    return LaserScan(stamp_ns, -inc * (n // 2), inc, ranges, range_min=0.05, range_max=30.0)


def test_a_body_through_dense_smoke_on_a_coarse_scanner_over_the_frames_scans() -> None:
    """Simulated here: 0.25° scanner, a flat-fronted body 3 m away behind exponential smoke (mean 1.5 m):
    a few echoes per scan, holes of several beams; the frame's three scans together give its range."""
    rng = np.random.default_rng(11)
    n, inc = 121, 0.25
    a = np.radians(inc) * (np.arange(n) - n // 2)
    body = np.abs(a) <= 0.2 / 3.0
    clear = np.where(body, 3.0 + 0.5 * 3.0 * a**2, 8.0)
    hits = 0
    for trial in range(10):
        scans = []
        for k in range(3):
            d = rng.exponential(1.5, n)
            r = np.where(d < clear, np.where(rng.random(n) < 0.8, d, np.inf), clear + rng.normal(0, 0.01, n))
            scans.append(_coarse(r, 1_000_000_000 * trial + 40_000_000 * k, inc))
        surf = solid_surface(scans[1], -0.066, 0.066, context=scans)
        if surf is not None:
            hits += 1
            assert surf.range_m == pytest.approx(3.0, abs=0.1)
    assert hits >= 5


def test_a_pile_up_in_front_of_the_body_and_chance_clusters_give_no_range() -> None:
    """Simulated here: (1) a sheet of smoke echoes at 1.5 m (60 % of the beams, 2 cm thick) in front of a
    body at 5 m — beams pass it, so it is no body (opacity); (2) dense smoke alone over five scans: chance
    clusters of echoes at one range hold no more echoes than smoke gives there. The checks as the pipeline
    applies them in a smoky frame (``check_all``)."""
    smoky = SurfaceConfig(check_all=True)
    rng = np.random.default_rng(12)
    n, inc = 41, 0.25
    for trial in range(20):
        scans = []
        for k in range(3):
            sheet = rng.random(n) < 0.6
            r = np.where(sheet, 1.5 + rng.normal(0, 0.02, n), 5.0 + rng.normal(0, 0.01, n))
            scans.append(_coarse(r, 40_000_000 * k, inc))
        surf = solid_surface(scans[1], -0.04, 0.04, smoky, context=scans)
        assert surf is None or surf.range_m == pytest.approx(5.0, abs=0.1), trial
    for trial in range(20):
        scans = []
        for k in range(5):
            d = rng.exponential(1.5, 109)
            r = np.where(rng.random(109) < 0.8, d, np.inf)
            scans.append(_coarse(r, 1_000_000_000 * trial + 25_000_000 * k, inc))
        assert solid_surface(scans[2], -0.12, 0.12, smoky, context=scans) is None, trial
