"""ROS 1 message -> lasertherm type conversions of the live node (pure: duck-typed rospy messages).

``sensor_msgs/LaserScan`` -> :class:`~lasertherm.sensors.LaserScan`, a serialised
``sensor_msgs/MultiEchoLaserScan`` -> the LaserScan of each beam's solid echo (read from the wire bytes),
``sensor_msgs/Image`` -> :class:`~lasertherm.sensors.ThermalFrame` (°C), and a fusion result -> the JSON
line of ``~detections``. The same conversions as for bag messages (:mod:`lasertherm.io.bag_messages`), so
the node fed by ``rosbag play`` and ``lasertherm fuse`` on the bag see the same data. Tested without ROS.
Re-exported by :mod:`lasertherm.ros.node`.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import replace
from types import SimpleNamespace
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.io.bags import header_stamp_ns, image_array, scan_from_msg
from lasertherm.sensors import LaserScan, MultiEchoScan, ThermalEncoding, ThermalFrame, decode_thermal


def stamp_ns(header: Any) -> int:
    """Integer nanoseconds of a ROS 1 header stamp (``secs``, ``nsecs``)."""
    return header_stamp_ns(header)


def scan_from_ros1(msg: Any) -> LaserScan:
    """A :class:`LaserScan` from a ROS 1 ``sensor_msgs/LaserScan`` (ranges kept as they come, REP-117);
    the same conversion as for bag messages."""
    return scan_from_msg(msg)


def multi_echo_scan_from_ros1_bytes(buf: bytes | bytearray | memoryview) -> LaserScan:
    """A :class:`LaserScan` from a serialised ROS 1 ``sensor_msgs/MultiEchoLaserScan``: per beam the echo on
    a solid surface (:meth:`lasertherm.sensors.MultiEchoScan.solid_echo`), exactly as ``fuse`` reads the
    message (:func:`lasertherm.io.bags.scan_from_msg`).

    Read straight from the bytes (header, seven float32, then per beam ``uint32 n`` and ``n`` float32 for the
    ranges and again for the intensities): genpy builds one ``LaserEcho`` object per beam, about 20 ms for
    3600 beams, more than a 50 Hz scanner leaves; this takes about 1 ms. Raises :class:`InputError` on a cut
    or malformed message.
    """
    b = bytes(buf)
    try:
        _seq, secs, nsecs, n_frame = struct.unpack_from("<4I", b, 0)
        off = 16 + n_frame
        frame_id = b[16:off].decode("utf-8")
        angle_min, _amax, angle_inc, time_inc, scan_time, range_min, range_max = struct.unpack_from(
            "<7f", b, off
        )
        off += 28
        ranges, off = _echo_matrix(b, off, np.nan)
        intensities, off = _echo_matrix(b, off, 0.0)
    except (struct.error, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"a sensor_msgs/MultiEchoLaserScan that cannot be read ({err})") from err
    n_e = max(ranges.shape[1], 1)
    r = np.full((ranges.shape[0], n_e), np.nan)
    r[:, : ranges.shape[1]] = ranges
    it = np.zeros((r.shape[0], n_e if intensities.shape[0] == r.shape[0] else 0))
    if it.shape[1]:
        k = min(intensities.shape[1], n_e)
        it[:, :k] = intensities[:, :k]
    solid = MultiEchoScan(
        stamp_ns=secs * 1_000_000_000 + nsecs,
        angle_min=float(angle_min),
        angle_increment=float(angle_inc),
        ranges=r,
        intensities=it,
        range_min=float(range_min),
        range_max=float(range_max),
        frame_id=frame_id,
    ).solid_echo()
    return replace(
        solid,
        time_increment=float(time_inc) if math.isfinite(time_inc) else 0.0,
        scan_time=float(scan_time) if math.isfinite(scan_time) else 0.0,
    )


def _echo_matrix(b: bytes, off: int, fill: float) -> tuple[npt.NDArray[np.float64], int]:
    """A ``LaserEcho[]`` at byte ``off``: ``(beams, most echoes)`` float64 (``fill`` where a beam has fewer;
    the missing intensities 0 as :func:`lasertherm.io.bags.multi_echo_from_msg` leaves them) and the offset
    after it."""
    (n,) = struct.unpack_from("<I", b, off)
    off += 4
    if n > len(b):
        raise ValueError(f"{n} beams in a message of {len(b)} bytes")
    counts = np.empty(n, dtype=np.int64)
    unpack = struct.Struct("<I").unpack_from
    base, word = off, off
    for i in range(n):  # the counts chain the offsets: one pass, no objects
        (c,) = unpack(b, word)
        counts[i] = c
        word += 4 + 4 * c
    if word > len(b):
        raise ValueError("the echoes run past the end of the message")
    words = np.frombuffer(b, dtype="<f4", count=(word - base) // 4, offset=base)
    width = int(counts.max()) if n else 0
    out = np.full((n, width), fill)
    if n and width:
        ends = np.cumsum(counts + 1)  # word index after each beam's echoes (its count word included)
        beam = np.repeat(np.arange(n), counts)
        k = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)  # echo index
        out[beam, k] = words[ends[beam] - counts[beam] + k]
    return out, word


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
