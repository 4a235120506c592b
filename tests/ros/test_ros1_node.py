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
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import xmlrpc.client
from collections.abc import Iterator
from dataclasses import dataclass, fields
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
        "",
        "",
    )
    # Frame names: the extrinsics file's unless set; else the ROS-style defaults.
    assert (
        p.with_frames("cam_optical_frame", "r2000").camera_frame,
        p.with_frames(None, None).laser_frame,
    ) == (
        "cam_optical_frame",
        "laser",
    )
    set_names = NodeParams.from_getter({"camera_frame": "a", "extrinsics_file": "e"}.get)
    assert set_names.with_frames("b", "c").camera_frame == "a"
    with pytest.raises(InputError, match="not a valid ROS frame id"):
        NodeParams.from_getter({"camera_frame": "thermal;touch /tmp/x;#", "extrinsics_file": "e"}.get)
    # The same pairing tolerance as `fuse` by default (one rule, one default).
    assert (
        NodeParams.from_getter(lambda k, d: d, {"extrinsics_file": "e"}).fusion_config().tolerance_ms == 15.0
    )
    cfg = p.fusion_config()
    assert (cfg.band_c, cfg.hottest_window_c, cfg.tolerance_ms) == ((28.0, 38.0), 3.0, 20.0)
    with pytest.raises(InputError, match="band"):
        NodeParams.from_getter({"band_low_c": 40, "extrinsics_file": "e"}.get).fusion_config()
    with pytest.raises(InputError, match="extrinsics"):
        NodeParams.from_getter(lambda k, d: d)
    with pytest.raises(InputError, match="slop"):
        NodeParams.from_getter({"slop": 0.0, "extrinsics_file": "e"}.get)
    assert NodeParams.from_getter({"live": 8765, "extrinsics_file": "e"}.get).live == "8765"
    for bad in ("host:", "70000", "x"):
        with pytest.raises(InputError, match="~live"):
            NodeParams.from_getter({"live": bad, "extrinsics_file": "e"}.get)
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


