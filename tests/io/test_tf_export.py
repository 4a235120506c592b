"""TF export (URDF joint, ROS 1 / ROS 2 static_transform_publisher): pure tests on synthetic transforms."""

from __future__ import annotations

import math
import re
import shlex
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lasertherm.errors import InputError
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.files import dump_yaml
from lasertherm.io.tf_export import (
    export_text,
    fmt_number,
    ros1_args,
    ros2_args,
    shell_command,
    static_transform,
    transform_from_ros1_args,
    transform_from_ros2_args,
    urdf_joint,
    validate_frame_id,
)

# The laser 5 cm left of, 10 cm below and 2 cm behind... expressed in the camera optical frame; the camera
# looks along the laser's +x axis: camera x = -laser y, camera y = -laser z, camera z = laser x.
R_OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
T_KNOWN = RigidTransform(R_OPTICAL, [0.05, -0.10, 0.02])


def _close(a: RigidTransform, b: RigidTransform, tol: float = 2e-9) -> bool:
    return bool(np.allclose(a.matrix, b.matrix, atol=tol))


def _urdf_origin(text: str) -> tuple[list[float], list[float], str, str]:
    xml = "\n".join(line for line in text.splitlines() if not line.startswith("<!--"))
    joint = ET.fromstring(xml)
    origin = joint.find("origin")
    parent, child = joint.find("parent"), joint.find("child")
    assert origin is not None and parent is not None and child is not None
    assert joint.get("type") == "fixed"
    xyz = [float(v) for v in origin.get("xyz", "").split()]
    rpy = [float(v) for v in origin.get("rpy", "").split()]
    return xyz, rpy, parent.get("link", ""), child.get("link", "")


def test_known_optical_transform_gives_known_numbers() -> None:
    tf = static_transform(T_KNOWN, camera_frame="thermal_optical_frame", laser_frame="laser")
    assert (tf.parent, tf.child) == ("thermal_optical_frame", "laser")
    # R_OPTICAL is the fixed-axis rotation roll=+90deg, pitch=-90deg (gimbal lock: yaw set to 0).
    assert tf.near_gimbal_lock
    np.testing.assert_allclose(tf.rpy, [math.pi / 2, -math.pi / 2, 0.0], atol=1e-12)
    np.testing.assert_allclose(tf.quaternion, [0.5, -0.5, 0.5, 0.5], atol=1e-12)
    assert ros1_args(tf, "rpy") == [
        "0.05", "-0.1", "0.02", "0", "-1.570796327", "1.570796327", "thermal_optical_frame", "laser"
    ]  # fmt: skip
    assert ros1_args(tf, "quaternion") == [
        "0.05", "-0.1", "0.02", "0.5", "-0.5", "0.5", "0.5", "thermal_optical_frame", "laser"
    ]  # fmt: skip
    assert ros2_args(tf) == [
        "--x", "0.05", "--y", "-0.1", "--z", "0.02",
        "--qx", "0.5", "--qy", "-0.5", "--qz", "0.5", "--qw", "0.5",
        "--frame-id", "thermal_optical_frame", "--child-frame-id", "laser",
    ]  # fmt: skip
    xyz, rpy, parent, child = _urdf_origin(urdf_joint(tf))
    assert (parent, child) == ("thermal_optical_frame", "laser")
    assert xyz == [0.05, -0.1, 0.02]
    assert rpy == [1.570796327, -1.570796327, 0.0]
    assert "gimbal lock" in urdf_joint(tf)


def test_inverse_direction_is_camera_in_laser() -> None:
    tf = static_transform(T_KNOWN, laser_is_child=False)
    assert (tf.parent, tf.child) == ("laser", "thermal_optical_frame")
    # The camera optical frame in the laser frame: the well-known optical rpy (-90deg, 0, -90deg).
    np.testing.assert_allclose(tf.rpy, [-math.pi / 2, 0.0, -math.pi / 2], atol=1e-12)
    assert not tf.near_gimbal_lock
    # The camera origin in the laser frame: -R^T t.
    np.testing.assert_allclose(tf.xyz, -R_OPTICAL.T @ T_KNOWN.t, atol=1e-15)
    np.testing.assert_allclose(tf.xyz, [-0.02, 0.05, -0.10], atol=1e-15)
    assert ros1_args(tf, "rpy")[3:6] == ["-1.570796327", "0", "-1.570796327"]
    assert _close(tf.inverse().T_parent_child, T_KNOWN, 1e-15)


