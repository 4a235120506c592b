"""Bag round trips: write with rosbags (through BagWriter), read back through lasertherm, all three
bag kinds (synthetic data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lasertherm.errors import BagError, EncodingError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.io.bags import BagWriter, open_bag
from lasertherm.sensors import Image, LaserScan, ThermalEncoding, ThermalFrame

T0 = 1_700_000_000_123_456_789


def _bag_path(tmp_path: Path, fmt: str) -> Path:
    return tmp_path / ("rec.bag" if fmt == "bag" else f"rec_{fmt}")


def _scan(i: int) -> LaserScan:
    rng = np.random.default_rng(i)
    ranges = rng.uniform(0.5, 20.0, 3600)
    ranges[::97] = np.inf
    ranges[5] = np.nan
    return LaserScan(
        T0 + i * 20_000_000, -np.pi, 2 * np.pi / 3600, ranges, rng.uniform(0, 1000, 3600), 0.1, 30.0
    )


@pytest.mark.parametrize("fmt", ["bag", "db3", "mcap"])
def test_round_trip_all_message_kinds(tmp_path: Path, fmt: str) -> None:
    path = _bag_path(tmp_path, fmt)
    rng = np.random.default_rng(0)
    temps = rng.uniform(15.0, 60.0, (288, 382)).astype(np.float32)
    mono8 = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    cam = CameraModel(
        382,
        288,
        np.array([[420.0, 0, 190.5], [0, 419.0, 143.5], [0, 0, 1]]),
        "plumb_bob",
        np.array([-0.25, 0.1, 0.001, -0.001, 0.0]),
        "thermal",
    )
    lepton = ThermalEncoding.parse("lepton-centikelvin")
    with BagWriter(path, fmt) as w:
        for i in range(3):
            w.write_scan("/scan", _scan(i))
            w.write_thermal("/thermal/image_raw", ThermalFrame(T0 + i * 100_000_000 + 3, temps + i))
            w.write_thermal("/thermal/float", ThermalFrame(T0 + i, temps), encoding="32FC1")
            w.write_thermal("/lepton", ThermalFrame(T0 + i, temps), thermal=lepton)
            w.write_image("/noir/image_raw", Image(T0 + i, mono8, "mono8", "noir"))
        w.write_camera_info("/thermal/camera_info", cam, T0, "thermal")
    assert path.exists()
    with open_bag(path) as bag:
        assert bag.is_ros1 == (fmt == "bag")
        assert bag.topics()["/scan"] == "sensor_msgs/msg/LaserScan"
        assert bag.message_count("/scan") == 3
        scans = list(bag.scans("/scan"))
        assert [s.stamp_ns for s in scans] == [T0 + i * 20_000_000 for i in range(3)]
        ref = _scan(1)
        got = scans[1]
        # LaserScan ranges are float32 on the wire
        assert np.array_equal(got.ranges, ref.ranges.astype(np.float32).astype(np.float64), equal_nan=True)
        assert got.angle_increment == pytest.approx(ref.angle_increment, rel=1e-7)
        assert got.n_beams == 3600
        frames = list(bag.thermal("/thermal/image_raw"))
        assert frames[2].stamp_ns == T0 + 200_000_003
        # mono16 Optris: 0.1 K steps
        assert np.max(np.abs(frames[0].temperature_c - temps)) <= 0.05 + 1e-4
        floats = list(bag.thermal("/thermal/float"))
        assert np.array_equal(floats[0].temperature_c, temps)
        lep = list(bag.thermal("/lepton", thermal=lepton))
        assert np.max(np.abs(lep[0].temperature_c - temps)) <= 0.005 + 1e-4
        imgs = list(bag.images("/noir/image_raw"))
        assert np.array_equal(imgs[0].pixels, mono8)
        assert imgs[0].encoding == "mono8"
        with pytest.raises(EncodingError, match="no temperature"):
            next(bag.thermal("/noir/image_raw"))
        back = bag.camera_info("/thermal/camera_info")
        assert back is not None
        assert np.array_equal(back.K, cam.K)
        assert np.array_equal(back.D, cam.D)
        assert back.name == "thermal"
        assert not bag.skipped


def test_missing_topic_lists_topics(tmp_path: Path) -> None:
    path = _bag_path(tmp_path, "bag")
    with BagWriter(path, "bag") as w:
        w.write_scan("/front/scan", _scan(0))
    with open_bag(path) as bag, pytest.raises(BagError, match=r"'/scan' is not in bag.*/front/scan"):
        list(bag.scans("/scan"))
    with open_bag(path) as bag, pytest.raises(BagError, match="carries sensor_msgs/msg/LaserScan"):
        list(bag.thermal("/front/scan"))


def test_missing_and_broken_bags(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="does not exist"):
        open_bag(tmp_path / "none.bag")
    (tmp_path / "junk.bag").write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 50)
    with pytest.raises(BagError, match="cannot read bag"):
        open_bag(tmp_path / "junk.bag")


def test_writer_is_atomic(tmp_path: Path) -> None:
    path = _bag_path(tmp_path, "bag")
    with pytest.raises(RuntimeError), BagWriter(path, "bag") as w:  # noqa: PT012
        w.write_scan("/scan", _scan(0))
        raise RuntimeError("boom")
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="unknown bag format"):
        BagWriter(tmp_path / "x", "zip")


def test_truncated_ros1_bag_reads_what_is_there(tmp_path: Path) -> None:
    full = tmp_path / "full.bag"
    with BagWriter(full, "bag") as w:
        for i in range(150):
            w.write_scan("/scan", _scan(i))
            if i % 5 == 0:
                w.write_thermal(
                    "/thermal/image_raw", ThermalFrame(T0 + i * 20_000_000, np.full((288, 382), 21.0))
                )
    data = full.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with open_bag(cut) as bag:
        assert bag.damaged
        assert any("damaged" in s for s in bag.skipped)
        scans = list(bag.scans("/scan"))
        frames = list(bag.thermal("/thermal/image_raw"))
    # about half of the messages survive, in order, intact
    assert 40 < len(scans) < 110
    assert 5 < len(frames) < 25
    stamps = [s.stamp_ns for s in scans]
    assert stamps == sorted(stamps)
    assert np.array_equal(
        scans[3].ranges, _scan(3).ranges.astype(np.float32).astype(np.float64), equal_nan=True
    )


def test_reads_bags_written_by_plain_rosbags(tmp_path: Path) -> None:
    """Independent of BagWriter: build the messages with rosbags' own typestore, encode mono16 by the
    Optris formula by hand, and read them back through lasertherm."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    temps = np.array([[20.0, 36.5, -5.2], [100.0, 0.0, 55.5]], dtype=np.float32)
    raw = np.rint((temps + 100.0) * 10.0).astype("<u2")  # Optris: raw = (°C + 100) * 10
    for ros1, fmt in ((True, "bag"), (False, "db3"), (False, "mcap")):
        ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        Time = ts.types["builtin_interfaces/msg/Time"]
        Header = ts.types["std_msgs/msg/Header"]
        hdr_kw = {"seq": 7} if ros1 else {}
        header = Header(stamp=Time(sec=1_700_000_000, nanosec=5), frame_id="thermal", **hdr_kw)
        img = ts.types["sensor_msgs/msg/Image"](
            header=header,
            height=2,
            width=3,
            encoding="mono16",
            is_bigendian=0,
            step=6,
            data=np.frombuffer(raw.tobytes(), dtype=np.uint8),
        )
        scan = ts.types["sensor_msgs/msg/LaserScan"](
            header=header,
            angle_min=-0.5,
            angle_max=0.5,
            angle_increment=0.5,
            time_increment=0.0,
            scan_time=0.02,
            range_min=0.1,
            range_max=30.0,
            ranges=np.array([1.0, np.inf, 2.5], dtype=np.float32),
            intensities=np.zeros(3, np.float32),
        )
        path = tmp_path / ("plain.bag" if ros1 else f"plain_{fmt}")
        if ros1:
            w1 = Writer1(path)
            w1.open()
            c_img = w1.add_connection("/thermal/image_raw", "sensor_msgs/msg/Image", typestore=ts)
            c_scan = w1.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
            w1.write(c_img, 42, ts.serialize_ros1(img, "sensor_msgs/msg/Image"))
            w1.write(c_scan, 43, ts.serialize_ros1(scan, "sensor_msgs/msg/LaserScan"))
            w1.close()
        else:
            plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
            w2 = Writer2(path, version=9, storage_plugin=plugin)
            w2.open()
            c_img = w2.add_connection("/thermal/image_raw", "sensor_msgs/msg/Image", typestore=ts)
            c_scan = w2.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
            w2.write(c_img, 42, ts.serialize_cdr(img, "sensor_msgs/msg/Image"))
            w2.write(c_scan, 43, ts.serialize_cdr(scan, "sensor_msgs/msg/LaserScan"))
            w2.close()
        with open_bag(path) as bag:
            frame = next(bag.thermal("/thermal/image_raw"))
            got = next(bag.scans("/scan"))
        # header stamp (not the bag's receive time 42) in integer ns
        assert frame.stamp_ns == 1_700_000_000_000_000_005
        assert np.allclose(frame.temperature_c, temps, atol=0.05)
        assert frame.frame_id == "thermal"
        assert got.valid.tolist() == [True, False, True]
        assert np.allclose(got.points()[2], [2.5 * np.cos(0.5), 2.5 * np.sin(0.5), 0.0])


