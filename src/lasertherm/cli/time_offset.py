"""``lasertherm time-offset``: estimate the thermal camera's delay from a recording of a turning rig.

A thin wrapper over :func:`lasertherm.api.latency.time_offset_bag` (the first ``max_seconds`` of scans and
frames, the rig's yaw from scan matching or an agreeing odometry/IMU topic). It writes
``thermal_latency_s`` and ``thermal_latency_sigma_s`` to a YAML file (atomically) that
``fuse --thermal-latency FILE`` and the ROS 1 node read.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from lasertherm.api.latency import time_offset_bag
from lasertherm.errors import InputError
from lasertherm.fusion.latency import LatencyConfig
from lasertherm.sensors import ThermalEncoding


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
