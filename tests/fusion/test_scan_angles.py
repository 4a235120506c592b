"""Scans that start anywhere: the same fusion whatever the first beam's angle and direction (synthetic)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth, rig_camera, rig_extrinsics

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.scan_angles import beam_steps, canonical_scan, is_full_turn
from lasertherm.fusion.surface import link_gap_beams, runs_on_surfaces
from lasertherm.sensors import LaserScan


def _f32(x: float) -> float:
    return float(np.float32(x))


def stored(scan: LaserScan) -> LaserScan:
    """``scan`` as a ``sensor_msgs/LaserScan`` in a bag holds it: angles and ranges in float32."""
    return dataclasses.replace(
        scan,
        angle_min=_f32(scan.angle_min),
        angle_increment=_f32(scan.angle_increment),
        ranges=scan.ranges.astype(np.float32).astype(np.float64),
    )


def _as(scan: LaserScan, form: str) -> LaserScan:
    """``scan`` (angles -π … π, counter-clockwise) recorded another way, the same beams."""
    n, inc = scan.n_beams, scan.angle_increment
    a = scan.angle_min + inc * np.arange(n)
    if form == "from 0":  # the beam straight ahead first, angles 0 … 2π
        k = int(np.argmin(np.abs(a)))
        return dataclasses.replace(scan, angle_min=float(a[k] % (2 * np.pi)), ranges=np.roll(scan.ranges, -k))
    if form == "from 90":  # the first beam to the left, angles 90° … 450°
        k = int(np.argmin(np.abs(a - np.pi / 2)))
        return dataclasses.replace(scan, angle_min=float(a[k]), ranges=np.roll(scan.ranges, -k))
    if form == "clockwise":  # from π down to -π
        return dataclasses.replace(
            scan, angle_min=float(a[-1]), angle_increment=-inc, ranges=scan.ranges[::-1]
        )
    if form == "shifted a turn":  # -π … π given as π … 3π
        return dataclasses.replace(scan, angle_min=scan.angle_min + 2 * np.pi)
    if form.endswith(", float32"):  # read from a bag
        return stored(_as(scan, form.removesuffix(", float32")))
    raise AssertionError(form)


def _beams(scan: LaserScan) -> set[tuple[float, float]]:
    a = np.round(np.mod(scan.angles + np.pi, 2 * np.pi) - np.pi, 9)
    r = np.where(np.isfinite(scan.ranges), scan.ranges, -1.0)
    return set(zip(a.tolist(), r.tolist(), strict=True))


@pytest.mark.parametrize("form", ["from 0", "from 90", "clockwise", "shifted a turn"])
def test_canonical_scan_has_the_same_beams_in_the_image_branch(form: str) -> None:
    scan = make_scan(Scene(wall_x=5.0, persons=[(2.5, 0.0, 0.2)]), np.random.default_rng(1))
    other = _as(scan, form)
    canon = canonical_scan(other)
    assert _beams(canon) == _beams(scan)
    lo, hi = sorted((canon.angles[0], canon.angles[-1]))
    assert lo >= -np.pi - 1e-9 and hi < np.pi + 1e-9
    assert canon.stamp_ns == scan.stamp_ns


def test_a_scan_covering_the_view_is_left_as_it_is() -> None:
    scan = make_scan(Scene(wall_x=5.0), np.random.default_rng(2))
    assert canonical_scan(scan) is scan
    assert canonical_scan(_as(scan, "clockwise")).angle_min == pytest.approx(np.pi - scan.angle_increment)
    inc = math.radians(0.25)  # a 270° scanner, -135° … 135°
    part = LaserScan(0, math.radians(-135), inc, np.ones(1081), range_min=0.05, range_max=30.0)
    assert canonical_scan(part) is part
    # the same scanner given as 225° … 495°: shifted a turn
    assert canonical_scan(dataclasses.replace(part, angle_min=math.radians(225))).angle_min == pytest.approx(
        math.radians(-135)
    )


@pytest.mark.parametrize("form", ["from 0", "from 90", "clockwise", "from 0, float32", "clockwise, float32"])
def test_the_fusion_is_the_same_whatever_the_first_beam(form: str) -> None:
    """Before scan_angles, a 0 … 2π scan split the person straight ahead at the array's ends. From a bag
    (float32 angles) a 0 … 2π turn was not a full turn (1e-9 tolerance) and was split the same way."""
    cam, T = rig_camera(), rig_extrinsics()
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.05, 0.2), (3.2, -0.9, 0.2)], radiator=(-1.3, -0.7, 0.1))
    rng = np.random.default_rng(3)
    temps = make_thermal(scene, cam, T, rng).temperature_c
    scans = [make_scan(scene, rng, stamp_ns=k * 20_000_000) for k in range(6)]
    got = []
    for recorded in (scans, [_as(s, form) for s in scans]):
        pipe = FusionPipeline(cam, T)
        for s in recorded:
            res = pipe.process(s, temps, context=recorded)
        got.append(res)
    a, b = got
    # float32: ranges rounded by up to 2.4e-7 m (at 4 m), angles by up to 2.4e-7 rad (1.4e-5°)
    r_tol, b_tol = (1e-6, 1e-4) if form.endswith("float32") else (1e-9, 1e-6)
    assert len(a.persons) == len(b.persons) == 2
    for pa, pb in zip(a.persons, b.persons, strict=True):
        assert pb.range_m == pytest.approx(pa.range_m, abs=r_tol)
        assert pb.bearing_deg == pytest.approx(pa.bearing_deg, abs=b_tol)
    assert a.persons[0].range_m == pytest.approx(person_truth(2.5, 0.05, 0.2), abs=0.02)
    assert b.hottest is not None and a.hottest is not None
    assert b.hottest.temperature_c == pytest.approx(a.hottest.temperature_c)


def test_a_range_at_range_max_is_no_return() -> None:
    """Beams smoke swallowed, written as range_max (30 m) as many drivers and simulators do: no wall at 30 m
    on the person. Before, the person was not reported at all and the hottest object had a range of 30 m."""
    cam, T = rig_camera(), rig_extrinsics()
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.05, 0.2)])
    rng = np.random.default_rng(4)
    temps = make_thermal(scene, cam, T, rng).temperature_c
    scans = []
    for k in range(6):
        s = make_scan(scene, rng, stamp_ns=k * 20_000_000)
        r = np.where(np.abs(s.angles) < np.radians(12), s.range_max, s.ranges)  # every beam near the person
        scans.append(dataclasses.replace(s, ranges=r))
    assert not scans[0].valid[np.abs(scans[0].angles) < np.radians(12)].any()
    pipe = FusionPipeline(cam, T)
    for s in scans:
        res = pipe.process(s, temps, context=scans)
    assert len(res.persons) == 1
    assert res.persons[0].range_m is None and res.persons[0].range_source == "none"
    assert res.hottest is None or res.hottest.range_m is None or res.hottest.range_m < 6.0  # not the 30 m


@pytest.mark.parametrize("n", [360, 720, 1080, 1081, 1147, 1440, 1800, 2000, 3600])
def test_a_full_turn_read_from_a_bag_is_a_full_turn(n: int) -> None:
    """``2π / N`` in float32 is up to 3e-8 (relative) short of it: N beams span less than 2π by that."""
    inc = 2 * np.pi / n
    assert is_full_turn(LaserScan(0, 0.0, _f32(inc), np.ones(n)))
    assert is_full_turn(LaserScan(0, _f32(np.pi), -_f32(inc), np.ones(n)))
    assert not is_full_turn(LaserScan(0, 0.0, _f32(inc), np.ones(n - 1)))
    assert not is_full_turn(LaserScan(0, math.radians(-135), math.radians(0.25), np.ones(1081)))


@pytest.mark.parametrize(
    ("inc_deg", "steps"), [(1.0, 1), (0.5, 2), (0.25, 4), (1 / 3, 3), (0.125, 8), (0.3515625, 3), (2 / 3, 2)]
)
def test_beam_steps_are_the_same_for_a_bags_float32_increment(inc_deg: float, steps: int) -> None:
    """1° spans 4 beams of 0.25° whether the increment is float64's or a bag's float32 (4.00000003 of
    them: 5 by a plain ceiling, the fusion's link gap before beam_steps)."""
    inc = math.radians(inc_deg)
    assert beam_steps(math.radians(1.0), inc) == steps
    assert beam_steps(math.radians(1.0), _f32(inc)) == steps
    assert beam_steps(math.radians(1.0), -_f32(inc)) == steps
    assert beam_steps(0.0, inc) == 0
    assert beam_steps(math.radians(1.0) * 1.001, math.radians(0.25)) == 5
    scan = LaserScan(0, -np.pi, inc, np.ones(round(360 / inc_deg)))
    cfg = SurfaceConfig()
    assert link_gap_beams(stored(scan), 3, cfg) == link_gap_beams(scan, 3, cfg)


@pytest.mark.parametrize("inc_deg", [1.0, 0.5, 0.25])
def test_surface_runs_of_a_bags_scan_are_the_scans_runs(inc_deg: float) -> None:
    """A body 3 m away with 1° of beams (``link_gap_deg``; two beams where 1° is one: ``link_gap_min_beams``)
    lost to smoke in its middle: the step across the hole is one beam more than the link gap, so the run
    breaks, in float64 and float32 alike. Before beam_steps, a bag's float32 increment made the gap one beam
    more and the run bridged the hole."""
    inc = math.radians(inc_deg)
    n, per_deg = round(360 / inc_deg), round(1.0 / inc_deg)
    k = max(per_deg, SurfaceConfig().link_gap_min_beams)  # the beams lost
    body = np.arange(n // 2, n // 2 + 12 * per_deg)  # 12° of bearing
    r = np.full(n, 6.0)
    r[body] = 3.0
    r[body[6 * per_deg] : body[6 * per_deg] + k] = np.inf
    scan = LaserScan(0, -np.pi, inc, r, range_min=0.05, range_max=30.0)
    idx = body[np.isfinite(r[body])]
    want = [run.tolist() for run in runs_on_surfaces(scan, idx)]
    assert len(want) == 2
    assert [run.tolist() for run in runs_on_surfaces(stored(scan), idx)] == want
