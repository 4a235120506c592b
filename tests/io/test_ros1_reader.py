"""The ROS 1 reader with the process's type stores: the same messages as rosbags' AnyReader (simulated)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from lasertherm.io.bags import BagWriter
from lasertherm.io.ros1_reader import Ros1Reader
from lasertherm.sensors import ThermalFrame

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from fusion_scenes import Scene, make_scan, rig_camera


def _bag(path: Path) -> Path:
    rng = np.random.default_rng(0)
    scene = Scene(wall_x=4.0, persons=[(2.0, 0.1, 0.2)])
    with BagWriter(path, "bag") as w:
        w.write_camera_info("/thermal/camera_info", rig_camera(), 1_000, "thermal")
        for k in range(7):
            w.write_scan("/scan", make_scan(scene, rng, stamp_ns=1_000 + k * 20_000_000))
        for k in range(3):
            img = rng.uniform(20, 35, (288, 382)).astype(np.float32)
            w.write_thermal("/thermal/image_raw", ThermalFrame(5_000 + k * 40_000_000, img))
    return path


def test_the_same_messages_as_anyreader(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "a.bag")
    ours = Ros1Reader(bag)
    ref = AnyReader([bag])
    ref.open()
    try:
        assert ours.usable
        assert [(c.topic, c.msgtype, c.msgcount) for c in ours.connections] == [
            (c.topic, c.msgtype, c.msgcount) for c in ref.connections
        ]
        assert (ours.start_time, ours.end_time) == (ref.start_time, ref.end_time)
        got = list(ours.messages(ours.connections))
        want = list(ref.messages(ref.connections))
        assert [(c.topic, t, bytes(r)) for c, t, r in got] == [(c.topic, t, bytes(r)) for c, t, r in want]
        for (c, _t, raw), (c2, _t2, raw2) in zip(got, want, strict=True):
            a, b = ours.deserialize(raw, c.msgtype), ref.deserialize(raw2, c2.msgtype)
            assert repr(a) == repr(b)
    finally:
        ours.close()
        ref.close()


def test_a_second_opening_reuses_the_type_store(tmp_path: Path) -> None:
    a, b = _bag(tmp_path / "a.bag"), _bag(tmp_path / "b.bag")
    first, second = Ros1Reader(a), Ros1Reader(b)
    try:
        assert first._store is second._store is not None
    finally:
        first.close()
        second.close()
