"""``sensor_msgs/LaserScan`` and ``sensor_msgs/Image`` read straight from their serialised bytes (ROS 1, CDR).

rosbags builds a deserialiser for each message type of each opened bag (≈ 20 ms for ``LaserScan``, ≈ 8 ms
for ``Image`` of CPU time, every time a bag is opened) and then ≈ 35 µs per message; ``lasertherm fuse``
opens a bag once per stream and reads every message of both streams. These readers take the fields of the
two fixed layouts with :mod:`struct` and :func:`numpy.frombuffer` (no copy of the arrays) into small objects
with the attribute names of the deserialised message, so :func:`lasertherm.io.bag_messages.scan_from_msg`
and :func:`lasertherm.io.bag_messages.image_array` read them unchanged (tests/io/test_wire_readers.py: the
same scans and frames as from rosbags' messages, for ROS 1 and for CDR in both byte orders). They are used
only for connections whose definition is the standard one (:data:`LASER_SCAN_ROS1_MD5`, ... in
:meth:`lasertherm.io.bags.BagReader.scans`); anything else goes through the deserialiser.

Layouts. ROS 1 (no alignment): header ``uint32 seq, uint32 secs, uint32 nsecs, string frame_id`` (``uint32``
length, bytes). CDR: a 4-byte encapsulation header (byte 1: 1 little-endian, 0 big-endian), then, aligned
relative to the bytes after it, ``int32 sec, uint32 nanosec``, ``string frame_id`` (``uint32`` length with
the terminating NUL). ``LaserScan``: seven ``float32`` (``angle_min, angle_max, angle_increment,
time_increment, scan_time, range_min, range_max``), ``float32[] ranges``, ``float32[] intensities`` (each a
``uint32`` count and the values). ``Image``: ``uint32 height, uint32 width, string encoding, uint8
is_bigendian, uint32 step, uint8[] data``.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError

__all__ = [
    "IMAGE_ROS1_MD5",
    "IMAGE_ROS2_RIHS01",
    "LASER_SCAN_ROS1_MD5",
    "LASER_SCAN_ROS2_RIHS01",
    "WireHeader",
    "WireImage",
    "WireLaserScan",
    "read_image_cdr",
    "read_image_ros1",
    "read_laser_scan_cdr",
    "read_laser_scan_ros1",
]

#: md5sum of the ROS 1 definition of ``sensor_msgs/LaserScan`` the layout above is for.
LASER_SCAN_ROS1_MD5 = "90c7ef2dc6895d81024acba2ac42f369"
#: md5sum of the ROS 1 definition of ``sensor_msgs/Image``.
IMAGE_ROS1_MD5 = "060021388200f6f0f447d0fcd9c64743"
#: Type hash (REP-2011) of the ROS 2 definition ``sensor_msgs/msg/LaserScan``.
LASER_SCAN_ROS2_RIHS01 = "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"
#: Type hash (REP-2011) of the ROS 2 definition ``sensor_msgs/msg/Image``.
IMAGE_ROS2_RIHS01 = "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"


@dataclass(frozen=True)
class WireStamp:
    """``header.stamp`` as rosbags names it (``sec``, ``nanosec``)."""

    sec: int
    nanosec: int


@dataclass(frozen=True)
class WireHeader:
    """``std_msgs/Header`` as read from the bytes (``seq`` is ROS 1's, 0 in ROS 2)."""

    stamp: WireStamp
    frame_id: str
    seq: int = 0


@dataclass(frozen=True)
class WireLaserScan:
    """The fields of one serialised ``sensor_msgs/LaserScan``; ``ranges`` and ``intensities`` are float32
    views of the message's bytes (read-only)."""

    header: WireHeader
    angle_min: float
    angle_max: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    ranges: npt.NDArray[np.float32]
    intensities: npt.NDArray[np.float32]


@dataclass(frozen=True)
class WireImage:
    """The fields of one serialised ``sensor_msgs/Image``; ``data`` is a uint8 view of the message's bytes."""

    header: WireHeader
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: npt.NDArray[np.uint8]


class _Cursor:
    """Reads fields in order from byte ``base`` of ``b`` in byte order ``e``; ``align``: CDR (aligned
    relative to ``base``)."""

    def __init__(self, b: bytes, e: str, align: bool, base: int = 0) -> None:
        self.b, self.e, self.align, self.base, self.off = b, e, align, base, base

    def _pad(self, size: int) -> None:
        self.off += -(self.off - self.base) % size

    def _at(self, size: int) -> int:
        if self.align:
            self._pad(size)
        off = self.off
        if off + size > len(self.b):
            raise ValueError(f"the message ends at byte {len(self.b)}, a field needs {off + size}")
        self.off += size
        return off

    def u32(self) -> int:
        off = self._at(4)
        return int(struct.unpack_from(self.e + "I", self.b, off)[0])

    def i32(self) -> int:
        off = self._at(4)
        return int(struct.unpack_from(self.e + "i", self.b, off)[0])

    def u8(self) -> int:
        return int(self.b[self._at(1)])

    def f32s(self, n: int) -> tuple[float, ...]:
        off = self._at(4)
        self.off = off + 4 * n
        if self.off > len(self.b):
            raise ValueError(f"the message ends at byte {len(self.b)}, {n} float32 need {self.off}")
        return tuple(float(v) for v in struct.unpack_from(f"{self.e}{n}f", self.b, off))

    def string(self) -> str:
        n = self.u32()
        if self.off + n > len(self.b):
            raise ValueError(f"a string of {n} bytes in a message of {len(self.b)}")
        raw = self.b[self.off : self.off + n]
        self.off += n
        if self.align:  # CDR: the length counts the terminating NUL
            if n < 1 or raw[-1] != 0:
                raise ValueError("a string without its terminating NUL")
            raw = raw[:-1]
        return raw.decode("utf-8")

    def array(self, dtype: str, itemsize: int) -> npt.NDArray[Any]:
        n = self.u32()
        if self.align and itemsize > 1:
            self._pad(itemsize)
        end = self.off + n * itemsize
        if end > len(self.b):
            raise ValueError(f"{n} elements of {itemsize} bytes in a message of {len(self.b)}")
        out: npt.NDArray[Any] = np.frombuffer(self.b, dtype=dtype, count=n, offset=self.off)
        self.off = end
        return out

    def header(self) -> WireHeader:
        if self.align:
            sec, nanosec = self.i32(), self.u32()
            return WireHeader(WireStamp(sec, nanosec), self.string())
        seq, secs, nsecs = self.u32(), self.u32(), self.u32()
        return WireHeader(WireStamp(secs, nsecs), self.string(), seq)

    def done(self) -> None:
        """The whole message read (CDR: up to 3 bytes of padding may follow)."""
        rest = len(self.b) - self.off
        if rest > (3 if self.align else 0):
            raise ValueError(f"{rest} bytes after the message")


def _cursor_ros1(buf: bytes | bytearray | memoryview) -> _Cursor:
    return _Cursor(bytes(buf), "<", align=False)


def _cursor_cdr(buf: bytes | bytearray | memoryview) -> _Cursor:
    b = bytes(buf)
    if len(b) < 4 or b[0] != 0 or b[1] not in (0, 1):
        raise ValueError("not a plain CDR encapsulation header")
    return _Cursor(b, "<" if b[1] == 1 else ">", align=True, base=4)


def _laser_scan(c: _Cursor) -> WireLaserScan:
    header = c.header()
    a_min, a_max, a_inc, t_inc, scan_time, r_min, r_max = c.f32s(7)
    ranges = c.array(c.e + "f4", 4)
    intensities = c.array(c.e + "f4", 4)
    c.done()
    return WireLaserScan(header, a_min, a_max, a_inc, t_inc, scan_time, r_min, r_max, ranges, intensities)


def _image(c: _Cursor) -> WireImage:
    header = c.header()
    height, width = c.u32(), c.u32()
    encoding = c.string()
    is_bigendian = c.u8()
    step = c.u32()
    data = c.array("u1", 1)
    c.done()
    return WireImage(header, height, width, encoding, is_bigendian, step, data)


_T = TypeVar("_T")


def _read(
    kind: str,
    parse: Callable[[_Cursor], _T],
    cursor: Callable[[bytes | bytearray | memoryview], _Cursor],
    buf: bytes | bytearray | memoryview,
) -> _T:
    try:
        return parse(cursor(buf))
    except (struct.error, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"a {kind} that cannot be read ({err})") from err


def read_laser_scan_ros1(buf: bytes | bytearray | memoryview) -> WireLaserScan:
    """The fields of a serialised ROS 1 ``sensor_msgs/LaserScan``. Raises :class:`InputError` when the
    bytes are not one such message (cut, or longer than the message)."""
    return _read("sensor_msgs/LaserScan", _laser_scan, _cursor_ros1, buf)


def read_laser_scan_cdr(buf: bytes | bytearray | memoryview) -> WireLaserScan:
    """The fields of a CDR-serialised ROS 2 ``sensor_msgs/msg/LaserScan`` (either byte order)."""
    return _read("sensor_msgs/LaserScan", _laser_scan, _cursor_cdr, buf)


def read_image_ros1(buf: bytes | bytearray | memoryview) -> WireImage:
    """The fields of a serialised ROS 1 ``sensor_msgs/Image``. Raises :class:`InputError` when the bytes
    are not one such message."""
    return _read("sensor_msgs/Image", _image, _cursor_ros1, buf)


def read_image_cdr(buf: bytes | bytearray | memoryview) -> WireImage:
    """The fields of a CDR-serialised ROS 2 ``sensor_msgs/msg/Image`` (either byte order)."""
    return _read("sensor_msgs/Image", _image, _cursor_cdr, buf)
