"""solve_pnp: recovery of a known T_camera_laser from point pairs. Data: simulated (synthetic pairs with
Gaussian pixel noise and injected outliers), plumb_bob, rational_polynomial and equidistant cameras."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lasertherm.calibration.pnp import PnPConfig, project_pixels, solve_pnp
from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

R_NOMINAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def true_transform() -> RigidTransform:
    R = Rotation.from_euler("xyz", np.deg2rad([1.3, -0.9, 1.6])).as_matrix() @ R_NOMINAL
    c = np.array([0.012, -0.007, 0.160])  # camera centre in the laser frame
    return RigidTransform(R, -R @ c)


def cameras() -> dict[str, CameraModel]:
    K = np.array([[300.0, 0.0, 190.7], [0.0, 300.0, 144.2], [0.0, 0.0, 1.0]])
    return {
        "plumb_bob": CameraModel(382, 288, K, "plumb_bob", np.array([-0.25, 0.1, 0.0008, -0.0006, 0.0])),
        "rational_polynomial": CameraModel(
            382, 288, K, "rational_polynomial", np.array([-0.2, 0.05, 0.0005, -0.0004, 0.0, 0.02, 0.0, 0.0])
        ),
        "equidistant": CameraModel(
            382,
            288,
            np.array([[200.0, 0.0, 190.0], [0.0, 200.0, 144.0], [0.0, 0.0, 1.0]]),
            "equidistant",
            np.array([0.05, -0.01, 0.002, 0.0]),
        ),
    }


def scan_plane_pairs(
    camera: CameraModel, T: RigidTransform, n: int, noise_px: float, seed: int, planar: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Laser points in front of the rig (z = 0 like a 2D scanner, or spread in z) and their noisy pixels."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(1.5, 4.0, n)
    y = rng.uniform(-0.5, 0.5, n) * x
    z = np.zeros(n) if planar else rng.uniform(-0.4, 0.4, n)
    p = np.stack([x, y, z], axis=1)
    uv = project_pixels(camera, T, p)
    keep = camera.in_image(uv, margin=2)
    p, uv = p[keep], uv[keep]
    return p, uv + rng.normal(0.0, noise_px, uv.shape)


@pytest.mark.parametrize("model", ["plumb_bob", "rational_polynomial", "equidistant"])
@pytest.mark.parametrize("planar", [True, False])
def test_recovers_known_transform_with_noise_and_outliers(model: str, planar: bool) -> None:
    cam = cameras()[model]
    T = true_transform()
    p, uv = scan_plane_pairs(cam, T, 40, 0.3, seed=3, planar=planar)
    uv[:4] += np.array([25.0, -18.0])  # four gross outliers
    res = solve_pnp(p, uv, cam)
    assert not res.inliers[:4].any()
    assert res.inliers[4:].mean() > 0.9
    assert np.rad2deg(res.T_camera_laser.rotation_angle_to(T)) < 0.3
    assert res.T_camera_laser.translation_distance_to(T) < 0.012
    assert 0.2 < res.rmse_px < 0.7  # ~ sqrt(2) * 0.3 px
    assert res.errors_px.shape == (p.shape[0],)
    assert np.all(res.errors_px[:4] > 10)


def test_exact_pairs_give_exact_transform() -> None:
    cam = cameras()["plumb_bob"]
    T = true_transform()
    p, uv = scan_plane_pairs(cam, T, 20, 0.0, seed=1)
    res = solve_pnp(p[:, :2], uv, cam)  # (x, y) only: z = 0
    assert np.rad2deg(res.T_camera_laser.rotation_angle_to(T)) < 1e-5
    assert res.T_camera_laser.translation_distance_to(T) < 1e-6
    assert res.rmse_px < 1e-5


def test_undistorted_pixels() -> None:
    cam = cameras()["plumb_bob"]
    T = true_transform()
    rng = np.random.default_rng(5)
    p, _ = scan_plane_pairs(cam, T, 30, 0.0, seed=5)
    uv_und = project_pixels(cam, T, p, undistorted=True) + rng.normal(0, 0.2, (p.shape[0], 2))
    res = solve_pnp(p, uv_und, cam, undistorted=True)
    assert np.rad2deg(res.T_camera_laser.rotation_angle_to(T)) < 0.3
    assert res.T_camera_laser.translation_distance_to(T) < 0.01
    # treating them as raw pixels is wrong by far more than the noise
    wrong = solve_pnp(p, uv_und, cam, config=PnPConfig(outlier_px=50.0))
    assert wrong.rmse_px > 3 * res.rmse_px


def test_sigma_is_honest_over_seeds() -> None:
    cam = cameras()["plumb_bob"]
    T = true_transform()
    z = []
    for seed in range(60):
        p, uv = scan_plane_pairs(cam, T, 36, 0.3, seed=100 + seed)
        res = solve_pnp(p, uv, cam)
        Te = res.T_camera_laser
        d_omega = Rotation.from_matrix(Te.R @ T.R.T).as_rotvec()  # left perturbation, camera axes
        z.append(np.abs(np.concatenate([d_omega, Te.t - T.t])) / res.sigma)
    frac = float(np.mean(np.asarray(z) < 2.0))
    assert 0.88 < frac < 0.995


def test_deterministic() -> None:
    cam = cameras()["equidistant"]
    p, uv = scan_plane_pairs(cam, true_transform(), 30, 0.4, seed=9)
    a = solve_pnp(p, uv, cam)
    b = solve_pnp(p, uv, cam)
    assert np.array_equal(a.T_camera_laser.matrix, b.T_camera_laser.matrix)
    assert np.array_equal(a.errors_px, b.errors_px)


def test_too_few_or_bad_pairs() -> None:
    cam = cameras()["plumb_bob"]
    p, uv = scan_plane_pairs(cam, true_transform(), 10, 0.0, seed=2)
    with pytest.raises(InputError, match="at least"):
        solve_pnp(p[:3], uv[:3], cam)
    with pytest.raises(InputError, match="one"):
        solve_pnp(p, uv[:5], cam)
    bad = uv.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        solve_pnp(p, bad, cam)
    rng = np.random.default_rng(0)
    with pytest.raises(CalibrationError):
        solve_pnp(p, rng.uniform(0, 380, uv.shape), cam, config=PnPConfig(outlier_px=0.5))


def test_strided_inputs_fisheye() -> None:
    """Columns of one table (strided views) give the same result as contiguous arrays (OpenCV's fisheye
    bindings misread strided arrays)."""
    cam = cameras()["equidistant"]
    T = true_transform()
    p, uv = scan_plane_pairs(cam, T, 30, 0.3, seed=11)
    table = np.concatenate([p, uv], axis=1)
    a = solve_pnp(table[:, :3], table[:, 3:], cam)
    b = solve_pnp(p.copy(), uv.copy(), cam)
    assert np.allclose(a.T_camera_laser.matrix, b.T_camera_laser.matrix)
    assert np.rad2deg(a.T_camera_laser.rotation_angle_to(T)) < 0.3


def test_mostly_disagreeing_pairs_are_refused() -> None:
    """Almost half of the pairs wrong (as with a wrong camera file): the inliers alone would give a
    confident, wrong pose, so the solve is refused (synthetic)."""
    rng = np.random.default_rng(5)
    cam_true = CameraModel(382, 288, np.array([[420.0, 0, 190.0], [0, 420.0, 143.0], [0, 0, 1]]))
    T = RigidTransform.from_rvec_tvec([1.2, -1.2, 1.2], [0.0, 0.16, 0.0])
    p_laser = np.stack([rng.uniform(1.0, 4.0, 30), rng.uniform(-1.5, 1.5, 30), rng.uniform(-0.3, 0.3, 30)], 1)
    uv, _ = cam_true.project(T.apply(p_laser))
    uv[:14] += rng.uniform(-60, 60, (14, 2))  # almost half the pairs are wrong
    with pytest.raises(CalibrationError, match="agree with one pose"):
        solve_pnp(p_laser, uv, cam_true)
