"""ROS camera_calibration YAML: exact round trip, validation (synthetic data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from lasertherm.errors import CameraModelError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.io.camera_yaml import camera_to_dict, load_camera_yaml, save_camera_yaml


@pytest.mark.parametrize(
    ("model", "D"),
    [
        ("plumb_bob", [-0.2812345678901234, 0.1, 1e-4, -3.3e-5, 0.0123]),
        ("rational_polynomial", [0.1, -0.2, 0.001, 0.002, 0.3, 0.01, 0.02, 0.03]),
        ("equidistant", [0.01, -0.002, 3e-4, -4e-5]),
    ],
)
def test_save_load_is_exact(tmp_path: Path, model: str, D: list[float]) -> None:
    K = np.array([[421.123456789012, 0, 190.987654321], [0, 419.5, 143.25], [0, 0, 1]])
    cam = CameraModel(382, 288, K, model, np.array(D), "thermal")  # type: ignore[arg-type]
    path = tmp_path / "cam.yaml"
    save_camera_yaml(cam, path, comment="test")
    back = load_camera_yaml(path)
    assert back.width == 382
    assert back.height == 288
    assert back.name == "thermal"
    assert back.distortion_model == model
    assert np.array_equal(back.K, cam.K)
    assert np.array_equal(back.D, cam.D)
    assert back.P is not None
    assert cam.P is not None
    assert np.array_equal(back.P, cam.P)
    text = path.read_text()
    assert text.startswith("# test")
    data = yaml.safe_load(text)
    assert data["camera_matrix"]["rows"] == 3
    assert data["distortion_coefficients"]["cols"] == len(D)


def test_ros_file_layout_loads(tmp_path: Path) -> None:
    # the layout ROS camera_calibration writes
    text = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.1, -0.1, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [500.0, 0.0, 320.0, 0.0, 0.0, 500.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0]
"""
    (tmp_path / "c.yaml").write_text(text)
    cam = load_camera_yaml(tmp_path / "c.yaml")
    assert cam.fx == 500.0
    assert cam.size == (640, 480)
    assert camera_to_dict(cam)["projection_matrix"]["data"][2] == 320.0


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.pop("camera_matrix"), "lacks 'camera_matrix'"),
        (lambda d: d.pop("image_width"), "lacks 'image_width'"),
        (lambda d: d.update(image_width="wide"), "integer"),
        (lambda d: d["camera_matrix"].update(data=[1, 2, 3]), "3x3"),
        (lambda d: d["camera_matrix"].update(data="abc"), "list of numbers"),
        (lambda d: d.update(distortion_model="weird"), "unknown distortion_model"),
    ],
)
def test_broken_files_give_clear_errors(tmp_path: Path, edit: object, match: str) -> None:
    cam = CameraModel(382, 288, np.array([[400.0, 0, 190], [0, 400.0, 143], [0, 0, 1]]))
    data = camera_to_dict(cam)
    edit(data)  # type: ignore[operator]
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(CameraModelError, match=match):
        load_camera_yaml(tmp_path / "c.yaml")


def test_missing_and_non_yaml_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        load_camera_yaml(tmp_path / "nope.yaml")
    (tmp_path / "bad.yaml").write_text("a: [1, 2\n")
    with pytest.raises(InputError, match="not valid YAML"):
        load_camera_yaml(tmp_path / "bad.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="mapping"):
        load_camera_yaml(tmp_path / "list.yaml")
    (tmp_path / "evil.yaml").write_text("!!python/object/apply:os.system ['true']\n")
    with pytest.raises(InputError, match="not valid YAML"):
        load_camera_yaml(tmp_path / "evil.yaml")
