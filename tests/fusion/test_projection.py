"""Beam projection and temperature sampling (simulated data: synthetic scans and images made in conftest)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from fusion_scenes import rig_extrinsics

from lasertherm.fusion.projection import BeamProjector, project_beams, sample_bilinear
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan


def _scan(rng: np.random.Generator, n: int = 3600) -> LaserScan:
    inc = 2 * np.pi / n
    r = rng.uniform(0.1, 12.0, n)
    r[rng.random(n) < 0.05] = np.nan
    r[rng.random(n) < 0.02] = np.inf
    return LaserScan(0, -np.pi, inc, r, range_min=0.05, range_max=30.0)


def test_projection_matches_opencv_and_brute_force(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    rng = np.random.default_rng(3)
    scan = _scan(rng)
    beams = project_beams(scan, camera, T_camera_laser)
    # brute force over all beams with cv2.projectPoints
    p_laser = scan.points()
    ok = scan.valid
    p_cam = T_camera_laser.apply(p_laser[ok])
    rvec, tvec = np.zeros(3), np.zeros(3)
    uv_cv, _ = cv2.projectPoints(p_cam.reshape(-1, 1, 3), rvec, tvec, camera.K, camera.opencv_distortion())
    uv_cv = uv_cv.reshape(-1, 2)
    inside = (p_cam[:, 2] > 0) & camera.in_image(uv_cv)
    expected_idx = np.flatnonzero(ok)[inside]
    np.testing.assert_array_equal(beams.index, expected_idx)
    np.testing.assert_allclose(beams.uv_camera, uv_cv[inside], atol=1e-6)
    np.testing.assert_allclose(beams.p_laser, p_laser[expected_idx], atol=1e-12)
    assert 400 < beams.size < 700  # 62° of 360° of beams, minus invalid ones


def test_projector_caches_and_handles_yawed_camera(camera: CameraModel) -> None:
    rng = np.random.default_rng(4)
    T = rig_extrinsics(yaw=np.radians(170.0))  # looking almost backwards: the view wraps the scan's ends
    proj = BeamProjector(camera, T)
    for _ in range(2):
        scan = _scan(rng)
        beams = proj.project(scan, None)
        p_cam = T.apply(scan.points()[scan.valid])
        uv, front = camera.project(p_cam)
        n_expected = int(np.count_nonzero(front & camera.in_image(uv)))
        assert beams.size == n_expected
        assert np.all(np.isnan(beams.temperature_c))


def test_bilinear_exact_on_a_plane_and_nan_fallback() -> None:
    h, w = 20, 30
    vv, uu = np.mgrid[0:h, 0:w]
    img = (2.0 * uu + 0.5 * vv + 10.0).astype(np.float32)
    rng = np.random.default_rng(0)
    uv = np.stack([rng.uniform(0, w - 1, 200), rng.uniform(0, h - 1, 200)], axis=1)
    np.testing.assert_allclose(sample_bilinear(img, uv), 2 * uv[:, 0] + 0.5 * uv[:, 1] + 10, rtol=1e-6)
    # the outer half-pixel border clamps to the edge pixels
    edge = sample_bilinear(img, np.array([[-0.5, -0.5], [w - 0.5, h - 0.5]]))
    np.testing.assert_allclose(edge, [img[0, 0], img[-1, -1]])
    img2 = img.copy()
    img2[5, 5] = np.nan
    out = sample_bilinear(img2, np.array([[5.2, 4.9], [5.5, 5.5], [10.0, 10.0]]))
    assert np.isnan(out[0])  # its nearest pixel (5, 5) is the invalid one itself
    assert out[1] == img2[6, 6]  # rounds to the (valid) nearest pixel (6, 6)
    assert out[2] == pytest.approx(img[10, 10])


def test_beams_behind_the_camera_never_project(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    n = 360
    inc = 2 * np.pi / n
    scan = LaserScan(0, -np.pi, inc, np.full(n, 3.0), range_max=30.0)
    beams = project_beams(scan, camera, T_camera_laser)
    assert np.all(np.abs(beams.angle_rad) < np.radians(33.0))
    assert np.all((T_camera_laser.apply(beams.p_laser))[:, 2] > 0)


def _candidates_projecting_every_sample(
    camera: CameraModel, T: RigidTransform, scan: LaserScan
) -> np.ndarray:
    """The candidate search as it was before beams behind the camera were skipped: every beam projected at
    the 48 sampled ranges and the far limit, widened by two beams each side (wrapping a full turn)."""
    a = scan.angles
    d_camera = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1) @ T.R.T
    r_hi = scan.range_max if np.isfinite(scan.range_max) else 200.0
    r_s = np.append(np.geomspace(max(scan.range_min, 0.02), max(r_hi, 0.0202), 48), 1e6)
    uv, front = camera.project((r_s[:, None, None] * d_camera[None, :, :] + T.t).reshape(-1, 3))
    hit = np.any((front & camera.in_image(uv, margin=-2.0)).reshape(r_s.size, a.size), axis=0)
    idx = np.flatnonzero(hit)
    if idx.size:
        widened = np.zeros(a.size + 4, dtype=bool)
        for k in range(5):
            widened[idx + k] = True
        hit = widened[2:-2]
        if abs(scan.angle_increment) * a.size >= 2 * np.pi * (1 - 1e-9):
            hit[:2] |= widened[-2:]
            hit[-2:] |= widened[:2]
    return np.flatnonzero(hit)


@pytest.mark.parametrize(
    ("xyz", "rpy_deg", "n", "fov_deg", "some_out"),
    [
        ((0.05, 0.0, 0.1), (0.0, 0.0, 0.0), 3600, 360.0, True),  # the rig's pose
        ((0.05, 0.0, 0.1), (0.0, 0.0, 170.0), 1440, 360.0, True),  # looking backwards: the view wraps
        ((0.3, 0.2, -0.4), (25.0, -30.0, 60.0), 1081, 270.0, True),  # tilted, far from the laser
        ((0.0, 0.0, 2.0), (0.0, 80.0, 0.0), 720, 360.0, False),  # looking down from 2 m: every beam
        ((-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 360, 240.0, False),  # 1 m behind the laser: all of the wedge
    ],
)
def test_candidates_skip_only_beams_that_never_are_in_front(
    camera: CameraModel,
    xyz: tuple[float, ...],
    rpy_deg: tuple[float, ...],
    n: int,
    fov_deg: float,
    some_out: bool,
) -> None:
    """Beams behind the camera at every sampled range are not projected in the candidate search: the
    candidates are exactly those of projecting every beam, for camera poses where beams turn from behind
    to in front with range."""
    T_laser_camera = RigidTransform.from_xyz_rpy(np.asarray(xyz), np.radians(rpy_deg))
    # the rig's camera optical frame: z forward; from_xyz_rpy gives a body frame (x forward), so turn it
    T_body_optical = RigidTransform.from_matrix(
        np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    )
    T = (T_laser_camera @ T_body_optical).inverse()
    inc = np.radians(fov_deg) / n
    scan = LaserScan(0, -np.radians(fov_deg) / 2, inc, np.full(n, 3.0), range_min=0.05, range_max=25.0)
    got = BeamProjector(camera, T).candidates(scan)
    want = _candidates_projecting_every_sample(camera, T, scan)
    np.testing.assert_array_equal(got, want)
    assert got.size > 0 and (got.size < n) == some_out
