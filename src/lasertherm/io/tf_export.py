"""Export the extrinsic calibration as ROS TF: URDF joint, ``static_transform_publisher`` (ROS 1, ROS 2).

Pure text generation: no ROS import. Conventions (docs/conventions.md): ``T_camera_laser`` maps laser points
into the thermal camera optical frame, ``p_camera = T_camera_laser @ p_laser``; it is also the pose of the
laser frame *in* the camera frame. TF and URDF describe a child frame in its parent, so

- parent = camera optical frame, child = laser  (default): the published transform is ``T_camera_laser``;
- parent = laser, child = camera optical frame (``laser_is_child=False``): it is ``T_laser_camera =
  inv(T_camera_laser)``.

The numbers are given as

- URDF ``<origin xyz rpy>``: ``xyz`` = translation, ``rpy`` = fixed-axis roll (x), pitch (y), yaw (z) with
  ``R = Rz(yaw) Ry(pitch) Rx(roll)``;
- ROS 1 ``tf2_ros static_transform_publisher x y z yaw pitch roll parent child`` (note yaw first, as tf2_ros
  reads it: ``setRPY(argv[6], argv[5], argv[4])``) or ``x y z qx qy qz qw parent child``;
- ROS 2 (Humble and later) ``static_transform_publisher --x .. --y .. --z .. --qx .. --qy .. --qz .. --qw ..
  --frame-id parent --child-frame-id child`` (flags; the positional form is deprecated there).

A camera looking along the laser's +x axis has ``T_camera_laser`` at pitch = -90° exactly, where roll and yaw
are not unique (gimbal lock). The rpy numbers printed then still reproduce the rotation, but the quaternion
form is the one to prefer; the outputs say so when ``|pitch|`` is within 1° of 90°.
"""

from __future__ import annotations

import math
import re
import shlex
import warnings
from dataclasses import dataclass

from lasertherm.errors import InputError
from lasertherm.geometry.transforms import Array, RigidTransform

DEFAULT_CAMERA_FRAME = "thermal_optical_frame"
DEFAULT_LASER_FRAME = "laser"
FORMATS = ("urdf", "ros1", "ros2", "all")

_GIMBAL_MARGIN_RAD = math.radians(1.0)


#: A ROS graph resource name (wiki.ros.org/Names) as tf2 wants a frame id: a letter, then letters, digits,
#: ``_`` or ``/`` (namespaces), without a leading ``/`` (tf2 refuses it), ``//`` or a trailing ``/``.
_FRAME_ID = re.compile(r"[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z0-9_]+)*")


def validate_frame_id(name: str, what: str = "TF") -> str:
    """``name`` if it is a valid ROS TF frame id (:data:`_FRAME_ID`), else :class:`InputError`.

    A name that comes from a bag (``header.frame_id``) ends up in printed shell commands and launch files;
    this refuses anything but the characters ROS names may have (so ``thermal;touch /tmp/x`` never runs).
    """
    if not isinstance(name, str) or _FRAME_ID.fullmatch(name) is None:
        hint = "; drop the leading '/' (tf2 refuses it)" if isinstance(name, str) and name[:1] == "/" else ""
        raise InputError(
            f"{what} frame name {name!r} is not a valid ROS frame id (a letter, then letters, digits, '_' or "
            f"'/'){hint}; give a name like thermal_optical_frame or laser"
        )
    return name


def frame_from_header(frame_id: str, default: str, what: str, option: str) -> str:
    """The TF frame name a message's ``header.frame_id`` gives: empty -> ``default``; one leading ``/``
    (tf1-era bags) dropped, as tf2 does; anything else invalid -> :class:`InputError` naming ``option``."""
    name = frame_id[1:] if frame_id.startswith("/") and not frame_id.startswith("//") else frame_id
    if not name:
        return default
    try:
        return validate_frame_id(name, what)
    except InputError as err:
        raise InputError(
            f"the bag's {what} header.frame_id {frame_id!r} is not a valid ROS frame id (a letter, then "
            f"letters, digits, '_' or '/'); pass {option} NAME"
        ) from err


def _check_frame(name: str, what: str) -> str:
    return validate_frame_id(name, what)


def shell_command(args: list[str]) -> str:
    """``args`` as one POSIX shell command line, each word quoted where needed (:func:`shlex.quote`)."""
    return " ".join(shlex.quote(a) for a in args)


def fmt_number(value: float, decimals: int = 9) -> str:
    """A float as fixed-point text with trailing zeros removed (``-0`` printed as ``0``)."""
    text = f"{value:.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "", "-") else text


