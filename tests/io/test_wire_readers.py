"""LaserScan and Image read from their bytes: the same scans and frames as from rosbags' messages.

The messages are serialised by rosbags (its ROS 1 Noetic and ROS 2 Humble type stores, CDR in both byte
orders) from a family of random fields: beam counts 0-2000, frame ids of every length modulo 4 (CDR
alignment), NaN/inf ranges, no intensities, image encodings of 1-4 bytes per pixel with padded rows.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from lasertherm.errors import InputError
from lasertherm.io.bag_messages import header_stamp_ns, image_array, scan_from_msg
from lasertherm.io.wire_readers import (
    IMAGE_ROS1_MD5,
    IMAGE_ROS2_RIHS01,
    LASER_SCAN_ROS1_MD5,
    LASER_SCAN_ROS2_RIHS01,
    read_image_cdr,
    read_image_ros1,
    read_laser_scan_cdr,
    read_laser_scan_ros1,
)

ROS1 = get_typestore(Stores.ROS1_NOETIC)
ROS2 = get_typestore(Stores.ROS2_HUMBLE)
SCAN, IMAGE = "sensor_msgs/msg/LaserScan", "sensor_msgs/msg/Image"


def _header(ts: Any, rng: np.random.Generator, k: int) -> Any:
    t = ts.types["builtin_interfaces/msg/Time"](
        sec=int(rng.integers(0, 2**31)), nanosec=int(rng.integers(0, 10**9))
    )
    frame = "laser_frame"[: k % 9] + "é" * (k % 2)
    kw = {"seq": k} if ts is ROS1 else {}
    return ts.types["std_msgs/msg/Header"](stamp=t, frame_id=frame, **kw)


def _scan_msg(ts: Any, k: int) -> Any:
    rng = np.random.default_rng(k)
    n = int(rng.choice([0, 1, 3, 360, 1441, 2000]))
    r = rng.uniform(0.0, 30.0, n).astype(np.float32)
    r[rng.random(n) < 0.1] = np.nan
    r[rng.random(n) < 0.05] = np.inf
    inten = rng.uniform(0, 1000, n).astype(np.float32) if k % 3 else np.zeros(0, np.float32)
    f = [float(np.float32(v)) for v in rng.uniform(-3, 3, 7)]
    return ts.types[SCAN](
        header=_header(ts, rng, k),
        angle_min=f[0],
        angle_max=f[1],
        angle_increment=f[2] / 1000,
        time_increment=f[3] / 1e5,
        scan_time=abs(f[4]) / 10,
        range_min=0.05,
        range_max=30.0,
        ranges=r,
        intensities=inten,
    )


def _image_msg(ts: Any, k: int) -> Any:
    rng = np.random.default_rng(100 + k)
    enc, size = [("mono16", 2), ("mono8", 1), ("32FC1", 4), ("bgr8", 3), ("16UC1", 2)][k % 5]
    h, w = int(rng.integers(1, 40)), int(rng.integers(1, 50))
    step = w * size + int(rng.integers(0, 5))
    data = rng.integers(0, 256, h * step).astype(np.uint8)
    return ts.types[IMAGE](
        header=_header(ts, rng, k),
        height=h,
        width=w,
        encoding=enc,
        is_bigendian=k % 2,
        step=step,
        data=data,
    )


def _same_scan(a: Any, b: Any) -> None:
    if len(b.ranges) == 0:  # no beams: refused alike
        for msg in (a, b):
            with pytest.raises(InputError, match="no beams"):
                scan_from_msg(msg)
        return
    sa, sb = scan_from_msg(a), scan_from_msg(b)
    for name in ("stamp_ns", "angle_min", "angle_increment", "range_min", "range_max", "frame_id"):
        assert getattr(sa, name) == getattr(sb, name), name
    assert sa.time_increment == sb.time_increment and sa.scan_time == sb.scan_time
    np.testing.assert_array_equal(sa.ranges, sb.ranges)
    np.testing.assert_array_equal(sa.intensities, sb.intensities)


def _same_image(a: Any, b: Any) -> None:
    assert header_stamp_ns(a.header) == header_stamp_ns(b.header)
    assert str(a.header.frame_id) == str(b.header.frame_id)
    assert (int(a.width), int(a.height), str(a.encoding)) == (int(b.width), int(b.height), str(b.encoding))
    arr_a, enc_a = image_array(a)
    arr_b, enc_b = image_array(b)
    assert enc_a == enc_b and arr_a.dtype == arr_b.dtype
    np.testing.assert_array_equal(arr_a, arr_b)


@pytest.mark.parametrize("k", range(12))
def test_laser_scan_as_rosbags_reads_it(k: int) -> None:
    m1 = _scan_msg(ROS1, k)
    raw1 = ROS1.serialize_ros1(m1, SCAN)
    w1 = read_laser_scan_ros1(raw1)
    _same_scan(w1, ROS1.deserialize_ros1(raw1, SCAN))
    assert w1.header.seq == k
    m2 = _scan_msg(ROS2, k)
    for little in (True, False):
        raw2 = ROS2.serialize_cdr(m2, SCAN, little_endian=little)
        _same_scan(read_laser_scan_cdr(raw2), ROS2.deserialize_cdr(raw2, SCAN))


@pytest.mark.parametrize("k", range(10))
def test_image_as_rosbags_reads_it(k: int) -> None:
    m1 = _image_msg(ROS1, k)
    raw1 = ROS1.serialize_ros1(m1, IMAGE)
    _same_image(read_image_ros1(raw1), ROS1.deserialize_ros1(raw1, IMAGE))
    m2 = _image_msg(ROS2, k)
    for little in (True, False):
        raw2 = ROS2.serialize_cdr(m2, IMAGE, little_endian=little)
        _same_image(read_image_cdr(raw2), ROS2.deserialize_cdr(raw2, IMAGE))


def test_cut_or_padded_bytes_are_refused() -> None:
    raw1 = bytes(ROS1.serialize_ros1(_scan_msg(ROS1, 4), SCAN))
    raw2 = bytes(ROS2.serialize_cdr(_image_msg(ROS2, 3), IMAGE))
    for bad, read in (
        (raw1[:-1], read_laser_scan_ros1),
        (raw1 + b"\0", read_laser_scan_ros1),
        (raw1[:10], read_laser_scan_ros1),
        (raw2[:-8], read_image_cdr),
        (raw2 + b"\0" * 8, read_image_cdr),
        (b"\1" + raw2[1:], read_image_cdr),
    ):
        with pytest.raises(InputError, match="cannot be read"):
            read(bad)


def test_the_digests_are_those_of_the_standard_definitions() -> None:
    assert ROS1.generate_msgdef(SCAN)[1] == LASER_SCAN_ROS1_MD5
    assert ROS1.generate_msgdef(IMAGE)[1] == IMAGE_ROS1_MD5
    assert ROS2.hash_rihs01(SCAN) == LASER_SCAN_ROS2_RIHS01
    assert ROS2.hash_rihs01(IMAGE) == IMAGE_ROS2_RIHS01
