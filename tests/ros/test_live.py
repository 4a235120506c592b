"""The live Foxglove view (``fuse --live``) with a real WebSocket client (the ``websockets`` package speaking
the Foxglove WebSocket protocol: serverInfo, advertise, subscribe, binary MessageData), compared with the
MCAP file the same run writes. Simulated data (lasertherm.sim: 1 s, one person walking)."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("websockets.sync.client", reason="websockets is a test dependency")
pytest.importorskip("foxglove", reason="foxglove-sdk is a test dependency (pip install -e '.[test]')")
pytest.importorskip("mcap_ros2", reason="mcap-ros2-support is a test dependency (pip install -e '.[test]')")

from foxglove_client import collect, decode_all

from lasertherm.api.fusion_run import fuse_to_files
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.fusion_messages import CHANNELS, schema_text
from lasertherm.ros.live import LiveView


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Any]:
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig
    from lasertherm.sim.sessions import PersonPath, simulate_fusion

    out = tmp_path_factory.mktemp("live")
    rig = default_rig()
    session = simulate_fusion(rig, paths=[PersonPath(((2.0, 5.0), (2.6, -4.0)))], duration_s=1.0, seed=5)
    files = write_session(session, out, "bag", name="walk")
    return files.bag, files.thermal_yaml, rig.T_camera_laser


def test_live_view_serves_what_the_mcap_holds(sim_bag: tuple[Path, Path, Any], tmp_path: Path) -> None:
    bag, thermal_yaml, T = sim_bag
    live = LiveView(CHANNELS, schema_text, port=0, rate=0, wait_s=20)
    done: dict[str, Any] = {}

    def run() -> None:
        try:
            done["summary"] = fuse_to_files(
                str(bag), load_camera_yaml(thermal_yaml), T, str(tmp_path / "d.jsonl"),
                mcap_path=str(tmp_path / "f.mcap"), live=live,
            )  # fmt: skip
        except BaseException as err:  # reported by the test below
            done["error"] = err

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    try:
        channels, got = collect(live.url, worker.is_alive)
    finally:
        worker.join(timeout=60)
        live.close()
    assert "error" not in done, done.get("error")
    n = done["summary"].frames_fused
    assert n == 10
    # The MCAP file of the same run, read with the mcap package (CRCs checked).
    from mcap.reader import make_reader

    want: dict[str, list[tuple[int, bytes]]] = {}
    with (tmp_path / "f.mcap").open("rb") as fh:
        for _schema, channel, message in make_reader(fh, validate_crcs=True).iter_messages():
            want.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    assert set(want) == set(CHANNELS)
    assert got == want  # every channel, every message, the same bytes and log times
    assert len(got["/fusion/detections"]) == n and len(got["/tf_static"]) == 1
    # Every channel decoded as Foxglove decodes it: Foxglove's own ROS 2 decoder (mcap-ros2-support) built
    # from the schema text the server advertised, not lasertherm's types.
    decoded = decode_all(channels, got)
    assert [m.data for m in decoded["/fusion/detections"]] == (tmp_path / "d.jsonl").read_text().splitlines()
    arr = decoded["/fusion/markers"][0]
    assert [m.action for m in arr.markers] == [3, 0, 0] and arr.markers[1].header.frame_id == "laser"
    (tf,) = decoded["/tf_static"][0].transforms
    assert (tf.header.frame_id, tf.child_frame_id) == ("thermal_optical_frame", "laser")
    np.testing.assert_allclose([tf.transform.translation.x, tf.transform.translation.y], T.t[:2], atol=1e-12)
    assert {(s.header.frame_id, len(s.ranges)) for s in decoded["/fusion/scan"]} == {("laser", 3600)}
    img, info = decoded["/fusion/thermal/image"][0], decoded["/fusion/thermal/camera_info"][0]
    assert (img.encoding, img.width, img.height) == ("32FC1", info.width, info.height)
    assert decoded["/fusion/overlay"][0].format == "jpeg"


def test_live_option_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from lasertherm.cli.main import main

    for bad in ("x", "70000", "host:"):
        assert (
            main(["fuse", "b.bag", "--extrinsics", str(tmp_path / "e.yaml"), "-o", "o", "--live", bad]) == 2
        )
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 3