@dataclass(frozen=True)
class StaticTransform:
    """The pose of frame ``child`` in frame ``parent``: ``T_parent_child`` (``p_parent = T @ p_child``)."""

    parent: str
    child: str
    T_parent_child: RigidTransform

    def __post_init__(self) -> None:
        _check_frame(self.parent, "parent")
        _check_frame(self.child, "child")
        if self.parent == self.child:
            raise InputError(f"parent and child frame are both {self.parent!r}; give two different names")

    @property
    def xyz(self) -> Array:
        """(3,) translation of the child origin in the parent frame, metres."""
        return self.T_parent_child.t.copy()

    @property
    def rpy(self) -> Array:
        """(3,) fixed-axis ``(roll, pitch, yaw)``, radians, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

        At gimbal lock (``|pitch| = 90°``) yaw is set to 0 and roll absorbs the rest (still exact).
        """
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Gimbal lock detected")
            _, rpy = self.T_parent_child.as_xyz_rpy()
        return rpy

    @property
    def quaternion(self) -> Array:
        """(4,) ROS-order ``(qx, qy, qz, qw)``, ``qw >= 0``."""
        return self.T_parent_child.as_quaternion()

    @property
    def near_gimbal_lock(self) -> bool:
        """True when ``|pitch|`` is within 1° of 90°: prefer the quaternion form."""
        return bool(abs(abs(float(self.rpy[1])) - math.pi / 2) < _GIMBAL_MARGIN_RAD)

    def inverse(self) -> StaticTransform:
        """The same relation seen the other way round (parent and child swapped)."""
        return StaticTransform(self.child, self.parent, self.T_parent_child.inverse())


def static_transform(
    T_camera_laser: RigidTransform,
    *,
    camera_frame: str = DEFAULT_CAMERA_FRAME,
    laser_frame: str = DEFAULT_LASER_FRAME,
    laser_is_child: bool = True,
) -> StaticTransform:
    """The TF relation of the calibration: laser in camera (default) or camera in laser."""
    tf = StaticTransform(camera_frame, laser_frame, T_camera_laser)
    return tf if laser_is_child else tf.inverse()


def _gimbal_note(tf: StaticTransform, prefix: str) -> list[str]:
    if not tf.near_gimbal_lock:
        return []
    return [
        (
            f"{prefix}pitch is within 1 deg of +-90 deg (gimbal lock): roll/yaw are not unique; "
            "prefer the quaternion form"
        )
    ]


def urdf_joint(tf: StaticTransform, joint_name: str | None = None, decimals: int = 9) -> str:
    """A URDF fixed-joint snippet (``<joint type="fixed">``, ``<origin xyz rpy>`` of child in parent)."""
    name = joint_name or node_name(tf)
    _check_frame(name, "joint")
    xyz = " ".join(fmt_number(float(v), decimals) for v in tf.xyz)
    rpy = " ".join(fmt_number(float(v), decimals) for v in tf.rpy)
    lines = [
        f'<!-- pose of {tf.child} in {tf.parent}; add <link name="{tf.child}"/> if it is not defined yet -->',
        *[f"<!-- {line} -->" for line in _gimbal_note(tf, "")],
        f'<joint name="{name}" type="fixed">',
        f'  <parent link="{tf.parent}"/>',
        f'  <child link="{tf.child}"/>',
        f'  <origin xyz="{xyz}" rpy="{rpy}"/>',
        "</joint>",
    ]
    return "\n".join(lines) + "\n"


def ros1_args(tf: StaticTransform, rotation: str = "rpy", decimals: int = 9) -> list[str]:
    """Arguments of ROS 1 ``tf2_ros static_transform_publisher``.

    ``rotation="rpy"``: ``x y z yaw pitch roll parent child``; ``"quaternion"``: ``x y z qx qy qz qw parent
    child``.
    """
    xyz = [fmt_number(float(v), decimals) for v in tf.xyz]
    if rotation == "rpy":
        roll, pitch, yaw = (float(v) for v in tf.rpy)
        rot = [fmt_number(yaw, decimals), fmt_number(pitch, decimals), fmt_number(roll, decimals)]
    elif rotation == "quaternion":
        rot = [fmt_number(float(v), decimals) for v in tf.quaternion]
    else:
        raise InputError(f"rotation must be 'rpy' or 'quaternion', got {rotation!r}")
    return [*xyz, *rot, tf.parent, tf.child]


def ros2_args(tf: StaticTransform, rotation: str = "quaternion", decimals: int = 9) -> list[str]:
    """Flag arguments of ROS 2 (Humble+) ``tf2_ros static_transform_publisher``."""
    args: list[str] = []
    for flag, v in zip(("--x", "--y", "--z"), tf.xyz, strict=True):
        args += [flag, fmt_number(float(v), decimals)]
    if rotation == "quaternion":
        for flag, v in zip(("--qx", "--qy", "--qz", "--qw"), tf.quaternion, strict=True):
            args += [flag, fmt_number(float(v), decimals)]
    elif rotation == "rpy":
        for flag, v in zip(("--roll", "--pitch", "--yaw"), tf.rpy, strict=True):
            args += [flag, fmt_number(float(v), decimals)]
    else:
        raise InputError(f"rotation must be 'rpy' or 'quaternion', got {rotation!r}")
    return [*args, "--frame-id", tf.parent, "--child-frame-id", tf.child]