def test_ros1_bags_store_definitions_as_rosbag_record_does(tmp_path: Path) -> None:
    """The ROS 1 writer stores the full definition text (comments, dependent types after ``MSG:`` lines)
    with the md5sum rosbags computes, and counts header.seq per topic (read back through rosbags)."""
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_typestore

    from lasertherm.io.bags import ros1_message_definition

    path = tmp_path / "rec.bag"
    with BagWriter(path, "bag") as w:
        for i in range(3):
            w.write_scan("/scan", _scan(i))
            w.write_thermal("/thermal/image_raw", ThermalFrame(T0 + i, np.full((2, 3), 21.0)))
    store = get_typestore(Stores.ROS1_NOETIC)
    with Reader(path) as r:
        for conn in r.connections:
            known = ros1_message_definition(conn.msgtype)
            assert known is not None
            assert conn.msgdef.data == known[0] and conn.digest == known[1]
            assert conn.msgdef.data.startswith("#")  # the .msg file's comments
            assert "\nMSG: std_msgs/Header\n" in conn.msgdef.data
            assert store.generate_msgdef(conn.msgtype)[1] == conn.digest
        seqs: dict[str, list[int]] = {}
        for conn, _t, raw in r.messages():
            seqs.setdefault(conn.topic, []).append(store.deserialize_ros1(raw, conn.msgtype).header.seq)
    assert seqs == {"/scan": [0, 1, 2], "/thermal/image_raw": [0, 1, 2]}


