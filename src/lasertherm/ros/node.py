"""The live ROS 1 node: a thin rospy adapter around :class:`lasertherm.fusion.FusionPipeline`.

Imported only by ``lasertherm ros1-node``; nothing else in lasertherm imports ROS. ROS modules are imported
inside :func:`~lasertherm.ros.ros1_import.import_ros1` (never at module level), so the pure helpers (message
conversion, parameters, marker and JSON building) work and are tested without ROS.

Data flow (each frame fused with the scan nearest in header stamp within ``~slop``: the pairing of
``lasertherm fuse``, :class:`lasertherm.fusion.pairing.StreamPairer`, so that the node fed by ``rosbag play``
publishes exactly the lines ``fuse`` writes for the bag):

    sensor_msgs/LaserScan  -> lasertherm.sensors.LaserScan (header stamp, REP-117 ranges as they come)
    sensor_msgs/MultiEchoLaserScan (same topic) -> LaserScan of each beam's echo on a solid surface
    sensor_msgs/Image      -> lasertherm.sensors.ThermalFrame (mono16/16UC1: ``°C = raw*scale + offset``,
                              default Optris ``raw/10 - 100``; 32FC1: °C as is)
    FusionPipeline.process(scan, frame) -> FusionResult
    ~detections  std_msgs/String: ``result.to_json_dict()`` as compact JSON — the same text as a line of
                 ``lasertherm fuse`` output
    ~persons     visualization_msgs/MarkerArray in ``~laser_frame``: a DELETEALL marker, then per person a
                 cylinder (diameter = width) touching the nearest body point and standing on the floor
                 (``~laser_height_m`` below the laser), and a text label, as ``fuse --mcap`` draws them
    ~overlay     sensor_msgs/Image bgr8 from :func:`lasertherm.report.overlay.render_overlay`
    /tf_static   tf2_msgs/TFMessage (latched, what tf2_ros.StaticTransformBroadcaster sends): the pose of
                 ``~laser_frame`` in ``~camera_frame``, i.e. ``T_camera_laser`` of the extrinsics file (or
                 the inverse with ``~tf_laser_is_parent``).

The modules of the package, by concern (all names re-exported here, so ``from lasertherm.ros.node import
...`` keeps working):

- :mod:`lasertherm.ros.ros1_import` — finding and importing rospy & co. (:func:`import_ros1`).
- :mod:`lasertherm.ros.params` — the private parameters ``~name`` (:class:`NodeParams`) and their checks.
- :mod:`lasertherm.ros.messages` — ROS 1 messages in (scans, images) and the ``~detections`` JSON line.
- :mod:`lasertherm.ros.live` — the Foxglove WebSocket live view (``~live``).
- :mod:`lasertherm.ros.launch_package` — the launcher package roslaunch needs (``--make-package``).
- :mod:`lasertherm.ros.receipt` — the callbacks' queue of messages in order of receipt and its reader thread.
- this module — :class:`FusionNode` (subscribe, pair, fuse, publish) and :func:`run_node`.
"""

from __future__ import annotations

import queue
import struct
import threading
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from lasertherm.errors import InputError, LaserthermError
from lasertherm.fusion import FusionPipeline
from lasertherm.fusion.pairing import Paired, TimeJump
from lasertherm.geometry.camera import CameraModel, camera_from_camera_info
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.extrinsics_yaml import load_extrinsics_frames
from lasertherm.io.fusion_messages import person_markers
from lasertherm.io.tf_export import static_transform
from lasertherm.report.overlay import render_overlay
from lasertherm.ros.launch_package import (
    LAUNCH_EXECUTABLE,
    LAUNCH_FILE,
    LAUNCH_PACKAGE,
    launcher_command,
    make_launch_package,
)
from lasertherm.ros.messages import (
    detections_line,
    image_pixels_ros1,
    multi_echo_scan_from_ros1_bytes,
    scan_from_ros1,
    stamp_ns,
    thermal_from_ros1,
)
from lasertherm.ros.params import NodeParams
from lasertherm.ros.receipt import Receipt, ReceiptQueue, start_reader
from lasertherm.ros.ros1_import import (
    INSTALL_HINT,
    ROS1_PYTHON_DIRS,
    Ros1Modules,
    RosUnavailableError,
    import_ros1,
    ros1_python_dirs,
)
from lasertherm.sensors import LaserScan, ThermalEncoding, ThermalFrame

