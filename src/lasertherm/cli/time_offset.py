"""``lasertherm time-offset``: estimate the thermal camera's delay from a recording of a turning rig.

``time_offset_bag`` reads the first ``max_seconds`` of scans and thermal frames (and the rig's yaw from
odometry or an IMU if the bag has one that agrees with the scans), and calls
:func:`lasertherm.fusion.latency.estimate_thermal_latency`. The CLI writes ``thermal_latency_s`` and
``thermal_latency_sigma_s`` to a YAML file (atomically) that ``fuse --thermal-latency FILE`` and the ROS 1
node read.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterator
from typing import Any

from lasertherm.errors import InputError
from lasertherm.fusion.latency import LatencyConfig, LatencyEstimate, estimate_thermal_latency
from lasertherm.fusion.motion import (
    YawTrack,
    agreeing_track,
    yaw_track_from_rates,
    yaw_track_from_scans,
)
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.bags import BagReader, header_stamp_ns, open_bag
from lasertherm.sensors import LaserScan, ThermalEncoding, ThermalFrame

ODOM_TYPES = ("nav_msgs/msg/Odometry",)
IMU_TYPES = ("sensor_msgs/msg/Imu",)


def _until(items: Iterator[Any], end_ns: int | None) -> Iterator[Any]:
    for it in items:
        if end_ns is not None and it.stamp_ns > end_ns:
            return
        yield it


def read_yaw_source(bag: BagReader, topic: str | None, end_ns: int | None) -> tuple[YawTrack, str] | None:
    """The rig's yaw from ``topic`` (nav_msgs/Odometry orientation or sensor_msgs/Imu gyro z), or from the
    first such topic in the bag when ``topic`` is None; None if the bag has neither."""
    topics = bag.topics()
    if topic is None:
        cands = [t for t, m in sorted(topics.items()) if m in ODOM_TYPES + IMU_TYPES]
        if not cands:
            return None
        topic = cands[0]
    if topic not in topics:
        raise InputError(f"yaw topic {topic!r} is not in the bag; omit --yaw-topic to use scan matching")
    kind = topics[topic]
    t_ns: list[int] = []
    vals: list[float] = []
    for msg in bag.raw_messages(topic, ODOM_TYPES + IMU_TYPES):
        st = header_stamp_ns(msg.header)
        if end_ns is not None and st > end_ns:
            break
        if kind in ODOM_TYPES:
            q = msg.pose.pose.orientation
            vals.append(math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))
        else:
            vals.append(float(msg.angular_velocity.z))
        t_ns.append(st)
    if len(t_ns) < 5:
        return None
    if kind in IMU_TYPES:
        return yaw_track_from_rates(t_ns, vals), f"imu {topic}"
    import numpy as np

    order = np.argsort(np.asarray(t_ns), kind="stable")
    t_sorted = [t_ns[i] for i in order]
    yaw = np.unwrap(np.asarray([vals[i] for i in order]))
    keep = [0] + [i for i in range(1, len(t_sorted)) if t_sorted[i] > t_sorted[i - 1]]
    return YawTrack.from_samples(
        [t_sorted[i] for i in keep], [float(yaw[i]) for i in keep]
    ), f"odometry {topic}"


def read_window(
    bag_path: str,
    *,
    scan_topic: str = "/scan",
    thermal_topic: str = "/thermal/image_raw",
    thermal_encoding: ThermalEncoding | None = None,
    max_seconds: float | None = 30.0,
) -> tuple[list[LaserScan], list[ThermalFrame], int | None]:
    """Scans and thermal frames of the first ``max_seconds`` (None: all) after the first scan, and the end
    of that window (ns)."""
    with open_bag(bag_path) as scans_bag, open_bag(bag_path) as frames_bag:
        scans_bag.require(scan_topic, ("sensor_msgs/msg/LaserScan",))
        frames_bag.require(thermal_topic, ("sensor_msgs/msg/Image",))
        scans: list[LaserScan] = []
        end_ns: int | None = None
        for s in scans_bag.scans(scan_topic):
            if end_ns is None and max_seconds is not None:
                end_ns = s.stamp_ns + round(max_seconds * 1e9)
            if end_ns is not None and s.stamp_ns > end_ns:
                break
            scans.append(s)
        # frames stamped up to 0.3 s after the window still belong to it (their delay)
        f_end = None if end_ns is None else end_ns + 300_000_000
        frames = list(_until(frames_bag.thermal(thermal_topic, thermal_encoding), f_end))
    if not scans:
        raise InputError(f"no readable scan on {scan_topic}; check the topic and the bag")
    return scans, frames, end_ns


def time_offset_bag(
    bag_path: str,
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    *,
    scan_topic: str = "/scan",
    thermal_topic: str = "/thermal/image_raw",
    thermal_encoding: ThermalEncoding | None = None,
    yaw_topic: str | None = None,
    max_seconds: float | None = 30.0,
    config: LatencyConfig | None = None,
) -> LatencyEstimate:
    """Estimate the thermal delay of a bag (module docstring)."""
    scans, frames, end_ns = read_window(
        bag_path,
        scan_topic=scan_topic,
        thermal_topic=thermal_topic,
        thermal_encoding=thermal_encoding,
        max_seconds=max_seconds,
    )
    track, failures = yaw_track_from_scans(scans)
    source = "scan matching"
    notes: list[str] = []
    with open_bag(bag_path) as bag:
        other = read_yaw_source(bag, yaw_topic, end_ns)
    if other is not None:
        ok, why = agreeing_track(track, other[0])
        if ok:
            track, source = other[0], other[1]
        else:
            notes.append(f"{other[1]} not used: {why}")
    est = estimate_thermal_latency(
        camera, T_camera_laser, scans, frames, track=track, yaw_source=source, config=config
    )
    est.match_failures = failures
    est.notes += notes
    return est


def _search(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) * 1e-3 for v in text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"--search-ms wants LOW,HIGH in ms, got {text!r}") from err
    return lo, hi


def run(args: argparse.Namespace) -> int:
    from lasertherm.io.camera_yaml import load_camera_yaml
    from lasertherm.io.extrinsics_yaml import load_extrinsics
    from lasertherm.io.files import dump_yaml, write_text_atomic

    camera = load_camera_yaml(args.camera)
    T = load_extrinsics(args.extrinsics)
    if args.max_seconds is not None and not (args.max_seconds > 0 and math.isfinite(args.max_seconds)):
        raise InputError("--max-seconds must be a positive number of seconds")
    enc = ThermalEncoding.parse(args.thermal_encoding) if args.thermal_encoding else None
    est = time_offset_bag(
        args.bag,
        camera,
        T,
        scan_topic=args.scan_topic,
        thermal_topic=args.thermal_topic,
        thermal_encoding=enc,
        yaw_topic=args.yaw_topic,
        max_seconds=args.max_seconds,
        config=LatencyConfig(search_s=args.search_ms),
    )
    print(
        f"thermal latency: {est.thermal_latency_s * 1e3:.1f} ms ± {est.sigma_s * 1e3:.1f} ms "
        f"(frames exposed that long before their stamps) from {est.n_frames} frames, {est.n_scans} scans, "
        f"{est.n_edges:.0f} depth edges per frame; rig turned up to {est.peak_turn_deg_s:.0f} deg/s "
        f"(yaw from {est.yaw_source})"
    )
    for note in est.notes:
        print(f"note: {note}", file=sys.stderr)
    if args.output:
        data = est.to_dict()
        data["bag"] = str(args.bag)
        write_text_atomic(
            args.output, "# lasertherm time-offset: thermal camera delay (docs/fusion.md)\n" + dump_yaml(data)
        )
        print(f"written: {args.output} (use: fuse --thermal-latency {args.output})")
    return 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = sub.add_parser(
        "time-offset",
        help="estimate the thermal camera's delay (late stamps) from a recording of a turning rig",
        description="Estimate thermal_latency_s (frames exposed that long before their stamps) from a "
        "recording in which the rig turns or warm things move: depth edges in the scan must meet "
        "temperature edges in the image. The rig's turn comes from scan-to-scan matching (or odometry/IMU).",
    )
    p.add_argument("bag", metavar="BAG", help="ROS 1 .bag file or ROS 2 bag folder (.db3/.mcap)")
    p.add_argument("--camera", required=True, metavar="thermal.yaml", help="thermal camera YAML")
    p.add_argument("--extrinsics", required=True, metavar="extrinsics.yaml", help="file with T_camera_laser")
    p.add_argument("-o", "--output", metavar="offset.yaml", help="write thermal_latency_s and its sigma here")
    p.add_argument("--scan-topic", default="/scan")
    p.add_argument("--thermal-topic", default="/thermal/image_raw")
    p.add_argument("--thermal-encoding", metavar="optris|lepton-centikelvin|SCALE,OFFSET")
    p.add_argument(
        "--yaw-topic", metavar="TOPIC", help="nav_msgs/Odometry or sensor_msgs/Imu (default: the first found)"
    )
    p.add_argument(
        "--max-seconds", type=float, default=30.0, help="use the first seconds of the bag (default 30)"
    )
    p.add_argument(
        "--search-ms",
        type=_search,
        default=(-0.05, 0.25),
        metavar="LOW,HIGH",
        help="delays searched (-50,250)",
    )
    p.set_defaults(func=run)
    return p