def test_rpy_means_rz_ry_rx_fixed_axes() -> None:
    roll, pitch, yaw = 0.1, -0.2, 0.3
    T = RigidTransform.from_xyz_rpy([1.0, 2.0, 3.0], [roll, pitch, yaw])

    def rx(a: float) -> np.ndarray:
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a: float) -> np.ndarray:
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a: float) -> np.ndarray:
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    np.testing.assert_allclose(T.R, rz(yaw) @ ry(pitch) @ rx(roll), atol=1e-15)
    tf = static_transform(T)
    # ROS 1 order is yaw pitch roll.
    assert ros1_args(tf, "rpy")[3:6] == ["0.3", "-0.2", "0.1"]


rotations = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))
translations = st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5))


@settings(max_examples=60, deadline=None)
@given(rpy=rotations, xyz=translations, laser_is_child=st.booleans())
def test_round_trip_through_every_text_form(
    rpy: tuple[float, float, float], xyz: tuple[float, float, float], laser_is_child: bool
) -> None:
    T = RigidTransform.from_xyz_rpy(xyz, rpy)
    tf = static_transform(T, laser_is_child=laser_is_child)
    expected = tf.T_parent_child
    for rot in ("rpy", "quaternion"):
        back = transform_from_ros1_args(ros1_args(tf, rot))
        assert (back.parent, back.child) == (tf.parent, tf.child)
        assert _close(back.T_parent_child, expected, 1e-8)
        back2 = transform_from_ros2_args(ros2_args(tf, rot))
        assert _close(back2.T_parent_child, expected, 1e-8)
    uxyz, urpy, parent, child = _urdf_origin(urdf_joint(tf))
    assert (parent, child) == (tf.parent, tf.child)
    assert _close(RigidTransform.from_xyz_rpy(uxyz, urpy), expected, 1e-8)


def test_round_trip_at_gimbal_lock_is_exact() -> None:
    # Near-optical calibration tilted by 0.3 deg: pitch is within 1 deg of -90 deg.
    T = RigidTransform.from_xyz_rpy([0.03, -0.08, 0.01], [0.005, 0.0, 0.0]) @ T_KNOWN
    tf = static_transform(T)
    assert tf.near_gimbal_lock
    for rot in ("rpy", "quaternion"):
        assert _close(transform_from_ros1_args(ros1_args(tf, rot)).T_parent_child, T, 1e-8)


def test_export_text_formats_and_errors() -> None:
    tf = static_transform(T_KNOWN)
    ros1 = export_text(tf, "ros1")
    assert "rosrun tf2_ros static_transform_publisher 0.05 -0.1 0.02 0 -1.570796327 1.570796327" in ros1
    assert '<node pkg="tf2_ros" type="static_transform_publisher"' in ros1
    ros2 = export_text(tf, "ros2")
    assert ros2.splitlines()[-1].startswith("ros2 run tf2_ros static_transform_publisher --x 0.05")
    everything = export_text(tf, "all")
    assert "<joint" in everything and "rosrun" in everything and "ros2 run" in everything
    # Every non-comment command line parses back to the same transform.
    for line in everything.splitlines():
        m = re.match(r"(rosrun|ros2 run) tf2_ros static_transform_publisher (.*)", line)
        if m:
            args = m.group(2).split()
            parse = transform_from_ros1_args if m.group(1) == "rosrun" else transform_from_ros2_args
            assert _close(parse(args).T_parent_child, T_KNOWN, 1e-8)
    with pytest.raises(InputError, match="unknown TF export format"):
        export_text(tf, "sdf")
    with pytest.raises(InputError, match="two different names"):
        static_transform(T_KNOWN, camera_frame="laser", laser_frame="laser")
    with pytest.raises(InputError, match="not a valid ROS frame id"):
        static_transform(T_KNOWN, camera_frame="my camera")
    with pytest.raises(InputError, match="8 or 9 arguments"):
        transform_from_ros1_args(["1", "2", "a", "b"])


def test_fmt_number() -> None:
    assert fmt_number(0.0) == "0"
    assert fmt_number(-1e-12) == "0"
    assert fmt_number(1.5) == "1.5"
    assert fmt_number(-0.1234567891) == "-0.123456789"


def _write_extrinsics(path: Path, T: RigidTransform) -> Path:
    path.write_text(dump_yaml({"T_camera_laser": [[float(v) for v in row] for row in T.matrix]}))
    return path


