"""Estimate the thermal camera's delay from a recording (``lasertherm time-offset``, ``fuse --thermal-latency
auto``).

:func:`time_offset_bag` reads the first ``max_seconds`` of scans and thermal frames (and the rig's yaw from
odometry or an IMU if the bag has one that agrees with the scans), and calls
:func:`lasertherm.fusion.latency.estimate_thermal_latency`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from typing import Any

import numpy as np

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

__all__ = ["read_window", "read_yaw_source", "time_offset_bag"]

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
    order = np.argsort(np.asarray(t_ns), kind="stable")
    t_sorted = [t_ns[i] for i in order]
    yaw = np.unwrap(np.asarray([vals[i] for i in order]))
    keep = [0] + [i for i in range(1, len(t_sorted)) if t_sorted[i] > t_sorted[i - 1]]
    return YawTrack.from_samples(
        [t_sorted[i] for i in keep], [float(yaw[i]) for i in keep]
    ), f"odometry {topic}"


def read_window(
    bag_path: str | os.PathLike[str],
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
    bag_path: str | os.PathLike[str],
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
