"""``lasertherm export-tf``: the extrinsics as a URDF joint and ``static_transform_publisher`` commands."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from lasertherm.cli.options import number
from lasertherm.io.files import write_text_atomic
from lasertherm.io.tf_export import (
    DEFAULT_CAMERA_FRAME,
    DEFAULT_LASER_FRAME,
    FORMATS,
    export_text,
    static_transform,
)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "export-tf",
        help="print the extrinsics as a URDF joint and ROS 1 / ROS 2 static_transform_publisher commands",
        description=(
            "Read T_camera_laser from an extrinsics YAML and print the pose of the child frame in the parent "
            "frame as a URDF fixed joint, ROS 1 `rosrun tf2_ros static_transform_publisher x y z yaw pitch "
            "roll parent child` (and quaternion form) and ROS 2 `--x .. --qw .. --frame-id .. "
            "--child-frame-id ..`. By default the parent is the camera optical frame and the child the laser "
            "(the transform is T_camera_laser); --invert makes the laser the parent (T_laser_camera)."
        ),
    )
    p.add_argument(
        "extrinsics", help="extrinsics YAML with a 4x4 T_camera_laser (calibrate-extrinsics output)"
    )
    p.add_argument("--format", choices=FORMATS, default="all", help="what to print (default: all)")
    p.add_argument(
        "--parent",
        default=None,
        help="parent frame name (default: the camera frame stored in the extrinsics file, else "
        f"{DEFAULT_CAMERA_FRAME}; the laser frame with --invert)",
    )
    p.add_argument(
        "--child",
        default=None,
        help="child frame name (default: the laser frame stored in the extrinsics file, else "
        f"{DEFAULT_LASER_FRAME}; the camera frame with --invert)",
    )
    p.add_argument(
        "--invert",
        action="store_true",
        help="publish the camera as the child of the laser (the inverse transform T_laser_camera)",
    )
    p.add_argument(
        "--decimals",
        type=number(int, low=0, high=17),
        default=9,
        help="decimals of the printed numbers (default 9)",
    )
    p.add_argument("-o", "--output", default=None, help="also write the text to this file (atomically)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from lasertherm.io.extrinsics_yaml import load_extrinsics_frames

    T_camera_laser, file_camera, file_laser = load_extrinsics_frames(args.extrinsics)
    file_camera, file_laser = file_camera or DEFAULT_CAMERA_FRAME, file_laser or DEFAULT_LASER_FRAME
    if args.invert:
        laser = args.parent or file_laser
        camera = args.child or file_camera
    else:
        camera = args.parent or file_camera
        laser = args.child or file_laser
    tf = static_transform(
        T_camera_laser, camera_frame=camera, laser_frame=laser, laser_is_child=not args.invert
    )
    text = export_text(tf, args.format, decimals=max(0, int(args.decimals)))
    print(text, end="")
    if args.output:
        write_text_atomic(args.output, text)
        print(f"export-tf: written to {args.output}", file=sys.stderr)
    return 0
