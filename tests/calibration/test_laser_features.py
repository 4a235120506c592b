"""Laser side of the extrinsic calibration: V detection (simulated scans from tests/calibration/synth_v.py;
real CARMEN office scans from shared/data/carmen for the false-positive check)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synth_v import make_scan, pose_laser_target, small_camera

from lasertherm.calibration.laser_features import (
    LaserFeatureConfig,
    average_scans,
    detect_v,
    fov_mask,
    remove_mixed_pixels,
)
from lasertherm.calibration.target import Target, default_target
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.carmen import read_flaser
from lasertherm.sensors import LaserScan
from realdata import real_data


def _true_features(target: Target, T_laser_target: RigidTransform) -> tuple[np.ndarray, list[np.ndarray]]:
    """Apex (hinge axis ∩ scan plane) and outer ends (outer edges ∩ scan plane), laser frame."""
    tri = np.stack([T_laser_target.apply(t) for t in target.triangles])
    hinge = T_laser_target.apply(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    s = -hinge[0, 2] / (hinge[1, 2] - hinge[0, 2])
    apex = hinge[0] + s * (hinge[1] - hinge[0])
    ends = []
    for t in tri:
        best = None
        for e in range(3):
            a, b = t[e], t[(e + 1) % 3]
            if (a[2] > 0) == (b[2] > 0):
                continue
            p = a + (-a[2] / (b[2] - a[2])) * (b - a)
            if best is None or np.linalg.norm(p - apex) > np.linalg.norm(best - apex):
                best = p
        assert best is not None
        ends.append(best)
    return apex, ends


def _check(v, apex, ends, r: float, da: float) -> None:  # type: ignore[no-untyped-def]
    assert v is not None
    assert np.linalg.norm(v.apex_laser - apex) < 0.003
    got = [v.first_laser, v.last_laser]
    # each detected end within one beam footprint of a true end (half a beam expected on average)
    for g in got:
        d = min(np.linalg.norm(g - e) for e in ends)
        assert d < 1.2 * r * abs(da) / 0.5 + 0.002


@pytest.mark.parametrize(
    ("angle", "height", "width", "gap"),
    [(150.0, 0.8, 0.5, 0.0), (120.0, 0.6, 0.4, 0.0), (165.0, 1.0, 0.6, 0.0), (150.0, 0.8, 0.5, 0.01)],
)
def test_detects_v_of_changed_geometry(angle: float, height: float, width: float, gap: float) -> None:
    target = default_target(angle, height, width, gap)
    T = pose_laser_target(12.0, 8.0, -5.0, 2.2, 0.1, 0.45 * height)
    scan = make_scan(target, T, sub_rays=1)
    v = detect_v(scan, target, small_camera())
    apex, ends = _true_features(target, T)
    _check(v, apex, ends, 2.2, scan.angle_increment)
    assert v is not None
    assert np.rad2deg(v.opening_angle) == pytest.approx(angle, abs=8.0)


@pytest.mark.parametrize(("sub_rays", "footprint"), [(1, 0.0), (10, 0.9)])
def test_sub_beam_end_points_are_unbiased_over_poses(sub_rays: int, footprint: float) -> None:
    """Point beams (footprint 0) and beams with a footprint of 0.9 increments (10 sub-rays, mixed pixels)."""
    target = default_target()
    cfg = LaserFeatureConfig(beam_footprint=footprint)
    errs = []
    for k in range(12):
        T = pose_laser_target(3.0 * k - 15, 5.0, 0.0, 2.0 + 0.05 * k, 0.02 * k - 0.1, 0.3 + 0.01 * k)
        scan = make_scan(target, T, sub_rays=sub_rays)
        v = detect_v(scan, target, small_camera(), config=cfg)
        assert v is not None
        _apex, ends = _true_features(target, T)
        for w, e in zip(v.wings, sorted(ends, key=lambda p: np.arctan2(p[1], p[0])), strict=True):
            errs.append(float((w.end_laser - e)[:2] @ w.direction))
    spacing = 2.2 * scan.angle_increment / np.sin(np.deg2rad(75))
    # half a beam outwards removes the bias: mean error well below half a beam footprint
    assert abs(np.mean(errs)) < 0.25 * spacing
    assert np.max(np.abs(errs)) < 1.0 * spacing


def test_coarse_clockwise_and_wrapped_scans() -> None:
    target = default_target()
    T = pose_laser_target(-10.0, 0.0, 0.0, 1.5, 0.0, 0.4)
    apex, ends = _true_features(target, T)
    # 0.5 degree beams, clockwise
    cw = make_scan(target, T, n_beams=720, angle_min=np.pi, increment=-2 * np.pi / 720)
    v = detect_v(cw, target, small_camera())
    _check(v, apex, ends, 1.5, cw.angle_increment)
    # 360 degree scan whose seam (beam 0) lies on the target; whole scan (no camera guess)
    T_back = RigidTransform(np.diag([-1.0, -1.0, 1.0]), np.zeros(3)) @ T
    wrapped = make_scan(target, T_back, n_beams=3600, angle_min=np.pi - 0.05, wall=None)
    v2 = detect_v(wrapped, target, None, None)
    apex2, ends2 = _true_features(target, T_back)
    _check(v2, apex2, ends2, 1.5, wrapped.angle_increment)


def test_fov_from_camera_model() -> None:
    target = default_target()
    cam = small_camera()
    scan = make_scan(target, pose_laser_target(0, 0, 0, 2.0, 0.0, 0.4))
    m = fov_mask(scan, cam, margin_deg=0.0)
    a = np.rad2deg(scan.angles[m])
    left, right = cam.horizontal_fov()
    half = np.rad2deg(right - left) / 2
    assert a.max() - a.min() == pytest.approx(2 * half, abs=3.0)
    # the target far to the side (outside the camera's view) is not found with the guess, found without
    turn_left = RigidTransform(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), np.zeros(3))
    side = make_scan(target, turn_left @ pose_laser_target(0, 0, 0, 2.0, 0.0, 0.4))
    assert detect_v(side, target, cam) is None
    assert detect_v(side, target, cam, None) is not None


def test_mixed_pixels_removed() -> None:
    r = np.full(40, 2.0)
    r[20:] = 4.0
    r[20] = 3.0  # mixed pixel between foreground and background
    r[30] = np.nan
    r[31] = 3.3  # isolated
    r[32] = np.nan
    out = remove_mixed_pixels(r, np.deg2rad(0.1), LaserFeatureConfig())
    assert np.isnan(out[20]) and np.isnan(out[31])
    assert np.all(np.isfinite(out[:20])) and np.all(np.isfinite(out[21:30]))


def test_room_corners_and_walls_rejected() -> None:
    target = default_target()
    n = 3600
    a = -np.pi + 2 * np.pi / n * np.arange(n)
    for corner_deg in (90.0, 150.0, 135.0):
        # a concave room corner 2.5 m ahead: two long walls meeting at corner_deg
        half = np.deg2rad(corner_deg) / 2
        apex = np.array([2.5, 0.0])
        r = np.full(n, np.inf)
        for sgn in (1.0, -1.0):
            d = np.array([-np.cos(half), sgn * np.sin(half)])  # wall direction from the apex towards us
            nrm = np.array([-d[1], d[0]])
            for i in range(n):
                ray = np.array([np.cos(a[i]), np.sin(a[i])])
                den = ray @ nrm
                if abs(den) < 1e-9:
                    continue
                t = (apex @ nrm) / den
                p = t * ray
                s = (p - apex) @ d
                if t > 0 and 0 <= s <= 3.0:
                    r[i] = min(r[i], t)
        scan = LaserScan(0, -np.pi, 2 * np.pi / n, r, range_max=30.0)
        assert detect_v(scan, target, small_camera()) is None


def test_averaging_reduces_noise_and_keeps_nan() -> None:
    target = default_target()
    T = pose_laser_target(5.0, 0.0, 0.0, 2.0, 0.0, 0.4)
    rng = np.random.default_rng(0)
    scans = [make_scan(target, T, sigma=0.008, rng=rng) for _ in range(25)]
    avg = average_scans(scans)
    clean = make_scan(target, T)
    both = np.isfinite(avg.ranges) & np.isfinite(clean.ranges) & (clean.ranges < 4)
    assert np.std(avg.ranges[both] - clean.ranges[both]) < 0.008 / 3
    v = detect_v(avg, target, small_camera())
    assert v is not None and max(w.rms for w in v.wings) < 0.004


def test_no_target_in_real_office_scans() -> None:
    """Real CARMEN scans (intel, aces; every second one) with room corners and clutter: the V is (almost)
    never reported."""
    target = default_target()
    hits = total = 0
    for name in ("intel", "aces"):
        for i, scan in enumerate(read_flaser(real_data(f"carmen/{name}-corrected.log.gz"))):
            if i % 2:
                continue
            total += 1
            hits += detect_v(scan, target, None, None) is not None
    assert total > 600
    assert hits / total < 0.005


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(3, 800),
    inc=st.sampled_from([0.0017453, -0.0017453, 0.0174533, 2 * np.pi / 800]),
    values=st.lists(
        st.one_of(st.floats(-5, 100), st.sampled_from([0.0, np.inf, -np.inf, np.nan, 1e300])),
        min_size=1,
        max_size=40,
    ),
)
def test_arbitrary_scans_never_crash(n: int, inc: float, values: list[float]) -> None:
    """Property: NaN, ±Inf, zeros, negative and huge ranges of any length and resolution give a V or None."""
    if abs(inc) * n > 2 * np.pi:
        n = int(2 * np.pi / abs(inc))
    r = np.resize(np.asarray(values, dtype=np.float64), n)
    scan = LaserScan(0, -1.0, inc, r, range_min=0.05, range_max=30.0)
    for cam in (small_camera(), None):
        v = detect_v(scan, default_target(), cam)
        assert v is None or np.all(np.isfinite(v.apex_laser))