__all__ = [
    "INSTALL_HINT",
    "LAUNCH_EXECUTABLE",
    "LAUNCH_FILE",
    "LAUNCH_PACKAGE",
    "ROS1_PYTHON_DIRS",
    "FusionNode",
    "NodeParams",
    "Ros1Modules",
    "RosUnavailableError",
    "detections_line",
    "image_pixels_ros1",
    "import_ros1",
    "launcher_command",
    "make_launch_package",
    "multi_echo_scan_from_ros1_bytes",
    "person_markers",
    "ros1_python_dirs",
    "run_node",
    "scan_from_ros1",
    "stamp_ns",
    "thermal_from_ros1",
    "wait_for_camera",
]


class FusionNode:
    """Subscribes, pairs, fuses, publishes. Construct after ``rospy.init_node``; then :meth:`start_watch`.

    Pairing: every scan and frame goes into one :class:`lasertherm.fusion.pairing.StreamPairer` (the rule of
    ``lasertherm fuse``); a frame is fused once a scan later than its tolerance window arrived, or after
    ``~pair_timeout`` s without any scan. Threads (:func:`run_node`): the subscriber callbacks only queue
    the messages, numbered in order of receipt over both topics (:mod:`lasertherm.ros.receipt`); the reader
    (:meth:`start_reader`) converts and pairs them in that order; the worker (:meth:`start_worker`) fuses
    the decided pairs and publishes in frame order, so the person tracks see them in order. Without those
    threads (tests) the callbacks convert, pair and fuse themselves. Time going backwards (stamps, or
    ``/clock`` with ``use_sim_time``) clears the pairing buffers and the tracks with one warning.
    """

    def __init__(
        self,
        ros: Ros1Modules,
        params: NodeParams,
        camera: CameraModel,
        T_camera_laser: RigidTransform,
        config: Any = None,
    ) -> None:
        self.ros = ros
        self.params = params
        self.camera = camera
        self.T_camera_laser = T_camera_laser
        self.thermal = ThermalEncoding.parse(params.thermal_encoding)
        self._lock = threading.Lock()
        self._work: queue.SimpleQueue[Paired[LaserScan, ThermalFrame] | TimeJump] = queue.SimpleQueue()
        self._worker: threading.Thread | None = None
        self._received = ReceiptQueue()  # what the callbacks got, for the reader thread
        self._reader: threading.Thread | None = None
        self.n_processed = 0
        self.n_unpaired = 0
        self.n_time_jumps = 0
        rospy = ros.rospy
        # The static transform first: it does not depend on the fusion.
        self.pub_tf = None
        if params.publish_tf:
            self.pub_tf = rospy.Publisher("/tf_static", ros.tf2_msgs.TFMessage, queue_size=1, latch=True)
            self.pub_tf.publish(self.tf_message())
        cfg = config or params.fusion_config()
        self.pipeline = FusionPipeline(camera, T_camera_laser, cfg)
        # the one pairing rule of `fuse`; with ~thermal_latency at the exposure instant, scans turned to it
        from lasertherm.fusion.exposure import make_pairer
        from lasertherm.fusion.latency import LatencyWarmup
        from lasertherm.io.latency_yaml import parse_thermal_latency

        latency = parse_thermal_latency(params.thermal_latency) if params.thermal_latency else None
        self.warmup = (
            LatencyWarmup(camera, T_camera_laser, params.auto_latency_s) if latency == "auto" else None
        )
        self._tol_ns = round(cfg.tolerance_ms * 1e6)
        self._context_ns = round(cfg.surface.context_ms * 1e6)  # the frame's other scans, as `fuse`
        self.pairer = make_pairer(
            self._tol_ns,
            None if latency == "auto" else latency,
            widen=cfg.widen_tolerance,
            max_pending=params.queue_size,
            context_ns=self._context_ns,
        )
        self.live: Any = None
        self.live_messages: Any = None
        if params.live:
            self.live, self.live_messages = self._start_live(camera, T_camera_laser)
        self._last_scan_wall = time.monotonic()
        self._last_clock_ns: int | None = None
        self._clock_back: tuple[int, int, float, int] | None = None  # from, to, wall time, jumps then
        self._sim_time = bool(rospy.get_param("/use_sim_time", False))  # rospy reads it once, at init
        self.pub_detections = rospy.Publisher("~detections", ros.std_msgs.String, queue_size=1000)
        self.pub_persons = rospy.Publisher("~persons", ros.visualization_msgs.MarkerArray, queue_size=1000)
        self.pub_overlay = (
            rospy.Publisher("~overlay", ros.sensor_msgs.Image, queue_size=2)
            if params.publish_overlay
            else None
        )
        # Unbounded rospy queues (queue_size=None, as message_filters.Subscriber): with a queue_size, rospy
        # drops whole reads of its 64 KiB buffer under load (a 200 Hz thermal stream lost 109 of 138 frames
        # at 20x real time); a large buff_size lets one read take many messages.
        sm = ros.sensor_msgs
        self._scan_types = {
            "sensor_msgs/LaserScan": sm.LaserScan,
            "sensor_msgs/MultiEchoLaserScan": sm.MultiEchoLaserScan,
        }
        self._subs = [
            # any type: LaserScan or MultiEchoLaserScan, told apart by the publisher's connection header
            rospy.Subscriber(params.scan_topic, rospy.AnyMsg, self.on_scan_raw, buff_size=1 << 24),
            rospy.Subscriber(params.thermal_topic, ros.sensor_msgs.Image, self.on_image, buff_size=1 << 24),
        ]

    def _start_live(self, camera: CameraModel, T_camera_laser: RigidTransform) -> tuple[Any, Any]:
        """``~live``: the Foxglove WebSocket server with the channels of ``fuse --mcap``, in the node's TF
        names; never waits for a client, sends as the pairs are fused."""
        from lasertherm.io.fusion_messages import FusionMessages
        from lasertherm.ros.live import LiveView, parse_address

        messages = FusionMessages(
            camera,
            T_camera_laser,
            camera_frame=self.params.camera_frame,
            laser_frame=self.params.laser_frame,
            laser_height_m=self.params.laser_height_m,
        )
        host, port = parse_address(self.params.live, "~live")
        live = LiveView(messages.channels(), messages.schema, host=host, port=port, rate=0.0, wait_s=0.0)
        self.ros.rospy.loginfo(
            f"lasertherm: live view on {live.url} (Foxglove: Open connection, Foxglove WebSocket)"
        )
        return live, messages

    def close(self) -> None:
        """Stop the live view (if any)."""
        if self.live is not None:
            self.live.close()

    # ---- messages out -------------------------------------------------------------------------------
    def tf_message(self) -> Any:
        """``tf2_msgs/TFMessage`` with the extrinsics: laser in camera (``T_camera_laser``) or the inverse."""
        st = static_transform(
            self.T_camera_laser,
            camera_frame=self.params.camera_frame,
            laser_frame=self.params.laser_frame,
            laser_is_child=not self.params.tf_laser_is_parent,
        )
        g = self.ros.geometry_msgs
        ts = g.TransformStamped()
        ts.header.stamp = self.ros.rospy.Time.now()
        ts.header.frame_id = st.parent
        ts.child_frame_id = st.child
        t, q = st.xyz, st.quaternion
        ts.transform.translation = g.Vector3(float(t[0]), float(t[1]), float(t[2]))
        ts.transform.rotation = g.Quaternion(float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        return self.ros.tf2_msgs.TFMessage(transforms=[ts])

    def marker_array(self, result: Any, header_stamp: Any) -> Any:
        vm = self.ros.visualization_msgs
        arr = vm.MarkerArray()
        clear = vm.Marker()
        clear.header.frame_id = self.params.laser_frame
        clear.header.stamp = header_stamp
        clear.ns = "persons"
        clear.action = 3  # DELETEALL
        arr.markers.append(clear)
        for i, pm in enumerate(person_markers(result, self.params.laser_height_m)):
            body = vm.Marker()
            body.header.frame_id = self.params.laser_frame
            body.header.stamp = header_stamp
            body.ns = "persons"
            body.id = 2 * i
            body.type = vm.Marker.CYLINDER
            body.action = vm.Marker.ADD
            body.pose.position.x, body.pose.position.y = pm.x, pm.y
            body.pose.position.z = pm.z  # standing on the floor
            body.pose.orientation.w = 1.0
            body.scale.x = body.scale.y = pm.diameter
            body.scale.z = pm.height
            body.color.r, body.color.g, body.color.b = (
                (1.0, 0.1, 0.1) if pm.in_blind_zone else (1.0, 0.55, 0.1)
            )
            body.color.a = 0.8
            if not pm.has_range:  # no body where no range was measured: the label alone
                body.action = 2  # DELETE (keeps the ids paired)
            label = vm.Marker()
            label.header = body.header
            label.ns = "persons"
            label.id = 2 * i + 1
            label.type = vm.Marker.TEXT_VIEW_FACING
            label.action = vm.Marker.ADD
            label.pose.position.x, label.pose.position.y = pm.x, pm.y
            label.pose.position.z = pm.label_z
            label.pose.orientation.w = 1.0
            label.scale.z = 0.25
            label.color.r = label.color.g = label.color.b = label.color.a = 1.0
            label.text = pm.label
            arr.markers += [body, label]
        return arr

    def overlay_message(self, frame: ThermalFrame, result: Any, header: Any) -> Any:
        bgr = np.ascontiguousarray(
            render_overlay(frame, result, scale=self.params.overlay_scale), dtype=np.uint8
        )
        msg = self.ros.sensor_msgs.Image()
        msg.header = header
        msg.height, msg.width = int(bgr.shape[0]), int(bgr.shape[1])
        msg.encoding = "bgr8"
        msg.is_bigendian = 0
        msg.step = int(bgr.shape[1]) * 3
        msg.data = bgr.tobytes()
        return msg

    # ---- callbacks ----------------------------------------------------------------------------------
    def on_scan_raw(self, raw: Any) -> None:
        """``~scan_topic`` (``rospy.AnyMsg``): queued for the reader (:meth:`convert_scan_raw` there)."""
        if self._reader is None:
            self.convert_scan_raw(raw)
            return
        self._last_scan_wall = time.monotonic()
        self._received.put("scan", raw)

    def on_image(self, msg: Any) -> None:
        """``~thermal_topic``: queued for the reader (:meth:`convert_image` there)."""
        if self._reader is None:
            self.convert_image(msg)
            return
        self._received.put("image", msg)

    def convert_scan_raw(self, raw: Any) -> None:
        """A ``sensor_msgs/LaserScan`` or ``sensor_msgs/MultiEchoLaserScan`` (per beam the echo on a solid
        surface, as ``fuse``) by the type in the publisher's connection header, deserialised (ranges as
        numpy arrays) and paired."""
        header = getattr(raw, "_connection_header", None) or {}
        msgtype = header.get("type", "")
        cls = self._scan_types.get(msgtype)
        if cls is None or header.get("md5sum", cls._md5sum) != cls._md5sum:
            self.ros.rospy.logwarn_throttle(
                5.0,
                f"lasertherm: {self.params.scan_topic} carries {msgtype or 'an unknown type'}"
                + ("" if cls is None else " of another definition (md5sum)")
                + "; expected sensor_msgs/LaserScan or sensor_msgs/MultiEchoLaserScan",
            )
            return
        try:
            if msgtype == "sensor_msgs/MultiEchoLaserScan":
                scan = multi_echo_scan_from_ros1_bytes(raw._buff)
            else:
                msg = cls()
                msg.deserialize_numpy(raw._buff, np)
                scan = scan_from_ros1(msg)
        except (LaserthermError, self.ros.genpy.DeserializationError, struct.error) as err:
            self.ros.rospy.logwarn_throttle(5.0, f"lasertherm: skipped a scan that cannot be read: {err}")
            return
        self._add_scan(scan)

    def on_scan(self, msg: Any) -> None:
        """A deserialised ``sensor_msgs/LaserScan`` or ``MultiEchoLaserScan``."""
        try:
            scan = scan_from_ros1(msg)
        except LaserthermError as err:
            self.ros.rospy.logwarn_throttle(5.0, f"lasertherm: skipped a scan: {err}")
            return
        self._add_scan(scan)

    def _add_scan(self, scan: LaserScan) -> None:
        with self._lock:
            self._last_scan_wall = time.monotonic()
            if self.warmup is not None:
                self._warm_up(scan)
                return
            self._handle(self.pairer.add_scan(scan))

    def convert_image(self, msg: Any) -> None:
        """A ``sensor_msgs/Image`` to a :class:`ThermalFrame` (of the camera's size), paired."""
        try:
            frame = thermal_from_ros1(msg, self.thermal)
            if (frame.width, frame.height) != self.camera.size:
                raise InputError(
                    f"thermal image is {frame.width}x{frame.height} but the camera model is "
                    f"{self.camera.width}x{self.camera.height}; check ~camera_file / ~camera_info_topic"
                )
        except LaserthermError as err:
            self.ros.rospy.logwarn_throttle(5.0, f"lasertherm: skipped a thermal frame: {err}")
            return
        with self._lock:
            if self.warmup is not None:
                self.warmup.add_frame(frame)
                return
            self._handle(self.pairer.add_frame(frame))

    def _warm_up(self, scan: LaserScan) -> None:
        """``~thermal_latency: auto``: collect, then estimate the delay and start fusing with it (caller holds
        the lock). A window that cannot tell is logged and the next one tried."""
        from lasertherm.fusion.exposure import make_pairer

        wu = self.warmup
        assert wu is not None
        wu.add_scan(scan)
        if not wu.ready:
            return
        rospy = self.ros.rospy
        try:
            est = wu.estimate()
        except LaserthermError as err:
            rospy.logwarn(f"lasertherm: {err}; trying the next {self.params.auto_latency_s:g} s")
            wu.restart()
            return
        rospy.loginfo(
            f"lasertherm: thermal latency {est.thermal_latency_s * 1e3:.1f} ms ± {est.sigma_s * 1e3:.1f} ms "
            f"(estimated on {est.n_frames} frames); fusing at the exposure instants from now on"
        )
        self.pairer = make_pairer(
            self._tol_ns,
            est.thermal_latency_s,
            widen=self.pipeline.config.widen_tolerance,
            max_pending=self.params.queue_size,
            context_ns=self._context_ns,
        )
        for s in wu.scans[-50:]:  # the scans around the next frames' exposures
            self.pairer.add_scan(s)
        self.warmup = None

    def tick(self) -> None:
        """Called periodically (:meth:`start_watch`): pair frames that waited ``~pair_timeout`` s without a
        scan, and watch ``/clock`` (with ``use_sim_time``) for a jump back."""
        with self._lock:
            events: list[Paired[LaserScan, ThermalFrame] | TimeJump] = []
            idle = time.monotonic() - self._last_scan_wall > self.params.pair_timeout
            if self.pairer.pending and idle and self._received.empty():  # and no scan left to read
                events += self.pairer.flush()
            if self._sim_time:
                events += self._watch_clock()
            self._handle(events)

    def _watch_clock(self) -> list[Paired[LaserScan, ThermalFrame] | TimeJump]:
        """``/clock`` (``use_sim_time``) went back: the stamps normally jump with it, and the pairer reports
        that once; only when they have not done so ``~pair_timeout`` s later (no data since, or data that
        does not follow the clock) are the old timeline's buffers cleared here (caller holds the lock)."""
        now = self.ros.rospy.get_rostime()
        now_ns = int(now.secs) * 1_000_000_000 + int(now.nsecs)
        if self._last_clock_ns is not None and now_ns < self._last_clock_ns:
            self._clock_back = (self._last_clock_ns, now_ns, time.monotonic(), self.pairer.time_jumps)
        self._last_clock_ns = now_ns
        if self._clock_back is None or time.monotonic() - self._clock_back[2] < self.params.pair_timeout:
            return []
        from_ns, to_ns, _, jumps = self._clock_back
        self._clock_back = None
        return self.pairer.clock_jumped(from_ns, to_ns) if self.pairer.time_jumps == jumps else []

    def start_watch(self, period_s: float = 0.05) -> threading.Thread:
        """Run :meth:`tick` every ``period_s`` (wall clock, so it runs while ``/clock`` stands still)."""
        rospy = self.ros.rospy

        def loop() -> None:
            while not rospy.is_shutdown():
                time.sleep(period_s)
                self.tick()

        th = threading.Thread(target=loop, name="lasertherm-watch", daemon=True)
        th.start()
        return th

    def start_reader(self) -> threading.Thread:
        """Convert and pair in a thread of its own, in order of receipt: the callbacks then only queue, so a
        burst (``rosbag play -r 20``) is read off the sockets at once instead of backing up into the
        player's queues, which it drops when it leaves at the bag's end."""

        def handle(r: Receipt) -> None:
            (self.convert_scan_raw if r.kind == "scan" else self.convert_image)(r.message)

        self._reader = start_reader(self._received, handle, lambda: not self.ros.rospy.is_shutdown())
        return self._reader

    def start_worker(self) -> threading.Thread:
        """Fuse in a thread of its own (the reader only converts and pairs): the decided pairs in frame
        order, as fast as it can."""
        rospy = self.ros.rospy

        def loop() -> None:
            while not rospy.is_shutdown():
                try:
                    ev = self._work.get(timeout=0.1)
                except queue.Empty:
                    continue
                self._process([ev])

        self._worker = threading.Thread(target=loop, name="lasertherm-fuse", daemon=True)
        self._worker.start()
        return self._worker

    @property
    def backlog(self) -> int:
        """Decided pairs waiting for the worker, and received messages waiting for the reader."""
        return self._work.qsize() + self._received.qsize()

    def _handle(self, events: list[Paired[LaserScan, ThermalFrame] | TimeJump]) -> None:
        """Hand decided pairs on in order (caller holds the lock): to the worker if it runs, else fuse."""
        if self._worker is not None:
            for ev in events:
                self._work.put(ev)
            return
        self._process(events)

    def _process(self, events: list[Paired[LaserScan, ThermalFrame] | TimeJump]) -> None:
        """Fuse and publish decided pairs in order (one thread at a time: the worker, or the lock holder)."""
        for ev in events:
            if isinstance(ev, TimeJump):
                self.pipeline.reset()
                self.n_time_jumps += 1
                self.ros.rospy.logwarn(f"lasertherm: {ev.message()}")
                continue
            if ev.scan is None:
                self.n_unpaired += 1
                continue
            self.on_pair(ev.scan, ev.frame, ev.context)

    def on_pair(self, scan: LaserScan, frame: ThermalFrame, context: Any = ()) -> None:
        """Fuse one pair (``context``: the frame's other scans, from the pairer) and publish ``~detections``,
        ``~persons`` and (if watched) ``~overlay``."""
        result = self.pipeline.process(scan, frame, context=list(context))
        self.n_processed += 1
        self.pub_detections.publish(self.ros.std_msgs.String(data=detections_line(result)))
        self.pub_persons.publish(self.marker_array(result, self._time(scan.stamp_ns)))
        watched_live = self.live is not None and self.live.watched
        overlay = None
        if self.pub_overlay is not None and self.pub_overlay.get_num_connections() > 0:
            header = self.ros.std_msgs.Header()
            header.stamp = self._time(frame.stamp_ns)
            header.frame_id = frame.frame_id
            overlay = self.overlay_message(frame, result, header)
            self.pub_overlay.publish(overlay)
        if watched_live:
            self._send_live(result, result.scan or scan, frame, overlay)

    def _send_live(self, result: Any, scan: LaserScan, frame: ThermalFrame, overlay_msg: Any) -> None:
        """The pair's messages of every ``fuse --mcap`` channel to the live view (``/tf_static`` again for
        a client that subscribed to it since the last pair)."""
        from lasertherm.io.fusion_messages import TF_STATIC_TOPIC

        assert self.live is not None and self.live_messages is not None
        if overlay_msg is not None:  # the picture ~overlay got, not drawn twice
            bgr = np.frombuffer(overlay_msg.data, np.uint8).reshape(overlay_msg.height, overlay_msg.width, 3)
        else:
            bgr = render_overlay(frame, result, scale=self.params.overlay_scale)
        records = self.live_messages.frame(result, bgr, scan, frame)
        if self.live.take_new_subscription(TF_STATIC_TOPIC) and records[0].topic != TF_STATIC_TOPIC:
            records.insert(0, self.live_messages.tf_static(int(result.stamp_ns)))
        self.live.send(records)

    def _time(self, ns: int) -> Any:
        return self.ros.rospy.Time(ns // 1_000_000_000, ns % 1_000_000_000)


def wait_for_camera(ros: Ros1Modules, params: NodeParams) -> CameraModel:
    """The thermal camera: ``~camera_file`` if set, else the first CameraInfo on ``~camera_info_topic``."""
    if params.camera_file:
        return load_camera_yaml(params.camera_file)
    rospy = ros.rospy
    rospy.loginfo(f"lasertherm: waiting for CameraInfo on {params.camera_info_topic}")
    try:
        msg = rospy.wait_for_message(
            params.camera_info_topic, ros.sensor_msgs.CameraInfo, timeout=params.camera_info_timeout
        )
    except rospy.ROSException as err:
        if rospy.is_shutdown():
            raise KeyboardInterrupt from err
        raise InputError(
            f"no CameraInfo on {params.camera_info_topic} within {params.camera_info_timeout:g} s; "
            "set ~camera_file to the thermal camera YAML or ~camera_info_topic to the right topic"
        ) from err
    return camera_from_camera_info(msg)


def run_node(
    ros_args: list[str],
    *,
    node_name: str = "lasertherm",
    overrides: Mapping[str, Any] | None = None,
) -> int:
    """Initialise rospy (``ros_args``: remappings ``a:=b`` and private params ``_name:=value``), spin.

    Returns 0 on a clean shutdown. Raises :class:`LaserthermError` for a missing ROS, bad parameters or files.
    """
    ros = import_ros1()
    rospy = ros.rospy
    rospy.init_node(node_name, argv=[node_name, *ros_args])
    params = NodeParams.from_getter(lambda name, default: rospy.get_param("~" + name, default), overrides)
    T_camera_laser, file_camera, file_laser = load_extrinsics_frames(params.extrinsics_file)
    params = params.with_frames(file_camera, file_laser)
    camera = wait_for_camera(ros, params)
    node = FusionNode(ros, params, camera, T_camera_laser)
    node.start_worker()
    node.start_reader()
    node.start_watch()
    rospy.loginfo(
        f"lasertherm: fusing {params.scan_topic} + {params.thermal_topic} "
        f"(nearest scan within {params.slop:g} s); "
        f"publishing {rospy.resolve_name('~detections')}, {rospy.resolve_name('~persons')}"
        + (f", {rospy.resolve_name('~overlay')}" if params.publish_overlay else "")
    )
    try:
        rospy.spin()
    finally:
        node.close()
    rospy.loginfo(
        f"lasertherm: fused {node.n_processed} scan/frame pairs, {node.n_unpaired} frame(s) without a scan "
        f"within the slop, {node.n_time_jumps} jump(s) back in time"
    )
    return 0
