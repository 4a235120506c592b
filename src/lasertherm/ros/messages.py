"""ROS 1 message -> lasertherm type conversions of the live node (pure: duck-typed rospy messages).

``sensor_msgs/LaserScan`` -> :class:`~lasertherm.sensors.LaserScan`, a serialised
``sensor_msgs/MultiEchoLaserScan`` -> the LaserScan of each beam's solid echo (read from the wire bytes by
:func:`lasertherm.io.multi_echo_wire.multi_echo_scan_from_ros1_bytes`, the reader ``fuse`` uses too),
``sensor_msgs/Image`` -> :class:`~lasertherm.sensors.ThermalFrame` (°C), and a fusion result -> the JSON
line of ``~detections``. The same conversions as for bag messages (:mod:`lasertherm.io.bag_messages`), so
the node fed by ``rosbag play`` and ``lasertherm fuse`` on the bag see the same data. Tested without ROS.
Re-exported by :mod:`lasertherm.ros.node`.
"""

from __future__ import annotations

import json
from types import SimpleNamespace
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.io.bags import header_stamp_ns, image_array, scan_from_msg
from lasertherm.io.multi_echo_wire import multi_echo_scan_from_ros1_bytes
from lasertherm.sensors import LaserScan, ThermalEncoding, ThermalFrame, decode_thermal

__all__ = [
    "detections_line",
    "image_pixels_ros1",
    "multi_echo_scan_from_ros1_bytes",
    "scan_from_ros1",
    "stamp_ns",
    "thermal_from_ros1",
]


def stamp_ns(header: Any) -> int:
    """Integer nanoseconds of a ROS 1 header stamp (``secs``, ``nsecs``)."""
    return header_stamp_ns(header)


def scan_from_ros1(msg: Any) -> LaserScan:
    """A :class:`LaserScan` from a ROS 1 ``sensor_msgs/LaserScan`` (ranges kept as they come, REP-117);
    the same conversion as for bag messages."""
    return scan_from_msg(msg)


def image_pixels_ros1(msg: Any) -> tuple[npt.NDArray[Any], str]:
    """The pixel array and encoding of a ROS 1 ``sensor_msgs/Image`` (``data`` is ``bytes`` in rospy)."""
    data = msg.data
    buf = np.frombuffer(data, dtype=np.uint8) if isinstance(data, bytes | bytearray) else np.asarray(data)
    view = SimpleNamespace(
        encoding=msg.encoding,
        height=msg.height,
        width=msg.width,
        step=msg.step,
        is_bigendian=msg.is_bigendian,
        data=buf,
    )
    return image_array(view)


def thermal_from_ros1(msg: Any, thermal: ThermalEncoding | None = None) -> ThermalFrame:
    """A :class:`ThermalFrame` (°C) from a mono16/16UC1/32FC1 ROS 1 ``sensor_msgs/Image``."""
    pixels, encoding = image_pixels_ros1(msg)
    temperature = decode_thermal(pixels, encoding, thermal)
    return ThermalFrame(stamp_ns(msg.header), temperature, str(msg.header.frame_id))


def detections_line(result: Any) -> str:
    """The JSON text of one result: the same object as one line of ``lasertherm fuse`` output."""
    return json.dumps(result.to_json_dict(), separators=(",", ":"))
