"""The range rule's refinements (simulated data made here): a body cut into image regions by a hot object's
rim, and a property test over a family of smoke draws that a surface's range is almost never a smoke
echo's."""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.fusion.body_regions import body_extent, merge_twins, spans_regions
from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.persons import PersonDetection
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import Surface, solid_surface
from lasertherm.fusion.thermal_persons import ThermalBlob, ThermalPersons
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

INC = np.radians(0.25)


def _scan(ranges: np.ndarray, stamp_ns: int) -> LaserScan:
    n = ranges.size
    return LaserScan(stamp_ns, -INC * (n // 2), INC, ranges, range_min=0.05, range_max=30.0)


def _body(a: np.ndarray, r0: float, radius: float = 0.2) -> np.ndarray:
    """Ranges of a cylinder of ``radius`` whose nearest point is ``r0`` away at bearing 0 (inf off it)."""
    c = r0 + radius
    disc = radius**2 - (c * np.sin(a)) ** 2
    return np.where(disc >= 0, c * np.cos(a) - np.sqrt(np.maximum(disc, 0.0)), np.inf)


def _persons(labels: np.ndarray, rim: np.ndarray, temps: np.ndarray) -> ThermalPersons:
    return ThermalPersons([], labels.astype(np.int32), temps.astype(np.float32), rim)


def _blob(label: int, lo_deg: float, hi_deg: float, bbox: tuple[int, int, int, int]) -> ThermalBlob:
    lo, hi = np.radians(lo_deg), np.radians(hi_deg)
    return ThermalBlob(label, 0.5 * (lo + hi), (lo, hi), 31.0, 20.0, 100, bbox, (-0.2, 0.2))


def test_a_body_cut_by_a_hot_objects_rim_is_one_body(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """Constructed image regions: a person in front of a radiator whose excluded rim cut it into two regions
    (the left torso; the head and the right leg). The beams on the body land on the other region's pixels
    or on the rim: they are on the person; the body is as wide as both regions together; two persons given
    the same surface are one; the body's width counts for a surface whose echoes span the parts."""
    h, w = camera.height, camera.width
    labels = np.zeros((h, w), np.int32)
    labels[120:200, 100:110] = 1  # left torso and leg
    labels[100:118, 108:118] = 2  # head
    labels[160:200, 115:118] = 2  # right leg
    rim = np.zeros((h, w), bool)
    rim[120:160, 110:140] = True  # the radiator's excluded rim over the right torso
    temps = np.full((h, w), 20.0)
    temps[100:200, 100:118] = 31.0
    temps[120:160, 118:140] = 55.0
    found = _persons(labels, rim, temps)
    right = _blob(2, 9.3, 11.0, (108, 100, 117, 199))
    left = _blob(1, 10.5, 11.5, (100, 120, 109, 199))
    pipe = FusionPipeline(camera, T_camera_laser)
    uv = np.array([[107.0, 140.0], [112.0, 140.0], [115.0, 140.0], [130.0, 250.0], [112.0, 180.0]])
    on = pipe._on_person(found, right, uv)
    # the other region, the rim (twice), in band; off the body; warm but neither region nor rim
    assert on.tolist() == [True, True, True, False, False]
    gap = (2 * pipe.config.rim_px + 2) / camera.fx
    assert body_extent(_persons_with(found, [right, left]), right, gap) == pytest.approx(np.radians(2.2))
    # the width of both regions only for a surface that spans them (echoes on the rim or the other region),
    # not for smoke echoes near the rig, which inherit this region's own pixels
    both = _persons_with(found, [right, left])
    inside = np.ones(2, bool)
    assert spans_regions(both, right, np.array([[116.0, 110.0], [112.0, 140.0]]), inside)
    assert spans_regions(both, right, np.array([[116.0, 110.0], [107.0, 140.0]]), inside)
    assert not spans_regions(both, right, np.array([[116.0, 110.0], [116.0, 175.0]]), inside)
    alone = _blob(3, 20.0, 21.0, (10, 10, 12, 12))
    assert body_extent(_persons_with(found, [right, alone]), right, gap) == pytest.approx(np.radians(1.7))
    surf = Surface(6.38, np.radians(10.3), np.arange(1840, 1850), 0.6, 0.01, 0.2)
    twin = Surface(6.37, np.radians(10.6), np.arange(1843, 1850), 0.7, 0.01, 0.15)
    other = Surface(4.0, np.radians(10.6), np.arange(1843, 1850), 0.7, 0.01, 0.15)
    kept = merge_twins([(_det(right), surf), (_det(left), twin)])
    assert len(kept) == 1 and kept[0][1] is surf
    ext = kept[0][0].bearing_extent_rad
    assert ext is not None and np.degrees(ext[1]) == pytest.approx(11.5)
    assert len(merge_twins([(_det(right), surf), (_det(left), other)])) == 2  # another range: two persons


def _persons_with(found: ThermalPersons, blobs: list[ThermalBlob]) -> ThermalPersons:
    return ThermalPersons(blobs, found.label_grid, found.temperature_c, found.rim_grid)


def _det(blob: ThermalBlob) -> PersonDetection:
    return PersonDetection(
        None,
        blob.bearing_rad,
        31.0,
        None,
        None,
        -1,
        -1,
        0,
        0,
        float("nan"),
        bearing_extent_rad=blob.extent_rad,
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_wrong_ranges_stay_rare_over_a_family_of_smoke_draws(seed: int) -> None:
    """Property over draws of the smoke (visibility 1.2-12 m, echo probability 0.3-1, echo spread 1-8 cm),
    a pile-up sheet in front of the body in half of them (2-12° wide, 60-80 % of its beams echo, as
    benchmarks/smoke_family.py's), the body 1-6 m away, walking up to 1.5 m/s, 1-5 scans. Without a sheet a
    range from the rule is within 0.3 m of the body's in at least 99 % of the draws that give one, and the
    bodies the smoke leaves most beams of get one. A sheet covering the body's few beams, through which
    smoke caught the beams that passed, is a surface one frame cannot tell from the body (measured: 8 of
    600 draws over ten seeds); the pipeline's checks over frames (a weak surface's range may not jump from
    the track's) are what keep it out of most frames, so here it is bounded, not excluded."""
    rng = np.random.default_rng(100 + seed)
    n = 161
    a = INC * (np.arange(n) - n // 2)
    given = wrong = given_sheet = wrong_sheet = clear_enough = clear_found = 0
    for _ in range(60):
        r0 = float(rng.uniform(1.0, 6.0))
        vis = float(np.exp(rng.uniform(np.log(1.2), np.log(12.0))))
        p_echo, spread = float(rng.uniform(0.3, 1.0)), float(rng.uniform(0.01, 0.08))
        speed = float(rng.uniform(-1.5, 1.5))
        n_scans = int(rng.integers(1, 6))
        # a pile-up sheet: range, echo probability, half-width and centre bearing (rad)
        sheet = (
            (
                float(rng.uniform(0.4, r0 - 0.3)),
                float(rng.uniform(0.6, 0.8)),
                *np.radians(rng.uniform(1, 6, 2)),
            )
            if rng.random() < 0.5
            else None
        )
        scans = []
        for k in range(n_scans):
            dt = 0.02 * (k - n_scans // 2)
            body = _body(a, r0 + speed * dt)
            clear = np.where(np.isfinite(body), body, r0 + 3.0) + rng.normal(0.0, 0.01, n)
            d = rng.exponential(vis, n)
            if sheet is not None:
                hit = (rng.random(n) < sheet[1]) & (np.abs(a - sheet[3]) <= sheet[2])
                d = np.where(hit, np.minimum(d, sheet[0] + rng.normal(0.0, 0.05, n)), d)
            d = d + rng.normal(0.0, spread, n)
            # a smoke echo (or nothing) in front of the surface; the surface's own echo too weak beyond 2 V
            smoke = np.where(rng.random(n) < p_echo, d, np.inf)
            r = np.where(d < clear - 0.03, smoke, np.where(clear < 2.0 * vis, clear, np.inf))
            scans.append(_scan(np.where(r < 0.05, np.inf, r), 1_000_000_000 + round(dt * 1e9)))
        half = float(np.arcsin(0.2 / (r0 + 0.2)))
        main = scans[n_scans // 2]
        surf = solid_surface(main, -half, half, SurfaceConfig(check_all=True), context=scans)
        body_share = float(np.mean(np.abs(main.ranges[np.abs(a) < 0.8 * half] - r0) < 0.1))
        if body_share > 0.7 and sheet is None:
            clear_enough += 1
            clear_found += surf is not None
        if surf is not None and sheet is None:
            given += 1
            wrong += abs(surf.range_m - r0) > 0.3
        elif surf is not None:
            given_sheet += 1
            wrong_sheet += abs(surf.range_m - r0) > 0.3
    assert given >= 15 and given_sheet >= 10
    assert wrong <= 0.01 * given
    assert wrong_sheet <= 0.1 * given_sheet
    assert clear_enough >= 5 and clear_found >= 0.8 * clear_enough
