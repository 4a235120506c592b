"""Scans that start anywhere: the same fusion whatever the first beam's angle and direction (synthetic)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth, rig_camera, rig_extrinsics

from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.scan_angles import canonical_scan
from lasertherm.sensors import LaserScan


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


@pytest.mark.parametrize("form", ["from 0", "from 90", "clockwise"])
def test_the_fusion_is_the_same_whatever_the_first_beam(form: str) -> None:
    """Before scan_angles, a 0 … 2π scan split the person straight ahead at the array's ends."""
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
    assert len(a.persons) == len(b.persons) == 2
    for pa, pb in zip(a.persons, b.persons, strict=True):
        assert pb.range_m == pytest.approx(pa.range_m, abs=1e-9)
        assert pb.bearing_deg == pytest.approx(pa.bearing_deg, abs=1e-6)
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