@pytest.mark.parametrize("fmt", ["bag", "db3", "mcap"])
def test_receive_times_apart_from_header_stamps_16uc1_and_big_endian(tmp_path: Path, fmt: str) -> None:
    """As a driver's messages are recorded: each arrives after its header stamp (``receive_ns``, the bag's
    own time); thermal counts as ``16UC1`` and big-endian ``mono16``. The readers give header stamps and
    the same °C (benchmarks/smoke_bags.py writes its file variants so)."""
    from rosbags.highlevel import AnyReader

    rng = np.random.default_rng(3)
    temps = (20.0 + 15.0 * rng.random((6, 8))).astype(np.float32)
    lepton = ThermalEncoding.parse("lepton-centikelvin")
    t0 = 1_700_000_000_000_000_000
    path = tmp_path / ("r.bag" if fmt == "bag" else "r")
    with BagWriter(path, fmt) as w:
        w.write_thermal("/a", ThermalFrame(t0, temps, "cam"), "16UC1", lepton, receive_ns=t0 + 45_000_000)
        w.write_thermal(
            "/b", ThermalFrame(t0 + 1, temps, "cam"), "mono16", receive_ns=t0 + 30_000_000, big_endian=True
        )
        scan = LaserScan(t0 + 2, -1.0, 0.5, np.array([1.0, 2.0, np.inf]), np.zeros(0), 0.1, 30.0, "laser")
        w.write_scan("/scan", scan, receive_ns=t0 + 1_000_000)
    with AnyReader([path]) as r:
        msgs = {c.topic: (t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()}
    receive = {topic: t for topic, (t, _) in msgs.items()}
    assert receive == {"/a": t0 + 45_000_000, "/b": t0 + 30_000_000, "/scan": t0 + 1_000_000}
    assert (msgs["/a"][1].is_bigendian, msgs["/b"][1].is_bigendian) == (0, 1)
    with open_bag(path) as bag:
        (a,) = bag.thermal("/a", lepton)
        (b,) = bag.thermal("/b")
        (s,) = bag.scans("/scan")
        assert bag.image_encoding("/a") == "16UC1"
    assert (a.stamp_ns, b.stamp_ns, s.stamp_ns) == (t0, t0 + 1, t0 + 2)  # header stamps, not receive times
    np.testing.assert_allclose(a.temperature_c, temps, atol=0.005 + 1e-5)
    np.testing.assert_allclose(b.temperature_c, temps, atol=0.05 + 1e-5)
