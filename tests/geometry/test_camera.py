"""CameraModel: projection against OpenCV, unprojection, validation (synthetic data)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lasertherm.errors import CameraModelError
from lasertherm.geometry.camera import CameraModel

K = np.array([[420.0, 0.0, 190.3], [0.0, 418.5, 143.1], [0.0, 0.0, 1.0]])
MODELS = {
    "plumb_bob": [-0.28, 0.11, 0.0012, -0.0008, -0.02],
    "rational_polynomial": [-0.2, 0.05, 0.001, -0.0005, 0.01, 0.1, -0.02, 0.005],
    "equidistant": [0.05, -0.01, 0.002, -0.0005],
}


def _points(n: int = 500, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.5, 10.0, n)
    x = rng.uniform(-0.55, 0.55, n) * z
    y = rng.uniform(-0.42, 0.42, n) * z
    return np.stack([x, y, z], axis=1)


@pytest.mark.parametrize("model", list(MODELS))
def test_projection_matches_opencv(model: str) -> None:
    cam = CameraModel(382, 288, K, model, np.array(MODELS[model]))  # type: ignore[arg-type]
    p_camera = _points()
    uv, in_front = cam.project(p_camera)
    assert in_front.all()
    obj = p_camera.reshape(-1, 1, 3)
    if model == "equidistant":
        ref, _ = cv2.fisheye.projectPoints(obj, np.zeros(3), np.zeros(3), K, cam.D.reshape(1, 4))
    else:
        ref, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, cam.D)
    assert np.max(np.abs(uv - ref.reshape(-1, 2))) < 1e-9


@pytest.mark.parametrize("model", list(MODELS))
def test_unproject_inverts_project(model: str) -> None:
    cam = CameraModel(382, 288, K, model, np.array(MODELS[model]))  # type: ignore[arg-type]
    p_camera = _points(200, seed=2)
    uv, _ = cam.project(p_camera)
    rays = cam.unproject(uv)
    expected = p_camera / np.linalg.norm(p_camera, axis=1, keepdims=True)
    assert np.max(np.linalg.norm(rays - expected, axis=1)) < 1e-7


def test_points_behind_camera_do_not_project() -> None:
    cam = CameraModel(382, 288, K)
    uv, in_front = cam.project(np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [0.1, 0.0, 1.0]]))
    assert in_front.tolist() == [False, False, True]
    assert np.isnan(uv[0]).all()
    assert cam.in_image(uv).tolist() == [False, False, True]


def test_pixel_origin_is_centre_of_top_left_pixel() -> None:
    cam = CameraModel(382, 288, K)
    # the principal ray hits (cx, cy) exactly
    uv, _ = cam.project(np.array([[0.0, 0.0, 2.0]]))
    assert np.allclose(uv, [[K[0, 2], K[1, 2]]])
    assert cam.in_image(np.array([[-0.5, -0.5], [381.5, 287.5]])).all()
    assert not cam.in_image(np.array([[-0.51, 0.0], [0.0, 287.51]])).any()


def test_from_fov_and_fov_queries() -> None:
    cam = CameraModel.from_fov(382, 288, np.deg2rad(62.0), np.deg2rad(49.0))
    left, right = cam.horizontal_fov()
    top, bottom = cam.vertical_fov()
    assert np.rad2deg(right - left) == pytest.approx(62.0, abs=0.2)
    assert np.rad2deg(bottom - top) == pytest.approx(49.0, abs=0.2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width": 0}, "positive"),
        ({"K": np.eye(3) * -1}, "focal"),
        ({"distortion_model": "fancy"}, "unknown distortion_model"),
        ({"D": np.array([0.1, 0.2, 0.0, 0.0, 0.1, 0.5])}, "takes 5"),
        ({"K": np.full((3, 3), np.nan)}, "NaN"),
    ],
)
def test_invalid_camera_rejected(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"width": 382, "height": 288, "K": K}
    args.update(kwargs)
    with pytest.raises(CameraModelError, match=match):
        CameraModel(**args)  # type: ignore[arg-type]


def test_size_check() -> None:
    cam = CameraModel(382, 288, K)
    assert cam.with_size_check(382, 288) is cam
    with pytest.raises(CameraModelError, match="382x288"):
        cam.with_size_check(640, 480)


@pytest.mark.parametrize("model", list(MODELS))
def test_unproject_accepts_strided_arrays(model: str) -> None:
    # columns sliced out of a wider table are not contiguous; OpenCV's fisheye code misreads them
    cam = CameraModel(382, 288, K, model, np.array(MODELS[model]))  # type: ignore[arg-type]
    uv, _ = cam.project(_points(50, seed=4))
    table = np.concatenate([np.zeros((50, 1)), uv, np.ones((50, 1))], axis=1)
    assert np.allclose(cam.undistort_pixels(table[:, 1:3]), cam.undistort_pixels(uv.copy()), atol=1e-12)