@pytest.mark.parametrize("variant", ["ragged", "no_intensities", "one_echo", "empty_beams"])
def test_multi_echo_bytes_read_as_fuse_reads_the_message(variant: str) -> None:
    """The node reads ``sensor_msgs/MultiEchoLaserScan`` from the wire bytes (genpy is too slow for 3600
    beams at 50 Hz): the same LaserScan as ``fuse`` gets from the deserialised message. The bytes are made
    by rosbags' ROS 1 serialiser (not by lasertherm)."""
    from rosbags.typesys import Stores, get_typestore

    from lasertherm.io.bags import scan_from_msg
    from lasertherm.ros.node import multi_echo_scan_from_ros1_bytes

    ts = get_typestore(Stores.ROS1_NOETIC)
    rng = np.random.default_rng(7)
    n = 3600
    counts = {"ragged": rng.integers(0, 4, n), "no_intensities": rng.integers(1, 3, n),
              "one_echo": np.ones(n, int), "empty_beams": np.zeros(n, int)}[variant]  # fmt: skip
    echo = ts.types["sensor_msgs/msg/LaserEcho"]
    ranges = [echo(echoes=np.sort(rng.uniform(0.05, 12, c)).astype(np.float32)) for c in counts]
    if variant == "no_intensities":
        intens = []
    else:
        intens = [echo(echoes=rng.uniform(0, 1000, c).astype(np.float32)) for c in counts]
    header = ts.types["std_msgs/msg/Header"](
        seq=4, stamp=ts.types["builtin_interfaces/msg/Time"](sec=1_700_000_001, nanosec=20_000_000),
        frame_id="base_scan",
    )  # fmt: skip
    msg = ts.types["sensor_msgs/msg/MultiEchoLaserScan"](
        header=header, angle_min=-np.pi, angle_max=np.pi, angle_increment=2 * np.pi / n,
        time_increment=float("nan") if variant == "one_echo" else 1e-5, scan_time=0.02, range_min=0.1,
        range_max=30.0, ranges=ranges, intensities=intens,
    )  # fmt: skip
    raw = bytes(ts.serialize_ros1(msg, "sensor_msgs/msg/MultiEchoLaserScan"))
    got = multi_echo_scan_from_ros1_bytes(raw)
    want = scan_from_msg(ts.deserialize_ros1(raw, "sensor_msgs/msg/MultiEchoLaserScan"))
    assert (got.stamp_ns, got.frame_id, got.time_increment) == (
        want.stamp_ns,
        "base_scan",
        want.time_increment,
    )
    for name in ("angle_min", "angle_increment", "range_min", "range_max", "scan_time"):
        assert getattr(got, name) == getattr(want, name), name
    np.testing.assert_array_equal(got.ranges, want.ranges)
    np.testing.assert_array_equal(got.intensities, want.intensities)
    with pytest.raises(InputError, match="cannot be read"):
        multi_echo_scan_from_ros1_bytes(raw[: len(raw) // 2])


def test_a_clock_jump_the_stamps_do_not_follow_clears_after_pair_timeout() -> None:
    """``/clock`` going back with ``use_sim_time``: when the stamps jump too, the pairer reports it once and
    the clock adds nothing; when they do not (no data since), the node clears the old timeline itself once
    ``~pair_timeout`` has passed. ROS is a mock here (the node's logic only; the real clock is in the
    integration test); the items are bare stamps, the fusion is replaced by a recorder."""
    from unittest.mock import MagicMock

    from lasertherm.ros.node import FusionNode
    from lasertherm.sim import default_rig

    def make_node() -> tuple[Any, SimpleNamespace, list[Any]]:
        ros = MagicMock()
        ros.rospy.get_param.side_effect = lambda name, default=None: name == "/use_sim_time" or default
        clock = SimpleNamespace(secs=0, nsecs=0)
        ros.rospy.get_rostime.side_effect = lambda: clock
        params = NodeParams.from_getter(lambda k, d: d, {"extrinsics_file": "e", "pair_timeout": 0.3})
        rig = default_rig()
        node = FusionNode(ros, params.with_frames(None, None), rig.thermal, rig.T_camera_laser)
        fused: list[Any] = []
        node.on_pair = lambda scan, frame, context=(): fused.append((scan.stamp_ns, frame.stamp_ns))  # type: ignore[method-assign]
        return node, clock, fused

    def at(seconds: float) -> SimpleNamespace:
        return SimpleNamespace(stamp_ns=round(seconds * 1e9))

    # The stamps do not follow: the old timeline's waiting frame is fused and everything cleared, once.
    node, clock, fused = make_node()
    node.pairer.add_scan(at(5.0))
    node.pairer.add_frame(at(5.01))  # waits for a scan after its window
    clock.secs, clock.nsecs = 5, 20_000_000
    node.tick()
    clock.secs, clock.nsecs = 0, 100_000_000  # /clock goes back
    node.tick()
    assert node.n_time_jumps == 0  # not yet: the stamps may still jump by themselves
    time.sleep(0.35)
    node.tick()
    assert node.n_time_jumps == 1 and fused == [(5_000_000_000, 5_010_000_000)] and node.pairer.pending == 0
    (call,) = node.ros.rospy.logwarn.call_args_list
    assert "Detected jump back in time of 4.920 s on the clock stamps" in call.args[0]
    time.sleep(0.35)
    node.tick()
    assert node.n_time_jumps == 1

    # The stamps follow the clock: one warning, from the stamps; the clock adds none.
    node, clock, fused = make_node()
    node.pairer.add_scan(at(5.0))
    node.pairer.add_frame(at(5.01))
    clock.secs = 5
    node.tick()
    clock.secs = 0
    node.tick()
    node._handle(node.pairer.add_scan(at(0.0)))  # the new pass on both topics
    node._handle(node.pairer.add_frame(at(0.013)))
    assert node.n_time_jumps == 1
    time.sleep(0.35)
    node.tick()
    assert node.n_time_jumps == 1 and "on the scan stamps" in node.ros.rospy.logwarn.call_args.args[0]


def test_ros1_node_cli_says_how_to_install_when_rospy_is_missing(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from lasertherm.cli.main import main
    from lasertherm.ros import node, ros1_import

    def no_ros() -> Any:
        raise ImportError("No module named 'rospy'")

    monkeypatch.setattr(ros1_import, "_import_all", no_ros)
    monkeypatch.setattr(ros1_import, "ros1_python_dirs", list)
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
    # standing on the floor: the laser 1.0 m above it by default, or as given
    assert (m.z - m.height / 2, m.height) == (pytest.approx(-1.0), pytest.approx(1.7))
    held = SimpleNamespace(**vars(person) | {"range_age_s": 0.24})  # a range held in dense smoke
    assert person_markers(SimpleNamespace(persons=[held]))[0].label == "#4 33.5 C 2.00 m (held 0.2 s)"
    (low,) = person_markers(SimpleNamespace(persons=[person]), laser_height_m=0.3)
    assert low.z - low.height / 2 == pytest.approx(-0.3) and low.label_z > low.z + low.height / 2
    with pytest.raises(InputError, match="laser height"):
        person_markers(SimpleNamespace(persons=[person]), laser_height_m=float("nan"))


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
    # ... with the node's defaults (an <arg> default, or a literal value).
    root = ET.fromstring(launch_text)
    arg_defaults = {a.get("name"): a.get("default") for a in root.findall("arg")}
    for p in node.findall("param"):
        value = p.get("value", "")
        if value.startswith("$(arg "):
            value = arg_defaults[value[6:-1]] or ""
        default = next(f.default for f in fields(NodeParams) if f.name == p.get("name"))
        if p.get("name") in ("extrinsics_file",):
            continue
        assert type(default)(value if not isinstance(default, bool) else value == "true") == default, p.get(
            "name"
        )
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


@dataclass
class RosCore:
    """One roscore for the module (127.0.0.1, a free port; ROS_HOME/ROS_LOG_DIR in a temporary folder)."""

    env: dict[str, str]
    procs: Processes
    root: Path


@pytest.fixture(scope="module")
def roscore(ros1: None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[RosCore]:
    root = tmp_path_factory.mktemp("roscore")
    port = _free_port()
    env = dict(os.environ)
    for key in ("ROS_HOSTNAME", "ROS_NAMESPACE", "PYTHONPATH"):
        env.pop(key, None)
    env.update(
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_IP="127.0.0.1",
        ROS_HOME=str(root / "ros_home"),
        ROS_LOG_DIR=str(root / "ros_log"),
        PYTHONUNBUFFERED="1",
    )
    make_launch_package(root / "ros_packages")
    env["ROS_PACKAGE_PATH"] = os.pathsep.join(
        [str(root / "ros_packages"), *filter(None, [os.environ.get("ROS_PACKAGE_PATH")])]
    )
    procs = Processes()
    try:
        core = procs.start("roscore", ["roscore", "-p", str(port)], env, root / "roscore.log")
        _wait_master(env["ROS_MASTER_URI"], core, time.monotonic() + 20)
        procs.remember_children(core)
        yield RosCore(env, procs, root)
    finally:
        procs.stop_all()
    for _name, p in procs.procs:
        assert p.poll() is not None
    for pgid in procs.extra_groups:
        with pytest.raises(ProcessLookupError):
            os.killpg(pgid, 0)


# ---- the simulated recording ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Recording:
    bag: Path
    thermal_yaml: Path
    extrinsics: Path
    fuse_lines: list[str]
    truth_ranges: dict[int, float]
    T_camera_laser: Any


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    """2 s of the simulator written as a ROS 1 bag (lasertherm.sim, default rig): one person walking from
    2.0 m at +5° to 3.2 m at -8° in the room with the radiator; 50 Hz scans (3600 beams), 10 Hz mono16 thermal
    frames and CameraInfo. The extrinsics file is written as ``calibrate-extrinsics`` writes it (frame names
    from the bag's header frame_ids); ``fuse`` runs on the bag at default parameters."""
    from lasertherm.cli.main import main
    from lasertherm.io.extrinsics_yaml import extrinsics_to_dict, save_extrinsics
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig
    from lasertherm.sim.sessions import PersonPath, simulate_fusion

    out = tmp_path_factory.mktemp("recording")
    rig = default_rig()
    path = PersonPath(((2.0, 5.0), (3.2, -8.0)), pause_s=0.2)
    session = simulate_fusion(rig, paths=[path], duration_s=2.0, seed=3)
    files = write_session(session, out, "bag", name="walk")
    ext = out / "extrinsics.yaml"
    save_extrinsics(
        ext,
        extrinsics_to_dict(
            rig.T_camera_laser,
            camera_frame=session.thermal[0].frame_id,
            laser_frame=session.scans[0].frame_id,
        ),
    )
    jsonl = out / "detections.jsonl"
    args = ["fuse", str(files.bag), "--extrinsics", str(ext), "--camera", str(files.thermal_yaml)]
    assert main([*args, "-o", str(jsonl)]) == 0
    lines = jsonl.read_text().splitlines()
    assert len(lines) == len(session.thermal) == 20
    truth = {int(r["stamp_ns"]): float(r["nearest_range_m"]) for r in session.truth_rows}
    return Recording(files.bag, files.thermal_yaml, ext, lines, truth, rig.T_camera_laser)


def _start_node(
    core: RosCore, rec: Recording | SmokeRecording, log: Path, *extra: str
) -> subprocess.Popen[bytes]:
    """The node through the example launch file and the generated lasertherm_ros package, as a user starts
    it (roslaunch finds the running master); default parameters except ``extra``."""
    argv = [
        "roslaunch",
        LAUNCH_PACKAGE,
        LAUNCH_FILE,
        f"extrinsics:={rec.extrinsics}",
        f"camera:={rec.thermal_yaml}",
    ]
    return core.procs.start("roslaunch", [*argv, *extra], core.env, log)


def _rosbag_play(
    core: RosCore, bag: Path, *extra: str, topics: tuple[str, ...] = ("/scan", "/thermal/image_raw")
) -> None:
    res = subprocess.run(
        ["rosbag", "play", "-q", "--wait-for-subscribers", "--topics", *topics, *extra, str(bag)],
        env=core.env, capture_output=True, text=True, timeout=60, check=False, start_new_session=True,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]


def _start_recorder(core: RosCore, config: dict[str, Any], name: str) -> subprocess.Popen[str]:
    path = core.root / f"{name}.json"
    path.write_text(json.dumps(config))
    p = subprocess.Popen(
        [sys.executable, __file__, "--recorder", str(path)],
        env=core.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    assert p.stdout is not None
    line = p.stdout.readline()  # "ready" once subscribed to the node
    assert line.strip() == "ready", f"recorder: {line!r} {p.stderr.read() if p.poll() is not None else ''}"
    return p


def _finish_recorder(p: subprocess.Popen[str]) -> dict[str, Any]:
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err[-3000:]
    result: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    return result


def _stop(core: RosCore, p: subprocess.Popen[bytes]) -> None:
    """Stop a process this test started (SIGINT to its group, as Ctrl-C would)."""
    core.procs.remember_children(p)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(p.pid, signal.SIGINT)
    p.wait(timeout=15)


def _bag_frame_ids(bag: Path) -> dict[str, str]:
    """header.frame_id of the first message per topic, read with Debian's rosbag (not lasertherm)."""
    code = (
        "import json, sys, rosbag\n"
        "ids = {}\n"
        "with rosbag.Bag(sys.argv[1]) as b:\n"
        "    for topic, msg, _ in b.read_messages():\n"
        "        ids.setdefault(topic, msg.header.frame_id)\n"
        "print(json.dumps(ids))\n"
    )
    res = subprocess.run(["/usr/bin/python3", "-c", code, str(bag)], capture_output=True, text=True,
                         timeout=60, check=True)  # fmt: skip
    ids: dict[str, str] = json.loads(res.stdout)
    return ids


@pytest.mark.ros1
def test_rosbag_check_trusts_the_simulators_bags(ros1: None, recording: Recording, tmp_path: Path) -> None:
    """`rosbag check` (Debian's rosbag) on the simulator's ROS 1 bags: no migrations; Debian's rosbag reads
    header.seq counting up per topic, as `rosbag record` of a rospy/roscpp publisher stores it."""
    from lasertherm.io.bags import BagWriter

    # Every type the writer knows, in one bag (the fusion recording has LaserScan, Image and CameraInfo).
    other = tmp_path / "strings.bag"
    with BagWriter(other, "bag") as w:
        w.write_string("/notes", 1_700_000_000_000_000_000, "hello")
    for bag in (recording.bag, other):
        res = subprocess.run(
            ["rosbag", "check", str(bag)], capture_output=True, text=True, timeout=60, check=False
        )
        assert res.returncode == 0 and "Bag file does not need any migrations." in res.stdout, (
            res.stdout + res.stderr
        )
    code = (
        "import json, sys, rosbag\n"
        "seq = {}\n"
        "with rosbag.Bag(sys.argv[1]) as b:\n"
        "    for topic, msg, _ in b.read_messages():\n"
        "        seq.setdefault(topic, []).append(msg.header.seq)\n"
        "print(json.dumps(seq))\n"
    )
    res = subprocess.run(
        ["/usr/bin/python3", "-c", code, str(recording.bag)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    seqs = json.loads(res.stdout)
    assert set(seqs) == {"/scan", "/thermal/image_raw", "/thermal/camera_info"}
    for topic, values in seqs.items():
        assert values == list(range(len(values))), topic


@pytest.mark.ros1
def test_ros_tools_read_our_camera_yaml_and_urdf(ros1: None, recording: Recording, tmp_path: Path) -> None:
    """Debian's camera_calibration_parsers reads the simulator's camera YAML as we do; check_urdf accepts the
    URDF joint export-tf prints (with the bag's frame names from the extrinsics file)."""
    from lasertherm.cli.main import main
    from lasertherm.io.camera_yaml import load_camera_yaml

    code = (
        "import json, sys, camera_calibration_parsers as c\n"
        "name, info = c.readCalibration(sys.argv[1])\n"
        "print(json.dumps({'name': name, 'w': info.width, 'h': info.height, 'K': list(info.K),"
        " 'D': list(info.D), 'R': list(info.R), 'P': list(info.P), 'model': info.distortion_model}))\n"
    )
    res = subprocess.run(["/usr/bin/python3", "-c", code, str(recording.thermal_yaml)], capture_output=True,
                         text=True, timeout=60, check=True)  # fmt: skip
    info = json.loads(res.stdout)
    cam = load_camera_yaml(recording.thermal_yaml)
    assert (info["w"], info["h"], info["model"]) == (cam.width, cam.height, cam.distortion_model)
    np.testing.assert_allclose(np.reshape(info["K"], (3, 3)), cam.K, rtol=1e-12)
    np.testing.assert_allclose(info["D"], np.ravel(cam.D), rtol=1e-12)
    np.testing.assert_allclose(np.reshape(info["P"], (3, 4)), cam.P, rtol=1e-12)
    np.testing.assert_allclose(np.reshape(info["R"], (3, 3)), cam.R_rect, rtol=1e-12)

    urdf = tmp_path / "export.urdf"
    assert (
        main(["export-tf", str(recording.extrinsics), "--format", "urdf", "-o", str(tmp_path / "j.txt")]) == 0
    )
    joint = (tmp_path / "j.txt").read_text()
    urdf.write_text(
        '<?xml version="1.0"?>\n<robot name="rig">\n  <link name="thermal_optical_frame"/>\n'
        f'  <link name="laser"/>\n{joint}</robot>\n'
    )
    res = subprocess.run(["check_urdf", str(urdf)], capture_output=True, text=True, timeout=60, check=False)
    assert res.returncode == 0, res.stdout + res.stderr
    assert (
        "root Link: thermal_optical_frame has 1 child(ren)" in res.stdout and "child(1):  laser" in res.stdout
    )


@pytest.mark.ros1
def test_rosbag_play_into_the_node_equals_fuse_and_tf2_resolves_the_bag_frames(
    roscore: RosCore, recording: Recording
) -> None:
    """The node at default parameters, fed by `rosbag play` of the simulated bag twice (the second pass
    jumps back in time), publishes exactly the lines `fuse` writes for the bag, twice; tf2 (Debian's
    tf2_ros, a BufferCore fed by a TransformListener) resolves the frame names found in the bag."""
    ids = _bag_frame_ids(recording.bag)
    camera_frame, laser_frame = ids["/thermal/image_raw"], ids["/scan"]
    assert camera_frame.endswith("_optical_frame")  # as ROS names optical frames
    assert ids["/thermal/camera_info"] == camera_frame
    n = len(recording.fuse_lines)
    log = roscore.root / "node_play.log"
    launch = _start_node(roscore, recording, log)
    try:
        rec = _start_recorder(
            roscore,
            {"node": NODE_NAME, "expected": 2 * n, "timeout": 40.0, "tf": [camera_frame, laser_frame]},
            "play",
        )
        _rosbag_play(roscore, recording.bag, "-r", "2")
        _rosbag_play(roscore, recording.bag, "-r", "2")
        got = _finish_recorder(rec)
        node_alive = launch.poll() is None
    finally:
        _stop(roscore, launch)
    node_log = log.read_text(errors="replace")
    assert node_alive, node_log[-3000:]
    assert launch.returncode == 0, f"roslaunch did not shut down cleanly on SIGINT:\n{node_log[-3000:]}"
    assert "process has died" not in node_log, node_log[-3000:]
    # Byte for byte what `fuse` wrote, on the first and on the second pass (time went back in between).
    assert got["detections"][:n] == recording.fuse_lines, node_log[-3000:]
    assert got["detections"][n:] == recording.fuse_lines, node_log[-3000:]
    assert node_log.count("Detected jump back in time") == 1, node_log[-3000:]
    for line in recording.fuse_lines:
        det = json.loads(line)
        (person,) = det["persons"]
        stamp = min(recording.truth_ranges, key=lambda k: abs(k - det["stamp"] * 1e9))  # the scan's stamp
        assert abs(person["range_m"] - recording.truth_ranges[stamp]) <= 0.03
    # Markers: DELETEALL, then a cylinder and a text per person, in the bag's laser frame, at the person.
    assert len(got["persons"]) == 2 * n
    for markers, line in zip(got["persons"], recording.fuse_lines * 2, strict=True):
        assert [m["action"] for m in markers] == [3, 0, 0]  # DELETEALL, ADD, ADD
        assert {m["frame"] for m in markers} == {laser_frame}
        body, label = markers[1], markers[2]
        assert (body["type"], label["type"]) == (3, 9)  # CYLINDER, TEXT_VIEW_FACING
        person = json.loads(line)["persons"][0]
        b, rad = np.radians(person["bearing_deg"]), max(person["width_m"] / 2, 0.05)
        np.testing.assert_allclose(
            [body["x"], body["y"]], (person["range_m"] + rad) * np.array([np.cos(b), np.sin(b)]), atol=2e-3
        )
        # It stands on the floor, ~laser_height_m (default 1.0 m) below the scan plane, 1.7 m tall.
        assert body["z"] - body["height"] / 2 == pytest.approx(-1.0) and body["height"] == pytest.approx(1.7)
        assert label["z"] > body["z"] + body["height"] / 2
        assert abs(float(label["text"].split()[-2]) - person["range_m"]) <= 0.005
    # The overlay picture (bgr8, the thermal image upscaled plus header and legend, not blank).
    ov = got["overlay"]
    assert ov is not None and ov["encoding"] == "bgr8" and ov["frame"] == camera_frame
    assert ov["bytes"] == ov["height"] * ov["width"] * 3 and ov["std"] > 5
    # tf2 resolves the bag's frames: laser in the camera optical frame = T_camera_laser.
    tf = got["tf"]
    assert "error" not in tf, tf
    np.testing.assert_allclose(tf["t"], recording.T_camera_laser.t, atol=1e-9)
    np.testing.assert_allclose(tf["q"], recording.T_camera_laser.as_quaternion(), atol=1e-9)


@dataclass(frozen=True)
class SmokeRecording:
    bag: Path
    thermal_yaml: Path
    extrinsics: Path
    fuse_lines: list[str]
    mcap: Path
    T_camera_laser: Any


#: A user's names, not the simulator's: a FLIR Boson's optical frame and a TurtleBot-style laser frame.
USER_CAMERA_FRAME, USER_LASER_FRAME = "flir_boson_optical_frame", "base_scan"


@pytest.fixture(scope="module")
def smoke_recording(tmp_path_factory: pytest.TempPathFactory) -> SmokeRecording:
    """1 s of the simulator in medium smoke (lasertherm.sim.smoke, as `simulate fusion --smoke medium
    --multi-echo` writes it): a person walking 3.0 -> 2.5 m and one lying on the floor below the scan plane
    (reported with ``range_m: null``); first-return scans on /scan and MultiEchoLaserScan on /scan_multi.
    The frames carry a user's names (:data:`USER_CAMERA_FRAME`, :data:`USER_LASER_FRAME`). `fuse` on the
    multi-echo topic at default parameters writes the JSONL and the MCAP file."""
    import dataclasses

    from lasertherm.cli.main import main
    from lasertherm.io.extrinsics_yaml import extrinsics_to_dict, save_extrinsics
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig
    from lasertherm.sim.sessions import PersonPath
    from lasertherm.sim.smoke import LyingPerson, simulate_smoke

    out = tmp_path_factory.mktemp("smoke")
    rig = default_rig()
    walk = PersonPath(((3.0, 8.0), (2.5, 2.0)))
    s = simulate_smoke(rig, "medium", paths=[walk], lying=[LyingPerson(2.5, -12.0)], duration_s=1.0, seed=3,
                       write_multi_echo=True)  # fmt: skip
    s.scans = [dataclasses.replace(x, frame_id=USER_LASER_FRAME) for x in s.scans]
    s.multi_echo = [dataclasses.replace(x, frame_id=USER_LASER_FRAME) for x in s.multi_echo]
    s.thermal = [dataclasses.replace(x, frame_id=USER_CAMERA_FRAME) for x in s.thermal]
    files = write_session(s, out, "bag", name="smoke")
    ext = out / "extrinsics.yaml"
    save_extrinsics(
        ext,
        extrinsics_to_dict(rig.T_camera_laser, camera_frame=USER_CAMERA_FRAME, laser_frame=USER_LASER_FRAME),
    )
    jsonl, mcap = out / "detections.jsonl", out / "fused.mcap"
    args = ["fuse", str(files.bag), "--extrinsics", str(ext), "--camera", str(files.thermal_yaml)]
    assert main([*args, "--scan-topic", "/scan_multi", "-o", str(jsonl), "--mcap", str(mcap)]) == 0
    lines = jsonl.read_text().splitlines()
    assert len(lines) == len(s.thermal) == 10
    return SmokeRecording(files.bag, files.thermal_yaml, ext, lines, mcap, rig.T_camera_laser)


def test_fuse_mcap_of_a_smoke_bag_reads_with_foxglove_s_reader_and_decoders(
    smoke_recording: SmokeRecording,
) -> None:
    """`fuse --mcap` of the smoke bag, read with the mcap package's reader (chunk CRCs checked) and decoded
    with Foxglove's ROS 2 decoders (mcap-ros2-support, from each channel's embedded ``ros2msg`` schema; no
    lasertherm code): scan, thermal image, CameraInfo, overlay, detections (the JSONL lines, null ranges
    included), markers (a label without a body for a person without a range) and /tf_static, in the bag's
    frame names. Needs no ROS."""
    import cv2

    pytest.importorskip(
        "mcap_ros2", reason="mcap-ros2-support is a test dependency (pip install -e '.[test]')"
    )
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rec = smoke_recording
    got: dict[str, list[Any]] = {}
    with rec.mcap.open("rb") as fh:
        reader = make_reader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            assert (schema.encoding, channel.message_encoding) == ("ros2msg", "cdr")
            got.setdefault(channel.topic, []).append(decoded)
    n = len(rec.fuse_lines)
    assert {t: len(v) for t, v in got.items()} == {
        "/tf_static": 1, "/fusion/scan": n, "/fusion/thermal/image": n, "/fusion/thermal/camera_info": n,
        "/fusion/overlay": n, "/fusion/detections": n, "/fusion/markers": n,
    }  # fmt: skip
    assert [m.data for m in got["/fusion/detections"]] == rec.fuse_lines
    (tf,) = got["/tf_static"][0].transforms
    assert (tf.header.frame_id, tf.child_frame_id) == (USER_CAMERA_FRAME, USER_LASER_FRAME)
    tr, q = tf.transform.translation, tf.transform.rotation
    np.testing.assert_allclose([tr.x, tr.y, tr.z], rec.T_camera_laser.t, atol=1e-12)
    np.testing.assert_allclose([q.x, q.y, q.z, q.w], rec.T_camera_laser.as_quaternion(), atol=1e-12)
    scan = got["/fusion/scan"][0]
    assert scan.header.frame_id == USER_LASER_FRAME and len(scan.ranges) == 3600
    img, info = got["/fusion/thermal/image"][0], got["/fusion/thermal/camera_info"][0]
    assert (img.encoding, img.header.frame_id, info.header.frame_id) == ("32FC1", USER_CAMERA_FRAME,
                                                                        USER_CAMERA_FRAME)  # fmt: skip
    celsius = np.frombuffer(bytes(img.data), "<f4").reshape(img.height, img.width)
    assert (info.width, info.height) == (img.width, img.height) and 15 < np.median(celsius) < 30
    overlay = got["/fusion/overlay"][0]
    assert overlay.format == "jpeg" and overlay.header.frame_id == USER_CAMERA_FRAME
    assert cv2.imdecode(np.frombuffer(bytes(overlay.data), np.uint8), cv2.IMREAD_COLOR) is not None
    for arr, line in zip(got["/fusion/markers"], rec.fuse_lines, strict=True):
        persons = json.loads(line)["persons"]
        assert {m.header.frame_id for m in arr.markers} == {USER_LASER_FRAME}
        assert [m.type for m in arr.markers] == [3] + [
            t for p in persons for t in ((3, 9) if p["range_m"] is not None else (9,))
        ]  # DELETEALL, then per person a cylinder (only with a range) and a label


@pytest.mark.ros1
def test_rosbag_play_loop_with_clock_into_the_node_from_a_multi_echo_smoke_bag_with_user_frame_names(
    roscore: RosCore, smoke_recording: SmokeRecording
) -> None:
    """With ``/use_sim_time`` true, `rosbag play -l --clock` of a smoke bag (``/clock`` and the stamps jump
    back at each restart, the first messages of a pass on one topic may overtake the last of the previous
    pass on the other) into the node reading ``sensor_msgs/MultiEchoLaserScan``: every pass publishes
    `fuse`'s lines byte for byte (smoke indicator, ``range_m: null`` persons), the log has one "jump back in
    time" per restart, tf2 resolves the bag's own frame names (not the simulator's), and a Foxglove client
    on the node's ``~live`` gets the same."""
    rec = smoke_recording
    ids = _bag_frame_ids(rec.bag)
    assert ids == {
        "/scan": USER_LASER_FRAME,
        "/scan_multi": USER_LASER_FRAME,
        "/thermal/image_raw": USER_CAMERA_FRAME,
        "/thermal/camera_info": USER_CAMERA_FRAME,
    }
    dets = [json.loads(line) for line in rec.fuse_lines]
    assert all(d["smoke"]["detected"] for d in dets)  # the per-frame smoke indicator
    persons = [p for d in dets for p in d["persons"]]  # the contract: a range from the laser, or null
    assert sum(p["range_m"] is None and p["range_source"] == "none" for p in persons) >= 5  # lying person
    assert sum(p["range_m"] is not None and p["range_source"] == "laser" for p in persons) >= 5
    n = len(rec.fuse_lines)
    master = xmlrpc.client.ServerProxy(roscore.env["ROS_MASTER_URI"])
    master.setParam("/lasertherm_test", "/use_sim_time", True)  # before the nodes start (rospy reads it once)
    log = roscore.root / "node_clock.log"
    live_url = f"ws://127.0.0.1:{_free_port()}"
    playing = threading.Event()
    try:
        launch = _start_node(roscore, rec, log, "scan_topic:=/scan_multi", f"live:={live_url[5:]}")
        try:
            recorder = _start_recorder(
                roscore,
                {"node": NODE_NAME, "expected": 2 * n, "timeout": 40.0, "overlay": False,
                 "tf": [USER_CAMERA_FRAME, USER_LASER_FRAME]},
                "clock",
            )  # fmt: skip
            live = _LiveClient(live_url, playing)  # Foxglove connects to the node's ~live as it runs
            play = roscore.procs.start(
                "rosbag play -l",
                ["rosbag", "play", "-q", "-l", "--clock", "--wait-for-subscribers", str(rec.bag),
                 "--topics", "/scan_multi", "/thermal/image_raw"],
                roscore.env, roscore.root / "play_loop.log",
            )  # fmt: skip
            got = _finish_recorder(recorder)  # two passes and whatever of the third came meanwhile
            _stop(roscore, play)
            time.sleep(0.5)  # the node fuses what reached it
            playing.clear()
            live_channels, live_got = live.result()
            node_alive = launch.poll() is None
        finally:
            playing.clear()
            _stop(roscore, launch)
    finally:
        master.deleteParam("/lasertherm_test", "/use_sim_time")
    node_log = log.read_text(errors="replace")
    assert node_alive, node_log[-3000:]
    assert "skipped" not in node_log and "carries" not in node_log, node_log[-3000:]
    _check_loop_output(got, node_log, rec)
    _check_live_view(live_channels, live_got, rec)


def _check_loop_output(got: dict[str, Any], node_log: str, rec: SmokeRecording) -> None:
    """What the recorder got from the node during the looped play (passes 1 and 2 whole, 3 begun)."""
    n, dets = len(rec.fuse_lines), [json.loads(line) for line in rec.fuse_lines]
    lines = got["detections"]
    assert lines[:n] == rec.fuse_lines and lines[n : 2 * n] == rec.fuse_lines, node_log[-3000:]
    assert lines[2 * n :] == rec.fuse_lines[: len(lines) - 2 * n], node_log[-3000:]  # the third pass begun
    # One warning per restart: the node fused N pairs, i.e. ceil(N / n) passes began (the last one may have
    # begun without a pair fused yet: its first frame waits for later scans).
    fused = int(re.findall(r"lasertherm: fused (\d+) scan/frame pairs", node_log)[-1])
    warnings = node_log.count("Detected jump back in time")
    assert fused >= 2 * n and math.ceil(fused / n) - 1 <= warnings <= math.ceil(fused / n), node_log[-3000:]
    assert f"{warnings} jump(s) back in time" in node_log and " 0 frame(s) without a scan" in node_log
    # The person without a range: its label alone (the cylinder deleted), in the bag's laser frame.
    assert len(got["persons"]) >= 2 * n
    for markers, det in zip(got["persons"][: 2 * n], dets * 2, strict=True):
        assert {m["frame"] for m in markers} == {USER_LASER_FRAME}
        actions = [m["action"] for m in markers[1:]]
        assert actions == [a for p in det["persons"] for a in ((0 if p["range_m"] is not None else 2), 0)]
    tf = got["tf"]
    assert "error" not in tf, tf
    np.testing.assert_allclose(tf["t"], rec.T_camera_laser.t, atol=1e-9)
    np.testing.assert_allclose(tf["q"], rec.T_camera_laser.as_quaternion(), atol=1e-9)


def _check_live_view(channels: Any, got: Any, rec: SmokeRecording) -> None:
    """The node's live view, decoded with Foxglove's decoders: the channels of `fuse --mcap`, both passes."""
    from foxglove_client import decode_all

    n = len(rec.fuse_lines)
    live_msgs = decode_all(channels, got)
    texts = [m.data for m in live_msgs["/fusion/detections"]]
    want = [rec.fuse_lines[i % n] for i in range(len(texts))]
    assert len(texts) >= 2 * n and texts[:-1] == want[:-1]
    if texts[-1] != want[-1]:
        # the playback was stopped between a frame and the scan after it: the node paired that frame, after
        # ~pair_timeout without a scan, with the scans it had (the one before, a scan period earlier)
        got_stamp, want_stamp = json.loads(texts[-1])["stamp"], json.loads(want[-1])["stamp"]
        assert 0.0 < want_stamp - got_stamp <= 0.021, (texts[-1], want[-1])
    for topic in ("/fusion/scan", "/fusion/thermal/image", "/fusion/thermal/camera_info", "/fusion/overlay",
                  "/fusion/markers"):  # fmt: skip
        assert len(live_msgs[topic]) >= 2 * n, topic
    (tf_live,) = live_msgs["/tf_static"][0].transforms  # sent to the client once, before its first pair
    assert len(live_msgs["/tf_static"]) == 1
    assert (tf_live.header.frame_id, tf_live.child_frame_id) == (USER_CAMERA_FRAME, USER_LASER_FRAME)
    assert {m.header.frame_id for m in live_msgs["/fusion/scan"]} == {USER_LASER_FRAME}


class _LiveClient:
    """A Foxglove WebSocket client in a thread (tests/ros/foxglove_client.py): connects to the node's live
    view, subscribes to everything (the constructor returns then), collects while ``playing`` is set."""

    def __init__(self, url: str, playing: threading.Event) -> None:
        from foxglove_client import collect

        pytest.importorskip("mcap_ros2", reason="mcap-ros2-support is a test dependency")
        subscribed = threading.Event()
        self._out: dict[str, Any] = {}
        playing.set()

        def run() -> None:
            deadline = time.monotonic() + 20
            while True:  # the node's server is up once it publishes; retry a refused connection briefly
                try:
                    self._out["result"] = collect(url, playing.is_set, subscribed)
                    return
                except OSError as err:
                    if time.monotonic() > deadline:
                        self._out["error"] = err
                        subscribed.set()
                        return
                    time.sleep(0.2)
                except BaseException as err:  # reported by result()
                    self._out["error"] = err
                    subscribed.set()
                    return

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()
        assert subscribed.wait(30), "the live client did not subscribe"
        time.sleep(0.3)  # let the server register the subscriptions before the first pair
        assert "error" not in self._out, self._out["error"]

    def result(self) -> tuple[dict[int, dict[str, Any]], dict[str, list[tuple[int, bytes]]]]:
        self._thread.join(timeout=30)
        assert "error" not in self._out, self._out["error"]
        channels, got = self._out["result"]
        return channels, got


# ---- the recorder (runs in its own process: ``python test_ros1_node.py --recorder config.json``) -------


def _recorder(config_path: str) -> int:
    """Subscribe to the node, say "ready", collect until ``expected`` detections (or the timeout), look the
    TF up with tf2, print one JSON object."""
    from lasertherm.ros.node import import_ros1

    cfg = json.loads(Path(config_path).read_text())
    ros = import_ros1()
    rospy, sm = ros.rospy, ros.sensor_msgs
    import tf2_ros

    rospy.init_node("lasertherm_test_recorder", anonymous=True, disable_signals=True)
    node = "/" + cfg["node"]
    got: dict[str, Any] = {"detections": [], "persons": [], "overlay": None, "tf": None}
    buffer = tf2_ros.Buffer()
    listener = tf2_ros.TransformListener(buffer)

    def on_persons(msg: Any) -> None:
        got["persons"].append(
            [
                {"type": m.type, "action": m.action, "frame": m.header.frame_id, "x": m.pose.position.x,
                 "y": m.pose.position.y, "z": m.pose.position.z, "height": m.scale.z, "text": m.text}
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
                "frame": msg.header.frame_id,
            }

    subs = [
        rospy.Subscriber(
            node + "/detections", ros.std_msgs.String, lambda m: got["detections"].append(m.data)
        ),
        rospy.Subscriber(node + "/persons", ros.visualization_msgs.MarkerArray, on_persons),
    ]
    if cfg.get("overlay", True):  # watching ~overlay makes the node render it for every pair
        subs.append(rospy.Subscriber(node + "/overlay", sm.Image, on_overlay))
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not all(s.get_num_connections() for s in subs):
        time.sleep(0.05)
    time.sleep(0.3)  # let the node's side of the new connections settle
    print("ready", flush=True)
    deadline = time.monotonic() + cfg["timeout"]
    while time.monotonic() < deadline and len(got["detections"]) < cfg["expected"]:
        time.sleep(0.05)
    time.sleep(0.3)  # anything beyond the expected count shows up as a failure
    if cfg.get("tf"):
        parent, child = cfg["tf"]
        deadline = time.monotonic() + 5.0  # wall clock: with use_sim_time the played /clock has stopped
        while time.monotonic() < deadline and not buffer.can_transform(parent, child, rospy.Time(0)):
            time.sleep(0.05)
        try:
            t = buffer.lookup_transform(parent, child, rospy.Time(0))
            tr, q = t.transform.translation, t.transform.rotation
            got["tf"] = {"t": [tr.x, tr.y, tr.z], "q": [q.x, q.y, q.z, q.w]}
        except tf2_ros.TransformException as err:
            got["tf"] = {"error": f"{type(err).__name__}: {err}"}
    del listener
    print(json.dumps(got))
    rospy.signal_shutdown("recorder done")
    return 0


if __name__ == "__main__" and len(sys.argv) == 3 and sys.argv[1] == "--recorder":
    sys.exit(_recorder(sys.argv[2]))
