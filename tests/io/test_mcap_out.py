"""MCAP output of the fusion, read back (simulated data: synthetic scenes, tests/fusion/fusion_scenes.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.typesys import Stores, get_typestore

from lasertherm.errors import InputError
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.io.fusion_messages import PERSON_HEIGHT_M
from lasertherm.io.mcap_out import (
    CAMERA_INFO_TOPIC,
    DETECTIONS_TOPIC,
    MARKERS_TOPIC,
    OVERLAY_TOPIC,
    SCAN_TOPIC,
    TF_STATIC_TOPIC,
    THERMAL_TOPIC,
    FusionMcapWriter,
)
from lasertherm.report.overlay import render_overlay


def _read_with_the_mcap_package(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Read with the ``mcap`` package's reader, checking every chunk's CRC and the summary (not with
    lasertherm's or rosbags' code); decode with each channel's embedded ros2msg schema."""
    from mcap.reader import make_reader
    from rosbags.typesys import get_types_from_msg

    out: dict[str, list[tuple[int, object]]] = {}
    ts = get_typestore(Stores.EMPTY)
    with path.open("rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for sch in summary.schemas.values():
            assert sch.encoding == "ros2msg" and sch.data
            # the schema text: the type's definition, then its dependencies after "MSG: pkg/msg/Type" lines
            parts = sch.data.decode().split("=" * 80 + "\n")
            types = get_types_from_msg(parts[0], sch.name)
            for part in parts[1:]:
                head, _, body = part.partition("\n")
                types.update(get_types_from_msg(body, head.removeprefix("MSG: ").strip()))
            ts.register(types)
        n = 0
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "cdr" and schema is not None
            out.setdefault(channel.topic, []).append(
                (message.log_time, ts.deserialize_cdr(message.data, schema.name))
            )
            n += 1
        assert n == summary.statistics.message_count
    return out


def _read(path: Path) -> dict[str, list[tuple[int, object]]]:
    ts = get_typestore(Stores.ROS2_HUMBLE)
    reader = McapReader(path)
    reader.open()
    try:
        out: dict[str, list[tuple[int, object]]] = {}
        # Foxglove decodes ROS 2 messages from embedded ros2msg schemas and cdr channels
        assert {s.encoding for s in reader.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in reader.channels.values()} == {"cdr"}
        assert all(s.data for s in reader.schemas.values())
        for conn, t, raw in reader.messages(reader.connections):
            out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
        return out
    finally:
        reader.close()


@pytest.mark.parametrize("fmt", ["png", "raw"])
def test_round_trip(tmp_path: Path, fmt: str) -> None:
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(1)
    pipe = FusionPipeline(cam, T)
    path = tmp_path / "fused.mcap"
    results, overlays = [], []
    scans, frames = [], []
    with FusionMcapWriter(path, T, image_format=fmt, camera=cam, laser_height_m=0.4) as w:
        for k in range(3):
            scene = Scene(wall_x=5.0, persons=[(2.0 + 0.05 * k, 0.2, 0.2)])
            stamp = 1_700_000_000_000_000_000 + k * 40_000_000
            frame = make_thermal(scene, cam, T, rng, stamp_ns=stamp)
            scan = make_scan(scene, rng, stamp_ns=stamp)
            res = pipe.process(scan, frame)
            ov = render_overlay(frame, res)
            w.write(res, ov, scan, frame)
            results.append(res)
            overlays.append(ov)
            scans.append(scan)
            frames.append(frame)
    assert path.is_file()
    assert not [p for p in tmp_path.iterdir() if p.name != "fused.mcap"]  # no temporary leftovers
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"
    msgs = _read_with_the_mcap_package(path)  # the ecosystem's reader, CRCs checked
    assert _read(path).keys() == msgs.keys()  # rosbags reads the same channels
    assert set(msgs) == {SCAN_TOPIC, THERMAL_TOPIC, CAMERA_INFO_TOPIC, OVERLAY_TOPIC}.union(
        {DETECTIONS_TOPIC, MARKERS_TOPIC, TF_STATIC_TOPIC}
    )
    for (_, m), scan in zip(msgs[SCAN_TOPIC], scans, strict=True):
        np.testing.assert_array_equal(m.ranges, scan.ranges.astype(np.float32))  # type: ignore[attr-defined]
        assert m.header.frame_id == scan.frame_id  # type: ignore[attr-defined]
    for (_, m), frame in zip(msgs[THERMAL_TOPIC], frames, strict=True):
        assert m.encoding == "32FC1" and m.header.frame_id == frame.frame_id  # type: ignore[attr-defined]
        celsius = np.frombuffer(bytes(m.data), "<f4").reshape(m.height, m.width)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(celsius, frame.temperature_c)
    _, info = msgs[CAMERA_INFO_TOPIC][0]
    np.testing.assert_allclose(np.reshape(info.k, (3, 3)), cam.K)  # type: ignore[attr-defined]
    assert (info.width, info.height) == cam.size  # type: ignore[attr-defined]
    dets = msgs[DETECTIONS_TOPIC]
    assert [t for t, _ in dets] == [r.stamp_ns for r in results]
    for (_, m), r in zip(dets, results, strict=True):
        assert json.loads(m.data) == json.loads(json.dumps(r.to_json_dict()))  # type: ignore[attr-defined]
    for (_, m), ov in zip(msgs[OVERLAY_TOPIC], overlays, strict=True):
        if fmt == "raw":
            img = np.asarray(m.data).reshape(m.height, m.width, 3)  # type: ignore[attr-defined]
        else:
            img = cv2.imdecode(np.asarray(m.data), cv2.IMREAD_COLOR)  # type: ignore[attr-defined]
        assert np.array_equal(img, ov)  # png and raw are lossless
    _, arr = msgs[MARKERS_TOPIC][0]
    assert len(arr.markers) == 1 + 2 * len(results[0].persons)  # type: ignore[attr-defined]
    assert arr.markers[0].action == 3  # type: ignore[attr-defined]
    body = arr.markers[1]  # type: ignore[attr-defined]
    # The person stands on the floor 0.4 m below the scan plane: the cylinder spans z = -0.4 .. 1.3.
    bottom = body.pose.position.z - body.scale.z / 2
    assert bottom == pytest.approx(-0.4) and body.scale.z == pytest.approx(PERSON_HEIGHT_M)
    ((_, tf),) = msgs[TF_STATIC_TOPIC]
    tr = tf.transforms[0].transform.translation  # type: ignore[attr-defined]
    assert [tr.x, tr.y, tr.z] == pytest.approx(list(T.t))


def test_failure_leaves_nothing(tmp_path: Path) -> None:
    path = tmp_path / "fused.mcap"
    with pytest.raises(RuntimeError), FusionMcapWriter(path, rig_extrinsics()):
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError):
        FusionMcapWriter(tmp_path, rig_extrinsics())
