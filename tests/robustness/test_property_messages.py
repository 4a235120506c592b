"""Property tests: sensor messages as a driver may send them (ROS 1 live node conversion and the bag
reader's image decoding): wrong lengths, strides, encodings, big-endian data, NaN angles. Each converts or
raises the documented LaserthermError. Simulated messages (built here; no ROS needed)."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from robust_common import PROPERTY, all_finite

from lasertherm.errors import LaserthermError
from lasertherm.io.bags import image_array
from lasertherm.ros.node import scan_from_ros1, thermal_from_ros1

ENCODINGS = [
    "mono8",
    "mono16",
    "16UC1",
    "32FC1",
    "bgr8",
    "rgb8",
    "8UC3",
    "yuv422",
    "bayer_rggb8",
    "",
    "MONO16",
]
ITEM = {"mono8": 1, "mono16": 2, "16uc1": 2, "32fc1": 4, "bgr8": 3, "rgb8": 3, "8uc3": 3}


def _header(secs: int = 1_700_000_000, nsecs: int = 5) -> SimpleNamespace:
    return SimpleNamespace(stamp=SimpleNamespace(secs=secs, nsecs=nsecs), frame_id="thermal")


@st.composite
def image_msgs(draw: st.DrawFn) -> SimpleNamespace:
    enc = draw(st.sampled_from(ENCODINGS))
    h = draw(st.sampled_from([0, 1, 2, 24, 288]))
    w = draw(st.sampled_from([0, 1, 3, 32, 382]))
    px = ITEM.get(enc.lower(), 1)
    step = w * px + draw(st.sampled_from([0, 0, 0, 1, 16, -1, -w * px]))
    n = max(h * max(step, 0), 0) + draw(st.sampled_from([0, 0, -1, -7, 5]))
    data = bytes((i * 31 + 7) % 256 for i in range(max(n, 0)))
    return SimpleNamespace(
        header=_header(),
        encoding=enc,
        height=h,
        width=w,
        step=max(step, 0),
        is_bigendian=draw(st.sampled_from([0, 1])),
        data=data,
    )


@PROPERTY
@given(image_msgs())
def test_image_messages_decode_or_raise_encoding_error(msg: SimpleNamespace) -> None:
    try:
        arr, enc = image_array(SimpleNamespace(**{**vars(msg), "data": np.frombuffer(msg.data, np.uint8)}))
    except LaserthermError:
        return
    assert arr.shape[:2] == (msg.height, msg.width)
    assert enc == msg.encoding
    try:
        frame = thermal_from_ros1(msg)
    except LaserthermError:
        return
    assert frame.temperature_c.shape == (msg.height, msg.width)
    assert frame.stamp_ns == 1_700_000_000_000_000_005


@PROPERTY
@given(
    st.fixed_dictionaries(
        {
            "angle_min": st.sampled_from([-math.pi, 0.0, math.nan, math.inf, 1e30]),
            "angle_increment": st.sampled_from([math.pi / 180, -math.pi / 180, 0.0, math.nan, 1e-9, 10.0]),
            "range_min": st.sampled_from([0.0, 0.1, -1.0, math.nan, math.inf]),
            "range_max": st.sampled_from([30.0, 0.0, math.inf, math.nan, -5.0]),
            "n": st.sampled_from([0, 1, 180, 3600]),
            "fill": st.sampled_from([1.0, math.nan, math.inf, -math.inf, 0.0, -2.0]),
            "n_int": st.sampled_from([0, -1, 1]),
        }
    )
)
def test_ros1_scans_convert_or_raise(f: dict[str, Any]) -> None:
    n = f["n"]
    msg = SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(secs=1, nsecs=2), frame_id="laser"),
        angle_min=f["angle_min"],
        angle_increment=f["angle_increment"],
        range_min=f["range_min"],
        range_max=f["range_max"],
        ranges=[f["fill"]] * n,
        intensities=[1.0] * max(n + f["n_int"], 0) if f["n_int"] >= 0 else [],
    )
    try:
        scan = scan_from_ros1(msg)
    except LaserthermError:
        return
    assert scan.n_beams == n
    assert all_finite(scan.ranges[scan.valid], scan.angles)
