"""The extrinsics YAML: what ``calibrate-extrinsics`` (and ``solve-pnp``) write and ``fuse`` reads.

Reading (:func:`load_extrinsics`) accepts any YAML mapping with a ``T_camera_laser`` key (a 4×4 row-major
nested list, or 16 numbers). Writing (:func:`extrinsics_to_dict`) gives the full mapping of issue 6:

``T_camera_laser`` (4×4), ``rvec_camera_laser`` / ``tvec_camera_laser`` (OpenCV), ``q_camera_laser``
``(x, y, z, w)``, ``laser_in_camera`` and ``camera_in_laser`` (URDF ``xyz`` / ``rpy``, child in parent),
``sigma`` (rotation about the camera axes in degrees, translation in mm), ``residuals``, ``poses_used`` /
``poses_rejected``, ``method``, ``tool_version``, ``date``, ``command_line`` and ready
``static_transform_publisher`` commands for ROS 1 and ROS 2.
"""

from __future__ import annotations

import datetime as _dt
import os
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm import __version__
from lasertherm.errors import InputError
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.files import dump_yaml, load_yaml, write_text_atomic
from lasertherm.io.tf_export import (
    DEFAULT_CAMERA_FRAME,
    DEFAULT_LASER_FRAME,
    ros1_args,
    ros2_args,
    shell_command,
    static_transform,
    validate_frame_id,
)


def load_extrinsics(path: str | os.PathLike[str]) -> RigidTransform:
    """``T_camera_laser`` from any YAML mapping that has the key; :class:`InputError` otherwise."""
    data = load_yaml(path, "extrinsics file")
    return extrinsics_from_dict(data, str(path))


def extrinsics_from_dict(data: dict[str, Any], source: str = "<dict>") -> RigidTransform:
    if "T_camera_laser" not in data:
        raise InputError(
            f"extrinsics file {source!r} lacks 'T_camera_laser' (a 4x4 matrix); "
            "use the output of 'lasertherm calibrate-extrinsics'"
        )
    value = data["T_camera_laser"]
    if isinstance(value, dict) and "data" in value:
        value = value["data"]
    try:
        flat = [v for row in value for v in (row if isinstance(row, list) else [row])]
    except TypeError as err:
        raise InputError(f"extrinsics file {source!r}: T_camera_laser must be a 4x4 list of numbers") from err
    if len(flat) != 16 or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in flat):
        raise InputError(f"extrinsics file {source!r}: T_camera_laser must be a 4x4 list of numbers")
    try:
        M = np.asarray(flat, dtype=np.float64).reshape(4, 4)
    except OverflowError as err:
        raise InputError(f"extrinsics file {source!r}: T_camera_laser holds a number too large") from err
    try:
        return RigidTransform.from_matrix(M)
    except InputError as err:
        raise InputError(
            f"extrinsics file {source!r}: T_camera_laser is not a rigid transform: {err}"
        ) from err


def extrinsics_frames(data: dict[str, Any], source: str = "<dict>") -> tuple[str | None, str | None]:
    """The TF frame names an extrinsics mapping stores: ``(camera_frame, laser_frame)`` from
    ``laser_in_camera`` (``parent``, ``child``), else ``camera_in_laser`` (``child``, ``parent``); None where
    the file has none (a hand-written file with just ``T_camera_laser``). Names are validated
    (:func:`lasertherm.io.tf_export.validate_frame_id`)."""
    camera = laser = None
    lic, cil = data.get("laser_in_camera"), data.get("camera_in_laser")
    if isinstance(lic, dict):
        camera, laser = lic.get("parent"), lic.get("child")
    elif isinstance(cil, dict):
        camera, laser = cil.get("child"), cil.get("parent")
    out: list[str | None] = []
    for name, what in ((camera, "camera"), (laser, "laser")):
        out.append(None if name is None else validate_frame_id(str(name), f"{source}: {what}"))
    return out[0], out[1]


def load_extrinsics_frames(path: str | os.PathLike[str]) -> tuple[RigidTransform, str | None, str | None]:
    """``(T_camera_laser, camera_frame, laser_frame)`` of an extrinsics YAML (:func:`extrinsics_frames`)."""
    data = load_yaml(path, "extrinsics file")
    return extrinsics_from_dict(data, str(path)), *extrinsics_frames(data, str(path))


