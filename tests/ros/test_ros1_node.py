"""The live ROS 1 node (``lasertherm ros1-node``) against a real roscore; simulated data (lasertherm.sim).

Two parts:

- pure tests of the adapter (parameters, ROS 1 message conversion, markers) on duck-typed messages; they run
  without ROS;
- the integration test: ROS 1 from Debian (installed by scripts/install-ros1.sh if missing; skipped with a
  message only where that is impossible), ``roscore`` on 127.0.0.1 with a free port, the node as a
  subprocess (the venv python; rospy from /usr/lib/python3/dist-packages, see docs/ros.md), and a driver
  subprocess (this file run as a script) that publishes simulated scans and mono16 thermal frames with a
  person at known distances and records what the node publishes. Every process the test starts gets its own
  process group and is stopped by it, and nothing else.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client
from dataclasses import fields
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from lasertherm.errors import EncodingError, InputError
from lasertherm.ros.node import (
    LAUNCH_FILE,
    LAUNCH_PACKAGE,
    NodeParams,
    RosUnavailableError,
    make_launch_package,
    person_markers,
    scan_from_ros1,
    stamp_ns,
    thermal_from_ros1,
)
from lasertherm.sensors import ThermalEncoding

ROOT = Path(__file__).resolve().parents[2]
INSTALL_SCRIPT = ROOT / "scripts" / "install-ros1.sh"
NODE_NAME = "lasertherm"  # the name in the example launch file

# ---- pure adapter tests (no ROS needed) -------------------------------------------------------------


def _header(stamp: int, frame: str) -> SimpleNamespace:
    return SimpleNamespace(
        stamp=SimpleNamespace(secs=stamp // 1_000_000_000, nsecs=stamp % 1_000_000_000), frame_id=frame
    )


def _image_msg(pixels: np.ndarray, encoding: str, big_endian: bool = False, pad: int = 0) -> SimpleNamespace:
    h, w = pixels.shape
    dt = pixels.dtype.newbyteorder(">" if big_endian else "<")
    rows = np.ascontiguousarray(pixels.astype(dt)).view(np.uint8).reshape(h, -1)
    rows = np.concatenate([rows, np.full((h, pad), 0xAB, dtype=np.uint8)], axis=1)
    return SimpleNamespace(
        header=_header(1_700_000_000_123_456_789, "thermal"),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=int(big_endian),
        step=rows.shape[1],
        data=rows.tobytes(),
    )


def test_params_defaults_overrides_and_errors() -> None:
    given = {"slop": 0.02, "publish_overlay": "false", "queue_size": 5.0}
    p = NodeParams.from_getter(given.get, {"extrinsics_file": "ext.yaml", "camera_file": None})
    assert (p.slop, p.publish_overlay, p.queue_size, p.extrinsics_file) == (0.02, False, 5, "ext.yaml")
    assert (p.scan_topic, p.thermal_topic, p.camera_frame, p.laser_frame) == (
        "/scan",
        "/thermal/image_raw",
        "thermal_optical_frame",
        "laser",
    )
    cfg = p.fusion_config()
    assert (cfg.band_c, cfg.hottest_window_c, cfg.tolerance_ms) == ((28.0, 38.0), 3.0, 20.0)
    with pytest.raises(InputError, match="band"):
        NodeParams.from_getter({"band_low_c": 40, "extrinsics_file": "e"}.get).fusion_config()
    with pytest.raises(InputError, match="extrinsics"):
        NodeParams.from_getter(lambda k, d: d)
    with pytest.raises(InputError, match="slop"):
        NodeParams.from_getter({"slop": 0.0, "extrinsics_file": "e"}.get)
    with pytest.raises(InputError, match="~queue_size must be a int"):
        NodeParams.from_getter({"queue_size": 2.5, "extrinsics_file": "e"}.get)


def test_scan_and_thermal_conversion_from_ros1_messages() -> None:
    scan_msg = SimpleNamespace(
        header=_header(1_700_000_000_000_000_001, "laser"),
        angle_min=-np.pi,
        angle_increment=2 * np.pi / 8,
        ranges=[1.0, float("nan"), float("inf"), 2.5, 0.01, 3.0, 40.0, 1.5],
        intensities=[],
        range_min=0.05,
        range_max=30.0,
    )
    scan = scan_from_ros1(scan_msg)
    assert scan.stamp_ns == 1_700_000_000_000_000_001 == stamp_ns(scan_msg.header)
    assert scan.frame_id == "laser"
    assert scan.valid.tolist() == [True, False, False, True, False, True, False, True]

    celsius = np.array([[20.0, 34.5, -10.0], [37.0, 25.3, 100.0]], dtype=np.float32)
    raw = ThermalEncoding().encode(celsius)
    for big_endian in (False, True):
        frame = thermal_from_ros1(_image_msg(raw, "mono16", big_endian, pad=4))
        np.testing.assert_allclose(frame.temperature_c, celsius, atol=0.05 + 1e-6)
        assert frame.stamp_ns == 1_700_000_000_123_456_789
    frame = thermal_from_ros1(_image_msg(celsius, "32FC1", pad=8))
    np.testing.assert_array_equal(frame.temperature_c, celsius)
    lepton = ThermalEncoding.parse("lepton-centikelvin")
    frame = thermal_from_ros1(_image_msg(lepton.encode(celsius), "16UC1"), lepton)
    np.testing.assert_allclose(frame.temperature_c, celsius, atol=0.005 + 1e-4)
    with pytest.raises(EncodingError, match=r"no temperature|not supported"):
        thermal_from_ros1(_image_msg(np.zeros((2, 3), np.uint8), "mono8"))


def test_ros1_node_cli_says_how_to_install_when_rospy_is_missing(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from lasertherm.cli.main import main
    from lasertherm.ros import node

    def no_ros() -> Any:
        raise ImportError("No module named 'rospy'")

    monkeypatch.setattr(node, "_import_all", no_ros)
    monkeypatch.setattr(node, "ros1_python_dirs", list)
    with pytest.raises(RosUnavailableError, match=r"install-ros1\.sh"):
        node.import_ros1()
    assert main(["ros1-node", "--extrinsics", "ext.yaml", "_slop:=0.02"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "install-ros1.sh" in err and "apt-get install" in err


def test_person_markers_touch_the_nearest_point() -> None:
    person = SimpleNamespace(
        range_m=2.0, bearing_rad=np.radians(30.0), width_m=0.36, temperature_c=33.46, track_id=4,
        in_blind_zone=False,
    )  # fmt: skip
    narrow = SimpleNamespace(
        range_m=1.0, bearing_rad=0.0, width_m=0.02, temperature_c=30.0, track_id=5, in_blind_zone=True
    )
    m, n = person_markers(SimpleNamespace(persons=[person, narrow]))
    np.testing.assert_allclose([m.x, m.y], 2.18 * np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)]))
    assert (m.diameter, m.label, m.in_blind_zone) == (pytest.approx(0.36), "#4 33.5 C 2.00 m", False)
    assert (n.x, n.diameter, n.in_blind_zone) == (pytest.approx(1.05), pytest.approx(0.1), True)


def test_launch_package_files(tmp_path: Path) -> None:
    import xml.etree.ElementTree as ET
    from importlib.resources import files

    pkg = Path(make_launch_package(tmp_path))
    assert pkg == tmp_path / LAUNCH_PACKAGE
    manifest = ET.parse(pkg / "package.xml").getroot()
    assert manifest.findtext("name") == LAUNCH_PACKAGE
    launch_text = (pkg / LAUNCH_FILE).read_text()
    assert launch_text == (files("lasertherm") / "data" / LAUNCH_FILE).read_text()
    node = ET.fromstring(launch_text).find("node")
    assert node is not None and (node.get("pkg"), node.get("type")) == (
        LAUNCH_PACKAGE,
        "lasertherm_ros1_node",
    )
    # Every launch parameter is a node parameter.
    names = {p.get("name") for p in node.findall("param")}
    assert names == {f.name for f in fields(NodeParams)}
    exe = pkg / "lasertherm_ros1_node"
    assert os.access(exe, os.X_OK)
    assert exe.read_text().splitlines()[-1].endswith(' ros1-node "$@"')


# ---- integration: roscore + node + driver ------------------------------------------------------------


def _ros1_available() -> str | None:
    """None when roscore and the ROS Python packages work from the venv; else the reason."""
    if shutil.which("roscore") is None:
        return "roscore not found"
    probe = subprocess.run(
        [sys.executable, "-c", "from lasertherm.ros.node import import_ros1; import_ros1()"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    return None if probe.returncode == 0 else (probe.stderr.strip().splitlines() or ["import failed"])[-1]


@pytest.fixture(scope="module")
def ros1() -> None:
    reason = _ros1_available()
    if reason is None:
        return
    res = subprocess.run(
        ["sh", str(INSTALL_SCRIPT)], capture_output=True, text=True, timeout=900, check=False
    )
    reason = _ros1_available()
    if reason is not None:
        pytest.skip(
            f"ROS 1 packages cannot be installed here ({reason}); scripts/install-ros1.sh said: "
            + " | ".join(res.stderr.strip().splitlines()[-2:])
        )


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _children(pid: int) -> list[int]:
    out: list[int] = []
    with contextlib.suppress(OSError):
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as fh:
                out += [int(c) for c in fh.read().split()]
    return out


class Processes:
    """The processes this test starts, each in its own session (process group); stops only those."""

    def __init__(self) -> None:
        self.procs: list[tuple[str, subprocess.Popen[bytes]]] = []
        self.extra_groups: list[int] = []  # roslaunch starts rosmaster/rosout in sessions of their own

    def start(self, name: str, argv: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
        with log.open("wb") as fh:
            p = subprocess.Popen(argv, env=env, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append((name, p))
        return p

    def remember_children(self, p: subprocess.Popen[bytes]) -> None:
        for c in _children(p.pid):
            with contextlib.suppress(OSError):
                if os.getpgid(c) == c and c not in self.extra_groups:
                    self.extra_groups.append(c)

    def stop_all(self) -> None:
        for _name, p in reversed(self.procs):
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(p.pid, signal.SIGKILL)
                    p.wait(timeout=5)
            # Anything left in the group (a grandchild that ignored SIGINT).
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGKILL)
        for pgid in self.extra_groups:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pgid, signal.SIGKILL)


def _wait_master(uri: str, proc: subprocess.Popen[bytes], deadline: float) -> None:
    master = xmlrpc.client.ServerProxy(uri)
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"roscore exited with status {proc.returncode}")
        with contextlib.suppress(OSError, xmlrpc.client.Error):
            code, _, _ = master.getSystemState("/lasertherm_test_harness")
            if code == 1:
                return
        time.sleep(0.1)
    raise AssertionError(f"roscore did not answer on {uri}")


# ---- the simulated recording ---------------------------------------------------------------------------

SLOP_S = 0.01  # the simulator's frames are 7 ms before a scan and 13 ms after the previous one


def _recording(seed: int = 3) -> tuple[Any, dict[str, np.ndarray]]:
    """1.5 s of the simulator (lasertherm.sim.simulate_fusion, default rig): one person walking from 2.0 m at
    +5° to 3.2 m at -8° in the room with the radiator; 50 Hz scans (3600 beams) and 10 Hz thermal frames.

    Returns the session and the arrays the driver publishes, exactly as they go on the wire: ranges and
    intensities as float32, frames as Optris mono16 counts.
    """
    from lasertherm.sim import default_rig
    from lasertherm.sim.sessions import PersonPath, simulate_fusion

    rig = default_rig()
    path = PersonPath(((2.0, 5.0), (3.2, -8.0)), pause_s=0.2)
    session = simulate_fusion(rig, paths=[path], duration_s=1.5, seed=seed)
    s0 = session.scans[0]
    arrays = {
        "scan_stamps": np.array([s.stamp_ns for s in session.scans], dtype=np.int64),
        "angle_min": np.float64(s0.angle_min),
        "angle_increment": np.float64(s0.angle_increment),
        "range_min": np.float64(s0.range_min),
        "range_max": np.float64(s0.range_max),
        "ranges": np.array([s.ranges for s in session.scans], dtype=np.float32),
        "intensities": np.array([s.intensities for s in session.scans], dtype=np.float32),
        "frame_stamps": np.array([f.stamp_ns for f in session.thermal], dtype=np.int64),
        "raw": np.array(
            [ThermalEncoding().encode(f.temperature_c) for f in session.thermal], dtype=np.uint16
        ),
    }
    return session, arrays


def _wire_scan(a: dict[str, np.ndarray], i: int) -> Any:
    from lasertherm.sensors import LaserScan

    return LaserScan(
        int(a["scan_stamps"][i]),
        float(a["angle_min"]),
        float(a["angle_increment"]),
        a["ranges"][i].astype(np.float64),
        a["intensities"][i].astype(np.float64),
        float(a["range_min"]),
        float(a["range_max"]),
    )


@pytest.mark.ros1
def test_node_fuses_live_against_a_real_roscore(ros1: None, tmp_path: Path) -> None:
    from lasertherm.fusion import FusionPipeline
    from lasertherm.io.bags import pair_nearest
    from lasertherm.io.camera_yaml import save_camera_yaml
    from lasertherm.io.files import dump_yaml
    from lasertherm.sensors import ThermalFrame

    session, arrays = _recording()
    camera, T_camera_laser = session.rig.thermal, session.rig.T_camera_laser
    save_camera_yaml(camera, tmp_path / "thermal.yaml")
    (tmp_path / "extrinsics.yaml").write_text(
        dump_yaml({"T_camera_laser": [[float(v) for v in row] for row in T_camera_laser.matrix]})
    )
    np.savez(tmp_path / "messages.npz", **arrays)
    # What `fuse` computes offline: each frame with the nearest scan within the slop, in order.
    scans = [_wire_scan(arrays, i) for i in range(len(arrays["scan_stamps"]))]
    frames = [
        ThermalFrame(int(t), ThermalEncoding().decode(raw))
        for t, raw in zip(arrays["frame_stamps"], arrays["raw"], strict=True)
    ]
    pairs = pair_nearest(scans, frames, int(SLOP_S * 1e9))
    assert len(pairs) == len(frames) == 15
    offline = FusionPipeline(camera, T_camera_laser)
    expected = [json.dumps(offline.process(sc, fr).to_json_dict(), separators=(",", ":")) for sc, fr in pairs]
    truth = {row["stamp_ns"]: row for row in session.truth_rows}
    truth_ranges = [truth[sc.stamp_ns]["nearest_range_m"] for sc, _ in pairs]
    assert all(truth[sc.stamp_ns]["n_persons"] == 1 for sc, _ in pairs)

    port = _free_port()
    env = dict(os.environ)
    for key in ("ROS_HOSTNAME", "ROS_NAMESPACE", "PYTHONPATH"):
        env.pop(key, None)
    env.update(
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_IP="127.0.0.1",
        ROS_HOME=str(tmp_path / "ros_home"),
        ROS_LOG_DIR=str(tmp_path / "ros_log"),
        PYTHONUNBUFFERED="1",
    )
    config = {
        "data": str(tmp_path / "messages.npz"),
        "camera": str(tmp_path / "thermal.yaml"),
        "node": NODE_NAME,
        "connect_timeout": 20.0,
        "result_timeout": 15.0,
        "speed": 1.0,
    }
    (tmp_path / "driver.json").write_text(json.dumps(config))
    make_launch_package(tmp_path / "ros_packages")
    env["ROS_PACKAGE_PATH"] = os.pathsep.join(
        [str(tmp_path / "ros_packages"), *filter(None, [os.environ.get("ROS_PACKAGE_PATH")])]
    )
    procs = Processes()
    try:
        core = procs.start("roscore", ["roscore", "-p", str(port)], env, tmp_path / "roscore.log")
        _wait_master(env["ROS_MASTER_URI"], core, time.monotonic() + 20)
        procs.remember_children(core)
        # The node through the example launch file, as a user starts it (roslaunch finds the running master).
        launch = procs.start(
            "roslaunch",
            [
                "roslaunch",
                LAUNCH_PACKAGE,
                LAUNCH_FILE,
                f"extrinsics:={tmp_path / 'extrinsics.yaml'}",
                f"slop:={SLOP_S}",
                "queue_size:=50",  # 1 s of scans: a busy CI machine may delay one input's thread
                "camera_frame:=thermal_optical_frame",
                "laser_frame:=laser",
            ],
            env,
            tmp_path / "node.log",
        )
        driver = subprocess.run(
            [sys.executable, __file__, "--driver", str(tmp_path / "driver.json")],
            env=env,
            capture_output=True,
            text=True,
            timeout=50,
            check=False,
            start_new_session=True,
        )
        node_alive = launch.poll() is None
        procs.remember_children(launch)
    finally:
        procs.stop_all()
    node_log = (tmp_path / "node.log").read_text(errors="replace")[-3000:]
    assert driver.returncode == 0, f"driver failed:\n{driver.stderr[-3000:]}\nnode log:\n{node_log}"
    got = json.loads(driver.stdout.strip().splitlines()[-1])
    assert node_alive, f"the node died:\n{node_log}"
    assert got["connected"], f"the node never subscribed:\n{node_log}"
    assert launch.returncode == 0, f"roslaunch did not shut down cleanly on SIGINT:\n{node_log}"
    assert "process has died" not in node_log, node_log

    # Every frame fused with the right scan, in order, exactly as `fuse` does it offline (the same JSON text).
    assert (got["published_scans"], got["published_frames"]) == (len(scans), len(frames))
    assert got["detections"] == expected, node_log
    detections = [json.loads(line) for line in got["detections"]]
    for det, truth_m in zip(detections, truth_ranges, strict=True):
        assert len(det["persons"]) == 1
        assert abs(det["persons"][0]["range_m"] - truth_m) <= 0.03
        assert not det["persons"][0]["in_blind_zone"]
    # Markers: DELETEALL, then a cylinder and a text per person, in the laser frame, at the person.
    assert len(got["persons"]) == len(frames)
    for markers, det in zip(got["persons"], detections, strict=True):
        assert [m["action"] for m in markers] == [3, 0, 0]  # DELETEALL, ADD, ADD
        assert {m["frame"] for m in markers} == {"laser"}
        body, label = markers[1], markers[2]
        assert (body["type"], label["type"]) == (3, 9)  # CYLINDER, TEXT_VIEW_FACING
        person = det["persons"][0]
        b, rad = np.radians(person["bearing_deg"]), max(person["width_m"] / 2, 0.05)
        # The body cylinder touches the nearest body point, along its bearing.
        np.testing.assert_allclose(
            [body["x"], body["y"]], (person["range_m"] + rad) * np.array([np.cos(b), np.sin(b)]), atol=2e-3
        )
        assert abs(float(label["text"].split()[-2]) - person["range_m"]) <= 0.005
    # The overlay picture (bgr8, the thermal image upscaled plus header and legend, not blank).
    ov = got["overlay"]
    assert ov is not None, node_log
    assert ov["encoding"] == "bgr8"
    assert ov["height"] >= 2 * camera.height and ov["width"] >= 2 * camera.width  # ~overlay_scale 2
    assert ov["bytes"] == ov["height"] * ov["width"] * 3 and ov["std"] > 5
    # The static transform: laser in the camera optical frame = T_camera_laser.
    tf = got["tf"]
    assert (tf["parent"], tf["child"]) == ("thermal_optical_frame", "laser")
    np.testing.assert_allclose(tf["t"], T_camera_laser.t, atol=1e-9)
    np.testing.assert_allclose(tf["q"], T_camera_laser.as_quaternion(), atol=1e-9)
    # Nothing the test started is left running.
    for _name, p in procs.procs:
        assert p.poll() is not None
    for pgid in procs.extra_groups:
        with pytest.raises(ProcessLookupError):
            os.killpg(pgid, 0)


# ---- the driver (runs in its own process: ``python test_ros1_node.py --driver config.json``) ---------


def _ros_time(rospy: Any, ns: int) -> Any:
    return rospy.Time(ns // 1_000_000_000, ns % 1_000_000_000)


def _driver(config_path: str) -> int:
    """Publish the recorded pairs to the node, collect what it publishes, print one JSON object."""
    from lasertherm.io.camera_yaml import load_camera_yaml
    from lasertherm.ros.node import import_ros1

    cfg = json.loads(Path(config_path).read_text())
    data = np.load(cfg["data"])
    camera = load_camera_yaml(cfg["camera"])
    ros = import_ros1()
    rospy, sm = ros.rospy, ros.sensor_msgs
    rospy.init_node("lasertherm_test_driver", disable_signals=True)
    node = "/" + cfg["node"]
    got: dict[str, Any] = {"detections": [], "persons": [], "overlay": None, "tf": None}

    def on_detections(msg: Any) -> None:
        got["detections"].append(msg.data)

    def on_persons(msg: Any) -> None:
        got["persons"].append(
            [
                {"type": m.type, "action": m.action, "frame": m.header.frame_id, "x": m.pose.position.x,
                 "y": m.pose.position.y, "text": m.text}
                for m in msg.markers
            ]
        )  # fmt: skip

    def on_overlay(msg: Any) -> None:
        if got["overlay"] is None:
            px = np.frombuffer(msg.data, np.uint8)
            got["overlay"] = {
                "height": msg.height,
                "width": msg.width,
                "encoding": msg.encoding,
                "bytes": len(msg.data),
                "std": float(px.std()),
            }

    def on_tf(msg: Any) -> None:
        for t in msg.transforms:
            tr, q = t.transform.translation, t.transform.rotation
            got["tf"] = {"parent": t.header.frame_id, "child": t.child_frame_id,
                         "t": [tr.x, tr.y, tr.z], "q": [q.x, q.y, q.z, q.w]}  # fmt: skip

    subs = [
        rospy.Subscriber(node + "/detections", ros.std_msgs.String, on_detections),
        rospy.Subscriber(node + "/persons", ros.visualization_msgs.MarkerArray, on_persons),
        rospy.Subscriber(node + "/overlay", sm.Image, on_overlay),
        rospy.Subscriber("/tf_static", ros.tf2_msgs.TFMessage, on_tf),
    ]
    info = sm.CameraInfo()
    info.header.frame_id = "thermal_optical_frame"
    info.width, info.height = camera.width, camera.height
    info.distortion_model = camera.distortion_model
    info.D = [float(v) for v in camera.D]
    info.K = [float(v) for v in np.ravel(camera.K)]
    info.R = [float(v) for v in np.ravel(camera.R_rect)]
    info.P = [float(v) for v in np.ravel(camera.P)]
    pub_info = rospy.Publisher("/thermal/camera_info", sm.CameraInfo, queue_size=1, latch=True)
    pub_info.publish(info)
    pub_scan = rospy.Publisher("/scan", sm.LaserScan, queue_size=100)
    pub_img = rospy.Publisher("/thermal/image_raw", sm.Image, queue_size=100)

    deadline = time.monotonic() + cfg["connect_timeout"]
    while time.monotonic() < deadline and not (
        pub_scan.get_num_connections() and pub_img.get_num_connections()
        and all(s.get_num_connections() for s in subs[:3])
    ):  # fmt: skip
        time.sleep(0.05)
    connected = time.monotonic() < deadline
    time.sleep(0.3)  # let the node's side of the new connections settle
    events = sorted(
        [(int(t), 0, i) for i, t in enumerate(data["scan_stamps"])]
        + [(int(t), 1, j) for j, t in enumerate(data["frame_stamps"])]
    )
    n_scans = n_frames = 0
    start_wall, start_stamp = time.monotonic(), events[0][0]
    for stamp, kind, i in events if connected else []:
        wait = start_wall + (stamp - start_stamp) * 1e-9 / cfg["speed"] - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        if kind == 0:
            scan = sm.LaserScan()
            scan.header.stamp = _ros_time(rospy, stamp)
            scan.header.frame_id = "laser"
            scan.angle_min = float(data["angle_min"])
            scan.angle_increment = float(data["angle_increment"])
            scan.angle_max = scan.angle_min + scan.angle_increment * (data["ranges"].shape[1] - 1)
            scan.time_increment = 0.0
            scan.scan_time = 0.02
            scan.range_min, scan.range_max = float(data["range_min"]), float(data["range_max"])
            scan.ranges = data["ranges"][i].tolist()
            scan.intensities = data["intensities"][i].tolist()
            pub_scan.publish(scan)
            n_scans += 1
        else:
            raw = np.ascontiguousarray(data["raw"][i].astype("<u2"))
            img = sm.Image()
            img.header.stamp = _ros_time(rospy, stamp)
            img.header.frame_id = "thermal_optical_frame"
            img.height, img.width = raw.shape
            img.encoding, img.is_bigendian, img.step = "mono16", 0, raw.shape[1] * 2
            img.data = raw.tobytes()
            pub_img.publish(img)
            n_frames += 1
    n = n_frames
    deadline = time.monotonic() + cfg["result_timeout"]
    while time.monotonic() < deadline and (len(got["detections"]) < n or got["tf"] is None):
        time.sleep(0.05)
    time.sleep(0.2)
    got["connected"] = connected
    got["published_scans"], got["published_frames"] = n_scans, n_frames
    print(json.dumps(got))
    rospy.signal_shutdown("driver done")
    return 0


if __name__ == "__main__" and len(sys.argv) == 3 and sys.argv[1] == "--driver":
    sys.exit(_driver(sys.argv[2]))
