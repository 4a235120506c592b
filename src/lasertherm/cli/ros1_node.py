"""``lasertherm ros1-node``: run the fusion live as a ROS 1 node (rospy, imported lazily)."""

from __future__ import annotations

import argparse
from typing import Any

_EPILOG = """\
ROS arguments after the options pass through to rospy: remappings (scan:=/r2000/scan), private parameters
(_slop:=0.03 _thermal_topic:=/optris/thermal_image_raw _publish_overlay:=false) and special keys
(__name:=lasertherm_front __ns:=/robot). Parameters: see docs/ros.md. Needs ROS 1 (scripts/install-ros1.sh)
and a running roscore (ROS_MASTER_URI).
"""


def _add_options(p: argparse.ArgumentParser, defaults: Any) -> None:
    p.add_argument(
        "--extrinsics", default=defaults, help="extrinsics YAML with T_camera_laser (sets ~extrinsics_file)"
    )
    p.add_argument(
        "--camera",
        default=defaults,
        help="thermal camera YAML (sets ~camera_file; default: wait for ~camera_info_topic)",
    )
    p.add_argument("--name", default=defaults, help="node name (default lasertherm)")
    p.add_argument(
        "--thermal-latency",
        default=defaults,
        metavar="SECONDS|auto|FILE",
        help="the camera's delay, as fuse --thermal-latency (sets ~thermal_latency)",
    )


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "ros1-node",
        help="run the fusion live as a ROS 1 node (subscribes to a LaserScan and a thermal Image)",
        description=(
            "Subscribe to a sensor_msgs/LaserScan and a thermal sensor_msgs/Image (approximate time "
            "sync with an explicit ~slop), fuse them as `fuse` does and publish ~detections "
            "(std_msgs/String, one JSON object per pair), ~persons (visualization_msgs/MarkerArray), "
            "~overlay (sensor_msgs/Image bgr8) and T_camera_laser on /tf_static."
        ),
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_options(p, None)
    p.add_argument(
        "--make-package",
        metavar="DIR",
        default=None,
        help="write the roslaunch launcher package lasertherm_ros into DIR and exit (see docs/ros.md)",
    )
    p.add_argument("ros_args", nargs=argparse.REMAINDER, help="ROS remappings and _param:=value pairs")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    # Options written after ROS arguments land in the remainder: pick them out again.
    late = argparse.ArgumentParser(add_help=False)
    _add_options(late, None)
    late_args, ros_args = late.parse_known_args(list(args.ros_args))
    extrinsics = late_args.extrinsics or args.extrinsics
    camera = late_args.camera or args.camera
    name = late_args.name or args.name or "lasertherm"
    latency = late_args.thermal_latency or args.thermal_latency
    unknown = [a for a in ros_args if a.startswith("-")]
    if unknown:
        from lasertherm.errors import InputError

        raise InputError(f"unknown option(s) {' '.join(unknown)}; ROS arguments look like name:=value")
    if args.make_package:
        from lasertherm.ros.node import LAUNCH_FILE, LAUNCH_PACKAGE, make_launch_package

        pkg = make_launch_package(args.make_package)
        print(f"ros1-node: wrote the launcher package {LAUNCH_PACKAGE} to {pkg}")
        print(f"  export ROS_PACKAGE_PATH={args.make_package}:$ROS_PACKAGE_PATH")
        print(f"  roslaunch {LAUNCH_PACKAGE} {LAUNCH_FILE} extrinsics:=/abs/path/extrinsics.yaml")
        return 0
    from lasertherm.ros.node import run_node

    overrides = {"extrinsics_file": extrinsics, "camera_file": camera, "thermal_latency": latency}
    return run_node(ros_args, node_name=name, overrides=overrides)
