"""The wire-bytes reader of sensor_msgs/MultiEchoLaserScan (io.multi_echo_wire, used by ``fuse`` and the
ROS 1 node) gives the same LaserScan as rosbags' deserialisation followed by ``scan_from_msg``. The bytes are
made by rosbags' own ROS 1 and CDR serialisers (not by lasertherm), from generated messages (simulated
data)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from lasertherm.errors import InputError
from lasertherm.io.bags import open_bag, scan_from_msg
from lasertherm.io.multi_echo_wire import (
    MULTI_ECHO_ROS1_MD5,
    MULTI_ECHO_ROS2_RIHS01,
    multi_echo_scan_from_cdr_bytes,
    multi_echo_scan_from_ros1_bytes,
)
from lasertherm.sensors import LaserScan

MSGTYPE = "sensor_msgs/msg/MultiEchoLaserScan"
VARIANTS = [
    "ragged",
    "no_intensities",
    "fewer_intensities",
    "one_echo",
    "empty_beams",
    "no_beams",
    "nan_times",
]


def _message(ts: Any, variant: str, seed: int) -> Any:
    rng = np.random.default_rng(seed)
    n = 0 if variant == "no_beams" else 720
    counts = {
        "ragged": rng.integers(0, 4, n),
        "one_echo": np.ones(n, int),
        "empty_beams": np.zeros(n, int),
    }.get(variant, rng.integers(1, 3, n))
    echo = ts.types["sensor_msgs/msg/LaserEcho"]
    ranges = [echo(echoes=np.sort(rng.uniform(0.05, 12, c)).astype(np.float32)) for c in counts]
    if variant == "no_intensities":
        intens = []
    elif variant == "fewer_intensities":  # a driver writing one intensity per beam for two ranges
        intens = [echo(echoes=rng.uniform(0, 1000, min(c, 1)).astype(np.float32)) for c in counts]
    else:
        intens = [echo(echoes=rng.uniform(0, 1000, c).astype(np.float32)) for c in counts]
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=1_700_000_001 + seed, nanosec=20_000_000 + seed)
    frame_id = "base_scan" + "x" * seed
    header_type = ts.types["std_msgs/msg/Header"]
    if "seq" in header_type.__dataclass_fields__:  # ROS 1
        header = header_type(seq=4, stamp=stamp, frame_id=frame_id)
    else:
        header = header_type(stamp=stamp, frame_id=frame_id)
    t_inc, t_scan = (float("nan"), float("inf")) if variant == "nan_times" else (1e-5, 0.02)
    return ts.types[MSGTYPE](
        header=header, angle_min=-np.pi, angle_max=np.pi, angle_increment=2 * np.pi / max(n, 1),
        time_increment=t_inc, scan_time=t_scan,
        range_min=0.1, range_max=30.0, ranges=ranges, intensities=intens,
    )  # fmt: skip


def _same(read: Any, raw: bytes, deserialised: Any) -> LaserScan | None:
    """``read(raw)`` equals ``scan_from_msg(deserialised)``, or both refuse the scan (InputError)."""
    try:
        want = scan_from_msg(deserialised)
    except InputError as err:
        with pytest.raises(InputError, match=str(err)):
            read(raw)
        return None
    got = read(raw)
    for name in ("stamp_ns", "frame_id", "angle_min", "angle_increment", "range_min", "range_max",
                 "time_increment", "scan_time"):  # fmt: skip
        assert getattr(got, name) == getattr(want, name), name
    np.testing.assert_array_equal(got.ranges, want.ranges)
    np.testing.assert_array_equal(got.intensities, want.intensities)
    return want


@pytest.mark.parametrize("variant", VARIANTS)
def test_wire_reader_equals_rosbags_deserialisation(variant: str) -> None:
    """ROS 1 and CDR (both byte orders), three messages per variant (frame ids of different lengths: the CDR
    padding after the string differs)."""
    ts1, ts2 = get_typestore(Stores.ROS1_NOETIC), get_typestore(Stores.ROS2_HUMBLE)
    for seed in range(3):
        raw1 = bytes(ts1.serialize_ros1(_message(ts1, variant, seed), MSGTYPE))
        want = _same(multi_echo_scan_from_ros1_bytes, raw1, ts1.deserialize_ros1(raw1, MSGTYPE))
        for little in (True, False):
            raw2 = bytes(ts2.serialize_cdr(_message(ts2, variant, seed), MSGTYPE, little_endian=little))
            want2 = _same(multi_echo_scan_from_cdr_bytes, raw2, ts2.deserialize_cdr(raw2, MSGTYPE))
            assert (want2 is None) == (want is None)  # ROS 2 reads as ROS 1 does
            if want is not None and want2 is not None:
                np.testing.assert_array_equal(want2.ranges, want.ranges)
    if variant == "ragged":  # a cut or padded message is refused, as rosbags refuses it
        for bad in (raw1[: len(raw1) // 2], raw1 + b"\0" * 4):
            with pytest.raises(InputError, match="cannot be read"):
                multi_echo_scan_from_ros1_bytes(bad)
        for bad in (raw2[: len(raw2) // 2], raw2 + b"\0" * 8, b"\x01\x00" + raw2[2:]):
            with pytest.raises(InputError, match="cannot be read"):
                multi_echo_scan_from_cdr_bytes(bad)


def test_the_layout_hashes_are_those_of_the_standard_definition() -> None:
    """The readers are used only on connections of these hashes; they are the standard definition's."""
    assert get_typestore(Stores.ROS1_NOETIC).generate_msgdef(MSGTYPE)[1] == MULTI_ECHO_ROS1_MD5
    from rosbags.typesys.store import Typestore

    hash_of = getattr(Typestore, "hash_rihs01", None)
    if hash_of is None:
        pytest.skip("this rosbags has no REP-2011 type hashes")
    assert get_typestore(Stores.ROS2_HUMBLE).hash_rihs01(MSGTYPE) == MULTI_ECHO_ROS2_RIHS01


def test_bag_with_another_definition_is_deserialised(tmp_path: Any) -> None:
    """A ROS 1 bag whose MultiEchoLaserScan connection has another md5sum is not read by the wire reader."""
    from lasertherm.io import bags

    with open_bag(_tiny_bag(tmp_path)) as bag:
        assert bag._multi_echo_wire("/multi") is bags.read_multi_echo_ros1
        assert bag._multi_echo_wire("/other") is None
        got = list(bag.scans("/multi"))
    assert len(got) == 2 and got[0].ranges.size == 720


def _tiny_bag(tmp_path: Any) -> Any:
    from rosbags.rosbag1 import Writer

    ts = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "two.bag"
    msgdef, md5 = ts.generate_msgdef(MSGTYPE)
    with Writer(path) as w:
        c1 = w.add_connection("/multi", MSGTYPE, typestore=ts)
        c2 = w.add_connection("/other", MSGTYPE, msgdef=msgdef, md5sum="0" * 32)
        for k in range(2):
            raw = ts.serialize_ros1(_message(ts, "ragged", k), MSGTYPE)
            w.write(c1, k, raw)
            w.write(c2, k, raw)
    assert md5 == MULTI_ECHO_ROS1_MD5
    return path
