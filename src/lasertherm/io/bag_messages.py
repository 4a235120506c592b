"""ROS message -> lasertherm type conversions shared by the bag readers and the live ROS 1 node.

Header stamps as integer nanoseconds (:func:`header_stamp_ns`, rosbags/ROS 2 or rospy spelling), the pixel
array of a ``sensor_msgs/Image`` with its size checks (:func:`image_array`, refused above
:data:`MAX_IMAGE_PIXELS` before any array is built), and ``sensor_msgs/LaserScan`` /
``MultiEchoLaserScan`` as :class:`~lasertherm.sensors.LaserScan` / :class:`~lasertherm.sensors.MultiEchoScan`.
The message type names the readers accept are :data:`SCAN_TYPES`, :data:`IMAGE_TYPES` and
:data:`CAMERA_INFO_TYPES`. Re-exported by :mod:`lasertherm.io.bags`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.errors import EncodingError
from lasertherm.sensors import LaserScan, MultiEchoScan

SCAN_TYPES = ("sensor_msgs/msg/LaserScan", "sensor_msgs/msg/MultiEchoLaserScan")
IMAGE_TYPES = ("sensor_msgs/msg/Image",)
CAMERA_INFO_TYPES = ("sensor_msgs/msg/CameraInfo",)

_DTYPES: dict[str, tuple[Any, int]] = {
    "mono8": (np.uint8, 1),
    "8uc1": (np.uint8, 1),
    "mono16": (np.uint16, 1),
    "16uc1": (np.uint16, 1),
    "32fc1": (np.float32, 1),
    "bgr8": (np.uint8, 3),
    "rgb8": (np.uint8, 3),
    "8uc3": (np.uint8, 3),
}


#: Largest image a bag may hold (pixels): refused before any pixel array is built (docs/bad-input.md).
MAX_IMAGE_PIXELS = 40_000_000


def header_stamp_ns(header: Any) -> int:
    """Integer ns of a header stamp: rosbags / ROS 2 (``sec``, ``nanosec``) or rospy (``secs``, ``nsecs``)."""
    st = header.stamp
    if hasattr(st, "secs"):
        return int(st.secs) * 1_000_000_000 + int(st.nsecs)
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def image_array(msg: Any) -> tuple[npt.NDArray[Any], str]:
    """The pixel array ``(H, W)`` or ``(H, W, 3)`` of a ``sensor_msgs/Image`` and its encoding.

    Handles ``step`` padding and big-endian 16-bit data. Raises :class:`EncodingError` for an unknown
    encoding or a data size that does not match ``height * step``.
    """
    enc = str(msg.encoding)
    key = enc.lower()
    if key not in _DTYPES:
        raise EncodingError(
            f"image encoding {enc!r} is not supported; use one of mono8, mono16, 16UC1, 32FC1, bgr8, rgb8"
        )
    dtype, channels = _DTYPES[key]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h * w > MAX_IMAGE_PIXELS:
        raise EncodingError(
            f"image message declares {w}x{h} pixels, more than the {MAX_IMAGE_PIXELS // 1_000_000} MP any "
            "thermal or NoIR camera makes; the bag is damaged or not a camera recording"
        )
    itemsize = np.dtype(dtype).itemsize
    data = np.asarray(msg.data, dtype=np.uint8)
    if h <= 0 or w <= 0 or step < w * channels * itemsize or data.size < h * step:
        raise EncodingError(
            f"image message of {data.size} bytes does not hold {w}x{h} {enc} pixels (step {step})"
        )
    rows = data[: h * step].reshape(h, step)[:, : w * channels * itemsize]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    arr = np.ascontiguousarray(rows).view(dt).reshape(h, w, channels) if channels > 1 else None
    if arr is None:
        arr = np.ascontiguousarray(rows).view(dt).reshape(h, w)
    return arr.astype(np.dtype(dtype).newbyteorder("="), copy=False), enc


def multi_echo_from_msg(msg: Any) -> MultiEchoScan:
    """A :class:`MultiEchoScan` from a ``sensor_msgs/MultiEchoLaserScan`` (``ranges``: one ``LaserEcho``
    with ``echoes`` per beam; missing echoes are NaN)."""
    echoes = [np.asarray(e.echoes, dtype=np.float64) for e in msg.ranges]
    inten = [np.asarray(e.echoes, dtype=np.float64) for e in msg.intensities]
    n_e = max([e.size for e in echoes] + [1])
    r = np.full((len(echoes), n_e), np.nan)
    for i, e in enumerate(echoes):
        r[i, : e.size] = e
    it = np.zeros((len(echoes), n_e if len(inten) == len(echoes) else 0))
    if it.shape[1]:
        for i, e in enumerate(inten):
            it[i, : min(e.size, n_e)] = e[:n_e]
    return MultiEchoScan(
        stamp_ns=header_stamp_ns(msg.header),
        angle_min=float(msg.angle_min),
        angle_increment=float(msg.angle_increment),
        ranges=r,
        intensities=it,
        range_min=float(msg.range_min),
        range_max=float(msg.range_max),
        frame_id=str(msg.header.frame_id),
    )


def scan_from_msg(msg: Any) -> LaserScan:
    """A :class:`LaserScan` from a ``sensor_msgs/LaserScan`` (rosbags, ROS 2 or rospy message), or from a
    ``sensor_msgs/MultiEchoLaserScan``: per beam the echo on a solid surface, the last one
    (:meth:`MultiEchoScan.solid_echo`; smoke, dust and glass give the earlier echoes)."""
    if len(msg.ranges) and hasattr(msg.ranges[0], "echoes"):
        solid = multi_echo_from_msg(msg).solid_echo()
        return dataclasses.replace(
            solid,
            time_increment=_finite_or_zero(getattr(msg, "time_increment", 0.0)),
            scan_time=_finite_or_zero(getattr(msg, "scan_time", 0.0)),
        )
    return LaserScan(
        stamp_ns=header_stamp_ns(msg.header),
        angle_min=float(msg.angle_min),
        angle_increment=float(msg.angle_increment),
        ranges=np.asarray(msg.ranges, dtype=np.float64),
        intensities=np.asarray(msg.intensities, dtype=np.float64),
        range_min=float(msg.range_min),
        range_max=float(msg.range_max),
        frame_id=str(msg.header.frame_id),
        time_increment=_finite_or_zero(getattr(msg, "time_increment", 0.0)),
        scan_time=_finite_or_zero(getattr(msg, "scan_time", 0.0)),
    )


def _finite_or_zero(value: Any) -> float:
    """A message's ``time_increment``/``scan_time`` as a float; NaN/Inf (broken drivers) read as 0."""
    v = float(value)
    return v if np.isfinite(v) else 0.0
