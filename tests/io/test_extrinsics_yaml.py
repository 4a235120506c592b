"""Extrinsics YAML: full output mapping, round trip, any mapping with T_camera_laser, atomic and safe
writing (synthetic transforms)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from lasertherm.errors import InputError
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.extrinsics_yaml import (
    extrinsics_to_dict,
    load_extrinsics,
    save_extrinsics,
    static_transform_publisher_line,
)


def _T() -> RigidTransform:
    R = Rotation.from_euler("xyz", [1.3, -0.9, 1.6], degrees=True).as_matrix() @ np.array(
        [[0.0, -1, 0], [0, 0, -1], [1, 0, 0]]
    )
    return RigidTransform(R, np.array([0.011, 0.159, -0.004]))


def test_round_trip_and_full_mapping(tmp_path: Path) -> None:
    T = _T()
    m = extrinsics_to_dict(
        T,
        sigma=[0.02, 0.01, 0.02, 0.3, 0.6, 0.1],
        residuals={"laser_plane_rms_mm": 0.9},
        poses_used=["pose 0", "pose 1"],
        poses_rejected=[("pose 2", "no V")],
        command_line="lasertherm calibrate-extrinsics x.bag",
    )
    p = tmp_path / "e.yaml"
    save_extrinsics(p, m)
    T2 = load_extrinsics(p)
    assert np.allclose(T2.matrix, T.matrix, atol=1e-12)
    data = yaml.safe_load(p.read_text())
    assert np.allclose(
        RigidTransform.from_rvec_tvec(data["rvec_camera_laser"], data["tvec_camera_laser"]).matrix, T.matrix
    )
    assert np.allclose(RigidTransform.from_quaternion(data["q_camera_laser"], T.t).matrix, T.matrix)
    li = data["laser_in_camera"]
    assert np.allclose(RigidTransform.from_xyz_rpy(li["xyz"], li["rpy"]).matrix, T.matrix, atol=1e-9)
    ci = data["camera_in_laser"]
    assert np.allclose(
        RigidTransform.from_xyz_rpy(ci["xyz"], ci["rpy"]).matrix, T.inverse().matrix, atol=1e-9
    )
    assert data["poses_rejected"] == [{"pose": "pose 2", "reason": "no V"}]
    assert data["sigma"]["translation_mm_camera_xyz"] == [0.3, 0.6, 0.1]
    assert data["static_transform_publisher"]["ros1"].startswith("rosrun tf2_ros static_transform_publisher")
    assert (
        "--frame-id thermal_optical_frame --child-frame-id laser"
        in data["static_transform_publisher"]["ros2"]
    )


def test_any_mapping_with_the_key(tmp_path: Path) -> None:
    p = tmp_path / "min.yaml"
    p.write_text(yaml.safe_dump({"T_camera_laser": _T().matrix.tolist(), "other": 1}))
    assert np.allclose(load_extrinsics(p).matrix, _T().matrix)
    p.write_text(yaml.safe_dump({"T_camera_laser": _T().matrix.ravel().tolist()}))
    assert np.allclose(load_extrinsics(p).matrix, _T().matrix)


@pytest.mark.parametrize(
    "text",
    [
        "foo: 1\n",
        "T_camera_laser: [[1, 0], [0, 1]]\n",
        "T_camera_laser: nope\n",
        "T_camera_laser: [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n",
        "- a list\n",
        "T_camera_laser: !!python/object/apply:os.system ['echo hi']\n",
    ],
)
def test_bad_files_raise_input_error(tmp_path: Path, text: str) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(InputError):
        load_extrinsics(p)


def test_static_transform_publisher_line_reproduces_transform() -> None:
    T = _T()
    args = static_transform_publisher_line(T, "thermal", "laser").split()[3:]
    xyz = np.array([float(a) for a in args[:3]])
    q = np.array([float(a) for a in args[3:7]])
    assert args[7:] == ["thermal", "laser"]
    assert np.allclose(RigidTransform.from_quaternion(q, xyz).matrix, T.matrix, atol=1e-8)


def test_failed_save_leaves_no_file(tmp_path: Path) -> None:
    p = tmp_path / "out.yaml"
    with pytest.raises(InputError):
        save_extrinsics(p, {"no": "transform"})
    assert not p.exists()