def node_name(tf: StaticTransform) -> str:
    """A ROS node / URDF joint name for the relation: ``<parent>_to_<child>`` with ``/`` as ``_``."""
    return f"{tf.parent}_to_{tf.child}".replace("/", "_")


def ros1_text(tf: StaticTransform, decimals: int = 9) -> str:
    """ROS 1 commands (rpy and quaternion forms) and a launch-file ``<node>`` line, ready to paste."""
    rpy = shell_command(ros1_args(tf, "rpy", decimals))
    quat = shell_command(ros1_args(tf, "quaternion", decimals))
    lines = [
        f"# ROS 1: pose of {tf.child} in {tf.parent} (x y z yaw pitch roll parent child)",
        *_gimbal_note(tf, "# "),
        f"rosrun tf2_ros static_transform_publisher {rpy}",
        "# the same as a quaternion (x y z qx qy qz qw parent child)",
        f"rosrun tf2_ros static_transform_publisher {quat}",
        "# in a launch file",
        (
            f'<node pkg="tf2_ros" type="static_transform_publisher" '
            f'name="{node_name(tf)}" args="{" ".join(ros1_args(tf, "quaternion", decimals))}"/>'
        ),
    ]
    return "\n".join(lines) + "\n"


def ros2_text(tf: StaticTransform, decimals: int = 9) -> str:
    """The ROS 2 (Humble+) command with flag arguments, ready to paste."""
    args = shell_command(ros2_args(tf, "quaternion", decimals))
    return (
        f"# ROS 2 (Humble and later): pose of {tf.child} in {tf.parent}\n"
        f"ros2 run tf2_ros static_transform_publisher {args}\n"
    )


def export_text(tf: StaticTransform, fmt: str = "all", decimals: int = 9) -> str:
    """The export in one of :data:`FORMATS` (``all`` = URDF, ROS 1 and ROS 2, separated by blank lines)."""
    if fmt == "urdf":
        return urdf_joint(tf, decimals=decimals)
    if fmt == "ros1":
        return ros1_text(tf, decimals)
    if fmt == "ros2":
        return ros2_text(tf, decimals)
    if fmt == "all":
        return "\n".join(
            [urdf_joint(tf, decimals=decimals), ros1_text(tf, decimals), ros2_text(tf, decimals)]
        )
    raise InputError(f"unknown TF export format {fmt!r}; use one of {', '.join(FORMATS)}")


def transform_from_ros1_args(args: list[str]) -> StaticTransform:
    """Parse ROS 1 ``static_transform_publisher`` arguments back (8: rpy form, 9: quaternion form).

    Used to check the exports (round trip) and to read a transform given in that form.
    """
    try:
        if len(args) == 8:
            x, y, z, yaw, pitch, roll = (float(a) for a in args[:6])
            T = RigidTransform.from_xyz_rpy([x, y, z], [roll, pitch, yaw])
        elif len(args) == 9:
            x, y, z, qx, qy, qz, qw = (float(a) for a in args[:7])
            T = RigidTransform.from_quaternion([qx, qy, qz, qw], [x, y, z])
        else:
            raise InputError(
                f"static_transform_publisher takes 8 or 9 arguments (x y z yaw pitch roll|qx qy qz qw "
                f"parent child), got {len(args)}"
            )
    except ValueError as err:
        raise InputError(f"static_transform_publisher arguments are not numbers: {' '.join(args)}") from err
    return StaticTransform(args[-2], args[-1], T)


def transform_from_ros2_args(args: list[str]) -> StaticTransform:
    """Parse ROS 2 flag arguments back (``--x ..``, ``--qx ..`` or ``--roll ..``, ``--frame-id ..``)."""
    if len(args) % 2:
        raise InputError("ROS 2 static_transform_publisher flags come in pairs (--flag value)")
    values = dict(zip(args[::2], args[1::2], strict=True))
    try:
        xyz = [float(values.get(f"--{k}", 0.0)) for k in "xyz"]
        if any(f"--{k}" in values for k in ("qx", "qy", "qz", "qw")):
            q = [float(values.get(f"--q{k}", 1.0 if k == "w" else 0.0)) for k in "xyzw"]
            T = RigidTransform.from_quaternion(q, xyz)
        else:
            rpy = [float(values.get(f"--{k}", 0.0)) for k in ("roll", "pitch", "yaw")]
            T = RigidTransform.from_xyz_rpy(xyz, rpy)
    except ValueError as err:
        raise InputError(
            f"ROS 2 static_transform_publisher values are not numbers: {' '.join(args)}"
        ) from err
    if "--frame-id" not in values or "--child-frame-id" not in values:
        raise InputError("ROS 2 static_transform_publisher needs --frame-id and --child-frame-id")
    return StaticTransform(values["--frame-id"], values["--child-frame-id"], T)