def _floats(a: npt.ArrayLike) -> list[float]:
    return [float(v) for v in np.ravel(np.asarray(a, dtype=np.float64))]


def _xyz_rpy(T: RigidTransform) -> dict[str, list[float]]:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        xyz, rpy = T.as_xyz_rpy()
    return {"xyz": _floats(xyz), "rpy": _floats(rpy)}


def static_transform_publisher_line(
    T_camera_laser: RigidTransform,
    parent: str = DEFAULT_CAMERA_FRAME,
    child: str = DEFAULT_LASER_FRAME,
    ros: int = 1,
) -> str:
    """A ready ``static_transform_publisher`` command for the pose of the laser in the camera frame
    (``ros=1``: ``rosrun tf2_ros static_transform_publisher x y z qx qy qz qw parent child``; ``ros=2``: the
    Humble+ flag form)."""
    tf = static_transform(T_camera_laser, camera_frame=parent, laser_frame=child)
    if ros == 1:
        return "rosrun tf2_ros static_transform_publisher " + shell_command(ros1_args(tf, "quaternion"))
    if ros == 2:
        return "ros2 run tf2_ros static_transform_publisher " + shell_command(ros2_args(tf, "quaternion"))
    raise InputError(f"ros must be 1 or 2, got {ros!r}")


def extrinsics_to_dict(
    T_camera_laser: RigidTransform,
    *,
    sigma: Sequence[float] | npt.ArrayLike | None = None,
    residuals: dict[str, Any] | None = None,
    poses_used: Sequence[str] | None = None,
    poses_rejected: Sequence[tuple[str, str]] | None = None,
    method: str = "target",
    command_line: str | None = None,
    extra: dict[str, Any] | None = None,
    camera_frame: str = DEFAULT_CAMERA_FRAME,
    laser_frame: str = DEFAULT_LASER_FRAME,
    date: str | None = None,
) -> dict[str, Any]:
    """The full output mapping (see the module doc). ``sigma``: ``[rx, ry, rz]`` degrees about the camera
    axes then ``[tx, ty, tz]`` mm. ``date`` defaults to now (UTC, ISO 8601)."""
    rvec, tvec = T_camera_laser.as_rvec_tvec()
    out: dict[str, Any] = {
        "T_camera_laser": [_floats(row) for row in T_camera_laser.matrix],
        "rvec_camera_laser": _floats(rvec),
        "tvec_camera_laser": _floats(tvec),
        "q_camera_laser": _floats(T_camera_laser.as_quaternion()),
        "laser_in_camera": {"parent": camera_frame, "child": laser_frame, **_xyz_rpy(T_camera_laser)},
        "camera_in_laser": {
            "parent": laser_frame,
            "child": camera_frame,
            **_xyz_rpy(T_camera_laser.inverse()),
        },
    }
    if sigma is not None:
        s = _floats(sigma)
        if len(s) != 6:
            raise InputError("sigma must have 6 entries (3 rotations in degrees, 3 translations in mm)")
        out["sigma"] = {
            "rotation_deg_about_camera_xyz": s[:3],
            "translation_mm_camera_xyz": s[3:],
        }
    if residuals is not None:
        out["residuals"] = {
            k: (float(v) if isinstance(v, float | np.floating) else v) for k, v in residuals.items()
        }
    if poses_used is not None:
        out["poses_used"] = [str(p) for p in poses_used]
    if poses_rejected is not None:
        out["poses_rejected"] = [{"pose": str(p), "reason": str(r)} for p, r in poses_rejected]
    out["method"] = method
    out["tool_version"] = f"lasertherm {__version__}"
    out["date"] = date or _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()
    if command_line is not None:
        out["command_line"] = command_line
    out["static_transform_publisher"] = {
        "ros1": static_transform_publisher_line(T_camera_laser, camera_frame, laser_frame, 1),
        "ros2": static_transform_publisher_line(T_camera_laser, camera_frame, laser_frame, 2),
    }
    if extra:
        out.update(extra)
    return out


def save_extrinsics(path: str | os.PathLike[str], mapping: dict[str, Any]) -> None:
    """Write the mapping as YAML, atomically (the file appears complete or not at all)."""
    extrinsics_from_dict(mapping, str(path))  # never write a file fuse cannot read
    text = "# lasertherm extrinsic calibration: p_camera = T_camera_laser @ p_laser (docs/extrinsics.md)\n"
    write_text_atomic(path, text + dump_yaml(mapping))