def test_export_tf_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from lasertherm.cli.main import main

    ext = _write_extrinsics(tmp_path / "extrinsics.yaml", T_KNOWN)
    assert main(["export-tf", str(ext), "--format", "ros1"]) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.startswith("rosrun tf2_ros static_transform_publisher ")]
    assert len(lines) == 2
    for line in lines:
        tf = transform_from_ros1_args(line.split()[3:])
        assert (tf.parent, tf.child) == ("thermal_optical_frame", "laser")
        assert _close(tf.T_parent_child, T_KNOWN, 1e-8)

    out_file = tmp_path / "tf" / "camera_in_laser.txt"
    rc = main(
        ["export-tf", str(ext), "--format", "ros2", "--invert", "--parent", "base_laser", "-o", str(out_file)]
    )
    assert rc == 0
    printed = capsys.readouterr().out
    assert out_file.read_text() == printed
    cmd = printed.splitlines()[-1].split()
    assert cmd[:4] == ["ros2", "run", "tf2_ros", "static_transform_publisher"]
    tf = transform_from_ros2_args(cmd[4:])
    assert (tf.parent, tf.child) == ("base_laser", "thermal_optical_frame")
    assert _close(tf.T_parent_child, T_KNOWN.inverse(), 1e-8)

    assert main(["export-tf", str(ext), "--format", "urdf", "--child", "r2000"]) == 0
    _, _, parent, child = _urdf_origin(capsys.readouterr().out)
    assert (parent, child) == ("thermal_optical_frame", "r2000")

    assert main(["export-tf", str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing.yaml" in err


HOSTILE_FRAMES = [
    "thermal;touch${IFS}/tmp/x;#",
    "$(touch /tmp/x)",
    "`id`",
    "a b",
    "thermal'",
    'x"y',
    "cam|sh",
    "cam>out",
    "cam&",
    "cam\nrm",
    "",
    "/thermal",  # tf2 refuses a leading slash
    "thermal/",
    "a//b",
    "1cam",
    "cam-front",
    "kamera_\u00e4",
]


@pytest.mark.parametrize("name", HOSTILE_FRAMES)
def test_frame_names_follow_ros_rules(name: str) -> None:
    with pytest.raises(InputError, match="not a valid ROS frame id"):
        validate_frame_id(name)
    with pytest.raises(InputError, match="not a valid ROS frame id"):
        static_transform(T_KNOWN, camera_frame=name)


@pytest.mark.parametrize("name", ["thermal_optical_frame", "optris", "r2000/cam_front", "Cam_1", "a/_b/2"])
def test_valid_frame_names_pass(name: str) -> None:
    assert validate_frame_id(name) == name
    tf = static_transform(T_KNOWN, camera_frame=name)
    for line in export_text(tf).splitlines():
        words = shlex.split(line) if line.startswith(("rosrun ", "ros2 run ")) else []
        if words:
            parent = words[words.index("--frame-id") + 1] if "--frame-id" in words else words[-2]
            assert parent == name


def test_printed_commands_are_shell_quoted_words(tmp_path: Path) -> None:
    """shell_command (used for every printed command) gives a POSIX shell back the same words, and a hostile
    word stays a word: run by sh, nothing is executed (no file appears)."""
    words = [
        "static_transform_publisher",
        "0.1",
        *[w for w in HOSTILE_FRAMES if w and "\n" not in w],
        "laser",
    ]
    line = shell_command(words)
    res = subprocess.run(
        ["sh", "-c", 'printf "%s\\n" ' + line], capture_output=True, text=True, check=True, cwd=tmp_path
    )
    assert res.stdout.splitlines() == words
    assert list(tmp_path.iterdir()) == []
    assert shell_command(["a b", "c;d", "e"]) == "'a b' 'c;d' e"
    assert shlex.split(shell_command(words)) == words


def test_export_tf_takes_the_frame_names_from_the_extrinsics_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lasertherm.cli.main import main
    from lasertherm.io.extrinsics_yaml import extrinsics_to_dict, save_extrinsics

    ext = tmp_path / "extrinsics.yaml"
    save_extrinsics(
        ext, extrinsics_to_dict(T_KNOWN, camera_frame="optris_optical_frame", laser_frame="r2000")
    )
    assert main(["export-tf", str(ext), "--format", "ros2"]) == 0
    tf = transform_from_ros2_args(capsys.readouterr().out.splitlines()[-1].split()[4:])
    assert (tf.parent, tf.child) == ("optris_optical_frame", "r2000")
    assert main(["export-tf", str(ext), "--format", "ros2", "--invert"]) == 0
    tf = transform_from_ros2_args(capsys.readouterr().out.splitlines()[-1].split()[4:])
    assert (tf.parent, tf.child) == ("r2000", "optris_optical_frame")
    assert main(["export-tf", str(ext), "--format", "ros2", "--parent", "cam"]) == 0
    tf = transform_from_ros2_args(capsys.readouterr().out.splitlines()[-1].split()[4:])
    assert (tf.parent, tf.child) == ("cam", "r2000")
    # A hostile name in a (hand-edited) extrinsics file is refused with one line, nothing printed to run.
    text = ext.read_text().replace("parent: optris_optical_frame", "parent: 'thermal;touch${IFS}/tmp/x;#'")
    ext.write_text(text)
    assert main(["export-tf", str(ext)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "not a valid ROS frame id" in err
