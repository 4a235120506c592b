"""The speed work's rewrites give the values of the code they replaced, bit for bit (simulated data).

Each test keeps the replaced formula as a reference: the detector's grid maps made from the grid's pixels
only (vs. sliced from the full-resolution maps), a region's box compared on the grid (vs. on the repeated
label image), the nearest point's front window found with numpy (vs. two Python loops), the grown run
(vs. masks and ``np.unique``), the labels without OpenCV's statistics, the clear-air run's nearest point
computed when read (vs. at once), the rim dilated in its box (vs. the whole image)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, rig_extrinsics

from lasertherm.fusion.config import FusionConfig, SurfaceConfig
from lasertherm.fusion.morphology import dilated
from lasertherm.fusion.persons import nearest_point
from lasertherm.fusion.surface import _RunSurface, extend_run, link_tol_rel, solid_surfaces
from lasertherm.fusion.thermal_persons import ThermalPersonDetector
from lasertherm.geometry.camera import CameraModel
from lasertherm.sensors import LaserScan


@pytest.mark.parametrize("size", [(382, 288), (401, 301), (160, 120)])
def test_detector_maps_and_region_boxes_equal_the_full_resolution_ones(size: tuple[int, int]) -> None:
    w, h = size
    cam = CameraModel.from_fov(w, h, np.radians(62.0), np.radians(49.0), D=[-0.1, 0.02, 0.001, 0.0, 0.0])
    T = rig_extrinsics()
    cfg = FusionConfig()
    det = ThermalPersonDetector(cam, T, cfg.band_c, cfg.rim_px, cfg.thermal)
    f = 2 if min(w, h) >= 200 else 1
    shape = (h // f, w // f)
    az, el = det._maps(f, shape)  # made first, from the grid's pixels alone
    ref = ThermalPersonDetector(cam, T, cfg.band_c, cfg.rim_px, cfg.thermal)
    full_az, full_el = ref.azimuth, ref.elevation
    assert (
        az.tobytes()
        == np.ascontiguousarray(full_az[f // 2 :: f, f // 2 :: f][: shape[0], : shape[1]]).tobytes()
    )
    assert (
        el.tobytes()
        == np.ascontiguousarray(full_el[f // 2 :: f, f // 2 :: f][: shape[0], : shape[1]]).tobytes()
    )
    assert det.azimuth.tobytes() == full_az.tobytes()
    scene = Scene(wall_x=6.0, persons=[(2.0, -0.3, 0.2), (3.5, 0.6, 0.2)])
    found = det.detect(make_thermal(scene, cam, T, np.random.default_rng(0)).temperature_c)
    assert found.blobs
    rng = np.random.default_rng(2)
    for blob in found.blobs:
        for _ in range(50):
            v0, u0 = int(rng.integers(-5, h)), int(rng.integers(-5, w))
            v1, u1 = v0 + int(rng.integers(0, 80)), u0 + int(rng.integers(0, 80))
            want = found.label_box(v0, v1, u0, u1) == blob.label
            np.testing.assert_array_equal(found.region_box(blob.label, v0, v1, u0, u1), want)


def _nearest_point_window_loops(s: np.ndarray, i0: int, limit: float) -> tuple[int, int]:
    lo = i0
    while lo > 0 and s[lo - 1] <= limit:
        lo -= 1
    hi = i0
    while hi < s.size - 1 and s[hi + 1] <= limit:
        hi += 1
    return lo, hi


def test_nearest_point_front_window_equals_the_loops() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(5, 200))
        s = 2.0 + rng.normal(0, 0.03, n) + 3.0 * np.linspace(-0.2, 0.2, n) ** 2
        if rng.random() < 0.2:
            s[rng.integers(0, n)] = np.nan
        i0 = int(rng.integers(0, n))
        limit = float(np.nan_to_num(s[i0], nan=2.0)) + float(rng.uniform(0, 0.05))
        outside = ~(s <= limit)
        left, right = np.flatnonzero(outside[:i0]), np.flatnonzero(outside[i0 + 1 :])
        got = (int(left[-1]) + 1 if left.size else 0, i0 + int(right[0]) if right.size else n - 1)
        assert got == _nearest_point_window_loops(s, i0, limit)
    # and the function itself on a body's profile (a value the loops gave before: a sanity anchor)
    a = np.linspace(-0.1, 0.1, 41)
    rng_m, bearing = nearest_point(a, 3.0 + 2.0 * a * a, 0.04)
    assert abs(rng_m - 3.0) < 1e-9 and abs(bearing) < 1e-9


def _extend_run_before(scan: LaserScan, index: np.ndarray, max_extra: int, cfg: SurfaceConfig) -> np.ndarray:
    gap = max(1, int(np.ceil(np.radians(cfg.link_gap_deg) / abs(scan.angle_increment))))
    n = scan.n_beams
    parts = [np.asarray(index, dtype=np.intp)]
    for step in (-1, 1):
        end = int(index[0] if step < 0 else index[-1])
        cand = end + step * np.arange(0, max_extra + 1)
        cand = cand[(cand >= 0) & (cand < n)]
        cand = cand[scan.valid[cand]]
        if cand.size < 2 or cand[0] != end:
            continue
        r = scan.ranges[cand]
        tol = np.maximum(cfg.link_tol_m, link_tol_rel(scan, cfg) * np.minimum(r[1:], r[:-1]))
        brk = (np.abs(np.diff(cand)) > gap) | (np.abs(np.diff(r)) > tol)
        stop = int(np.argmax(brk)) if np.any(brk) else brk.size
        parts.append(cand[1 : stop + 1])
    return np.asarray(np.unique(np.concatenate(parts)), dtype=np.intp)


def test_extend_run_equals_the_masked_unique_version() -> None:
    rng = np.random.default_rng(11)
    cfg = SurfaceConfig()
    scene = Scene(wall_x=4.0, persons=[(2.0, 0.1, 0.2), (3.0, -0.5, 0.25)])
    for k in range(40):
        scan = make_scan(scene, rng)
        ranges = scan.ranges.copy()
        ranges[rng.integers(0, ranges.size, 200)] = np.nan  # dropouts
        scan = LaserScan(
            scan.stamp_ns, scan.angle_min, scan.angle_increment, ranges, range_max=scan.range_max
        )
        for _ in range(10):
            i = int(rng.integers(0, scan.n_beams - 40))
            index = np.flatnonzero(scan.valid[i : i + int(rng.integers(1, 40))]) + i
            if index.size == 0:
                continue
            if k % 4 == 0:  # an index that is not increasing (repeats): the np.unique path
                index = np.concatenate([index, index[:2]])
            extra = int(rng.integers(0, 60))
            want = _extend_run_before(scan, index, extra, cfg)
            got = extend_run(scan, index, extra, cfg)
            np.testing.assert_array_equal(got, want)


def test_clear_air_run_gives_its_nearest_point_when_read() -> None:
    """The clear-air run's surface computes its range and bearing when first read (the pipeline mostly
    replaces them by the grown run's): the nearest point of its echoes, as computed before at once, and the
    same on every read."""
    rng = np.random.default_rng(12)
    cfg = SurfaceConfig()
    scene = Scene(wall_x=6.0, persons=[(2.0, 0.1, 0.2), (3.5, -0.6, 0.25)])
    n_runs = 0
    for _ in range(20):
        scan = make_scan(scene, rng)
        for x, y, _r in scene.persons:
            b = float(np.arctan2(y, x))
            half = 0.12 / np.hypot(x, y)
            found = solid_surfaces(scan, b - half, b + half, cfg)
            assert found, "a person in clear air gives a surface"
            surf = found[0]
            if not isinstance(surf, _RunSurface):
                continue
            n_runs += 1
            want = nearest_point(surf.angle_rad, surf.points_range_m, cfg.front_depth_m)
            assert (surf.range_m, surf.bearing_rad) == want
            assert (surf.range_m, surf.bearing_rad) == want  # read again: the value kept
            assert surf.main_index is surf.index and surf.scans_agreeing == 1
    assert n_runs >= 20, "the clear-air shortcut is taken"


def test_labels_without_statistics_equal_opencvs_with_them() -> None:
    """The detector labels with cv2.connectedComponents and counts areas and boxes itself: the same labels,
    areas and boxes as cv2.connectedComponentsWithStats (random masks of several densities)."""
    rng = np.random.default_rng(12)
    for density in (0.05, 0.3, 0.5, 0.7):
        mask = cv2.dilate((rng.random((144, 191)) < density / 4).astype(np.uint8), np.ones((3, 3), np.uint8))
        n, lab = cv2.connectedComponents(mask, connectivity=8)
        n2, lab2, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        assert n == n2 and np.array_equal(lab, lab2)
        np.testing.assert_array_equal(np.bincount(lab.ravel(), minlength=n), stats[:, cv2.CC_STAT_AREA])
        for L in range(1, n, max(1, n // 20)):
            ys, xs = np.nonzero(lab == L)
            assert (int(xs.min()), int(ys.min())) == (stats[L, cv2.CC_STAT_LEFT], stats[L, cv2.CC_STAT_TOP])
            assert int(xs.max()) - int(xs.min()) + 1 == stats[L, cv2.CC_STAT_WIDTH]
            assert int(ys.max()) - int(ys.min()) + 1 == stats[L, cv2.CC_STAT_HEIGHT]


def test_rim_dilated_in_its_box_equals_the_whole_image_dilation() -> None:
    """The hot objects' rim is dilated only in the box of the hot pixels widened by the radius: the same mask
    as cv2.dilate of the whole image (random masks of several sizes and densities, single pixels)."""
    rng = np.random.default_rng(13)
    for k in range(600):
        h, w = int(rng.integers(1, 60)), int(rng.integers(1, 60))
        mask = (rng.random((h, w)) < rng.choice([0.001, 0.01, 0.1, 0.5])).astype(np.uint8)
        if k % 7 == 0:
            mask[:] = 0
            mask[int(rng.integers(0, h)), int(rng.integers(0, w))] = 1
        for r in (0, 1, 2, 3, 7):
            want = cv2.dilate(mask, np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0 if r > 0 else mask > 0
            np.testing.assert_array_equal(dilated(mask, r), want)
