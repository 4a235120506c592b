"""``sensor_msgs/MultiEchoLaserScan`` read straight from its serialised bytes (ROS 1 and ROS 2 CDR).

A deserialiser (genpy, rosbags) builds one ``LaserEcho`` object per beam for the ranges and again for the
intensities: 7200 objects for a 3600-beam scan, tens of milliseconds, more than a 50 Hz scanner leaves. The
readers here chain the per-beam counts in one pass and copy the echoes with numpy, without objects, and give
exactly what :func:`lasertherm.io.bag_messages.scan_from_msg` gives for the deserialised message: per beam the
echo on a solid surface (:meth:`lasertherm.sensors.MultiEchoScan.solid_echo`). Shared by ``lasertherm fuse``
(:meth:`lasertherm.io.bags.BagReader.scans`) and the live ROS 1 node (:mod:`lasertherm.ros.node`).

Layout (all fields 4-byte aligned, so past the header ROS 1 and CDR agree): header, seven float32
(``angle_min, angle_max, angle_increment, time_increment, scan_time, range_min, range_max``), then
``ranges`` and ``intensities``, each a ``uint32`` beam count and per beam ``uint32 n`` and ``n`` float32.
ROS 1 header: ``uint32 seq, secs, nsecs``, ``uint32`` length and the frame id. ROS 2 (CDR): a 4-byte
encapsulation header (byte 1: 1 little-endian, 0 big-endian), ``int32 sec, uint32 nanosec``, ``uint32``
length including the terminating NUL, the frame id, padding to 4 bytes.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.sensors import LaserScan, MultiEchoScan

__all__ = [
    "MULTI_ECHO_ROS1_MD5",
    "MULTI_ECHO_ROS2_RIHS01",
    "MultiEchoWire",
    "multi_echo_scan_from_cdr_bytes",
    "multi_echo_scan_from_ros1_bytes",
    "read_multi_echo_cdr",
    "read_multi_echo_ros1",
]

#: md5sum of the ROS 1 definition of ``sensor_msgs/MultiEchoLaserScan`` the layout above is for.
MULTI_ECHO_ROS1_MD5 = "6fefb0c6da89d7c8abe4b339f5c2f8fb"
#: Type hash (REP-2011) of the ROS 2 definition ``sensor_msgs/msg/MultiEchoLaserScan`` the layout is for.
MULTI_ECHO_ROS2_RIHS01 = "RIHS01_ba5eac341cd5bbb2701527aa4568e8baec172b69cadb9a1945d6f149d087ee48"


@dataclass(frozen=True)
class MultiEchoWire:
    """The fields of one serialised ``MultiEchoLaserScan`` as read from its bytes, before any check of their
    values (:meth:`scan` checks and converts them).

    ``ranges``: ``(beams, most echoes)`` float64, NaN where a beam has fewer; ``intensities``: the same shape
    with 0 for the missing ones, or ``(0, ...)`` when the message has none.
    """

    stamp_ns: int
    frame_id: str
    angle_min: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    ranges: npt.NDArray[np.float64]
    intensities: npt.NDArray[np.float64]

    def scan(self) -> LaserScan:
        """Per beam the echo on a solid surface (:meth:`lasertherm.sensors.MultiEchoScan.solid_echo`), as
        :func:`lasertherm.io.bag_messages.scan_from_msg` gives for the deserialised message. Raises
        :class:`InputError` for values a scan cannot have (NaN increment, ...)."""
        if self.ranges.shape[0] == 0:
            raise InputError("scan has no beams")  # as LaserScan says it for the deserialised message
        n_e = max(self.ranges.shape[1], 1)
        r = np.full((self.ranges.shape[0], n_e), np.nan)
        r[:, : self.ranges.shape[1]] = self.ranges
        it = np.zeros((r.shape[0], n_e if self.intensities.shape[0] == r.shape[0] else 0))
        if it.shape[1]:
            k = min(self.intensities.shape[1], n_e)
            it[:, :k] = self.intensities[:, :k]
        solid = MultiEchoScan(
            stamp_ns=self.stamp_ns,
            angle_min=self.angle_min,
            angle_increment=self.angle_increment,
            ranges=r,
            intensities=it,
            range_min=self.range_min,
            range_max=self.range_max,
            frame_id=self.frame_id,
        ).solid_echo()
        return replace(
            solid,
            time_increment=self.time_increment if math.isfinite(self.time_increment) else 0.0,
            scan_time=self.scan_time if math.isfinite(self.scan_time) else 0.0,
        )


def multi_echo_scan_from_ros1_bytes(buf: bytes | bytearray | memoryview) -> LaserScan:
    """A :class:`LaserScan` from a serialised ROS 1 ``sensor_msgs/MultiEchoLaserScan``: per beam the echo on
    a solid surface, exactly as :func:`lasertherm.io.bag_messages.scan_from_msg` reads the deserialised
    message. About 1 ms for 3600 beams. Raises :class:`InputError` on a cut or malformed message."""
    return read_multi_echo_ros1(buf).scan()


def multi_echo_scan_from_cdr_bytes(buf: bytes | bytearray | memoryview) -> LaserScan:
    """A :class:`LaserScan` from a CDR-serialised ROS 2 ``sensor_msgs/msg/MultiEchoLaserScan`` (as stored in
    a ``.db3`` or ``.mcap`` bag), as :func:`multi_echo_scan_from_ros1_bytes` for ROS 1."""
    return read_multi_echo_cdr(buf).scan()


def read_multi_echo_ros1(buf: bytes | bytearray | memoryview) -> MultiEchoWire:
    """The fields of a serialised ROS 1 ``MultiEchoLaserScan``. Raises :class:`InputError` when the bytes
    are not one such message (cut, or longer than the message, as rosbags refuses them)."""
    b = bytes(buf)
    try:
        _seq, secs, nsecs, n_frame = struct.unpack_from("<4I", b, 0)
        off = 16 + n_frame
        frame_id = b[16:off].decode("utf-8")
        wire, end = _read_body(b, off, "<", secs * 1_000_000_000 + nsecs, frame_id)
        if end != len(b):
            raise ValueError(f"{len(b) - end} bytes after the message")
    except (struct.error, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"a sensor_msgs/MultiEchoLaserScan that cannot be read ({err})") from err
    return wire


def read_multi_echo_cdr(buf: bytes | bytearray | memoryview) -> MultiEchoWire:
    """The fields of a CDR-serialised ROS 2 ``MultiEchoLaserScan`` (little- or big-endian). Raises
    :class:`InputError` when the bytes are not one such message (as rosbags refuses them)."""
    b = bytes(buf)
    try:
        if len(b) < 4 or b[0] != 0 or b[1] not in (0, 1):
            raise ValueError("not a plain CDR encapsulation header")
        e = "<" if b[1] == 1 else ">"
        d = b[4:]  # CDR aligns relative to the data after the encapsulation header
        sec, nanosec, n_frame = struct.unpack_from(e + "iII", d, 0)
        if n_frame < 1:
            raise ValueError("frame_id without its terminating NUL")
        frame_id = d[12 : 12 + n_frame - 1].decode("utf-8")
        off = 12 + n_frame
        off += -off % 4
        wire, end = _read_body(d, off, e, sec * 1_000_000_000 + nanosec, frame_id)
        if end + 3 < len(d):  # at most the padding to 4 bytes may follow
            raise ValueError(f"{len(d) - end} bytes after the message")
    except (struct.error, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"a sensor_msgs/MultiEchoLaserScan that cannot be read ({err})") from err
    return wire


def _read_body(b: bytes, off: int, e: str, stamp_ns: int, frame_id: str) -> tuple[MultiEchoWire, int]:
    """The fields from byte ``off`` (``angle_min``) on, in byte order ``e`` (``<`` or ``>``), and the offset
    after them."""
    angle_min, _amax, angle_inc, time_inc, scan_time, range_min, range_max = struct.unpack_from(
        e + "7f", b, off
    )
    ranges, off = _echo_matrix(b, off + 28, np.nan, e)
    intensities, off = _echo_matrix(b, off, 0.0, e)
    wire = MultiEchoWire(
        stamp_ns=stamp_ns,
        frame_id=frame_id,
        angle_min=float(angle_min),
        angle_increment=float(angle_inc),
        time_increment=float(time_inc),
        scan_time=float(scan_time),
        range_min=float(range_min),
        range_max=float(range_max),
        ranges=ranges,
        intensities=intensities,
    )
    return wire, off


def _echo_matrix(b: bytes, off: int, fill: float, e: str) -> tuple[npt.NDArray[np.float64], int]:
    """A ``LaserEcho[]`` at byte ``off``: ``(beams, most echoes)`` float64 (``fill`` where a beam has fewer;
    the missing intensities 0 as :func:`lasertherm.io.bag_messages.multi_echo_from_msg` leaves them) and the
    offset after it."""
    (n,) = struct.unpack_from(e + "I", b, off)
    off += 4
    if n > len(b):
        raise ValueError(f"{n} beams in a message of {len(b)} bytes")
    base = off
    counts, p = _chain_counts(np.frombuffer(b, dtype=e + "u4", count=(len(b) - base) // 4, offset=base), n)
    word = base + 4 * p
    words = np.frombuffer(b, dtype=e + "f4", count=(word - base) // 4, offset=base)
    width = int(counts.max()) if n else 0
    out = np.full((n, width), fill)
    if n and width:
        ends = np.cumsum(counts + 1)  # word index after each beam's echoes (its count word included)
        beam = np.repeat(np.arange(n), counts)
        k = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)  # echo index
        out[beam, k] = words[ends[beam] - counts[beam] + k]
    return out, word


def _chain_counts(u32: npt.NDArray[np.uint32], n: int) -> tuple[npt.NDArray[np.int64], int]:
    """The echo counts of ``n`` beams whose ``uint32 count, count words`` follow each other from word 0 of
    ``u32``, and the word index after the last one. Beam ``i``'s count sits at ``next^i(0)`` with
    ``next(q) = q + 1 + u32[q]``: found for all beams at once by pointer doubling (``log2 n`` gathers; a
    Python loop over the beams costs ~3 ms for 3600). Raises ValueError when the chain runs past the end."""
    size = u32.size
    if n == 0:
        return np.zeros(0, np.int64), 0
    step = np.minimum(np.arange(size, dtype=np.int64) + 1 + u32.astype(np.int64), size)
    jump = np.append(step, size)  # word ``size``: past the end, and stays there
    beam = np.arange(n)
    pos = np.zeros(n, dtype=np.int64)
    k = 0
    while (1 << k) < n:
        sel = ((beam >> k) & 1).astype(bool)
        pos[sel] = jump[pos[sel]]
        jump = jump[jump]
        k += 1
    last = int(pos[-1])
    if last >= size or last + 1 + int(u32[last]) > size:
        raise ValueError("the echoes run past the end of the message")
    return u32[pos].astype(np.int64), last + 1 + int(u32[last])
