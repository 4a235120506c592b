"""``lasertherm calibrate-extrinsics``: laser–thermal extrinsic calibration from a recording of the V target.

    lasertherm calibrate-extrinsics BAG --camera thermal.yaml --target target.yaml -o extrinsics.yaml \\
        [--scan-topic /scan] [--thermal-topic /thermal/image_raw] [--method target|noir] [--report DIR] \\
        [--thermal-encoding optris|lepton-centikelvin|SCALE,OFFSET] \\
        [--noir-camera noir.yaml] [--noir-topic /noir/image_raw]

A thin wrapper over :func:`lasertherm.calibrate_extrinsics` (methods: its
:data:`~lasertherm.api.calibrations.EXTRINSICS_METHODS`); prints the result and writes the YAML.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from lasertherm.api.calibrations import EXTRINSICS_METHODS, ExtrinsicsCalibration, calibrate_extrinsics
from lasertherm.cli.main import library_defaults, recorded_command, run_record
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.extrinsics_yaml import load_extrinsics
from lasertherm.io.target_yaml import load_target
from lasertherm.io.tf_export import validate_frame_id
from lasertherm.sensors import ThermalEncoding

__all__ = ["METHODS", "add_parser", "run"]

#: The methods ``--method`` offers (the library's registry).
METHODS = EXTRINSICS_METHODS

#: The options' defaults: the library function's (one source for each default).
_D = library_defaults(calibrate_extrinsics)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "calibrate-extrinsics",
        help="laser-thermal extrinsic calibration from a recording of the V target",
        description="Find T_camera_laser from a bag in which the heated V target is held still at several "
        "poses (docs/extrinsics.md).",
    )
    p.add_argument("bag", help="ROS 1 .bag, ROS 2 folder or .db3/.mcap file")
    p.add_argument("--camera", required=True, help="thermal camera intrinsics (ROS camera_calibration YAML)")
    p.add_argument("--target", required=True, help="target YAML (triangles: lists of three [x, y, z] in m)")
    p.add_argument("-o", "--output", required=True, help="extrinsics YAML to write")
    p.add_argument("--scan-topic", default=_D["scan_topic"])
    p.add_argument("--thermal-topic", default=_D["thermal_topic"])
    p.add_argument("--method", choices=sorted(METHODS), default=_D["method"])
    p.add_argument("--report", default=None, help="folder for figures (scan with fitted V, residuals)")
    p.add_argument(
        "--thermal-encoding",
        default="optris",
        help="mono16 scale: optris (default, raw/10-100), lepton-centikelvin, or SCALE,OFFSET",
    )
    p.add_argument("--noir-camera", default=None, help="NoIR camera intrinsics (--method noir)")
    p.add_argument("--noir-topic", default=_D["noir_topic"], help="NoIR image topic (--method noir)")
    p.add_argument(
        "--noir-mapping",
        choices=["homography", "affine"],
        default=_D["noir_mapping"],
        help="NoIR -> thermal mapping (--method noir): plane homography (default) or the paper's affine",
    )
    p.add_argument(
        "--guess",
        metavar="EXTRINSICS.yaml",
        default=None,
        help="rough T_camera_laser of the mount (any YAML with that key; a few degrees and centimetres are "
        "enough); default: camera looking along the laser's +x axis. Needed for cameras mounted sideways, "
        "tilted or upside down",
    )
    p.add_argument(
        "--camera-frame",
        default=None,
        help="TF frame of the camera (default: the thermal frames' frame_id, else thermal_optical_frame)",
    )
    p.add_argument(
        "--laser-frame",
        default=None,
        help="TF frame of the laser (default: the scans' header frame_id, else laser)",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    for name, option in ((args.camera_frame, "--camera-frame"), (args.laser_frame, "--laser-frame")):
        if name is not None:
            validate_frame_id(name, option)  # a bad option fails before any file is read
    guess = load_extrinsics(args.guess) if args.guess else None  # a broken --guess fails before the bag
    camera = load_camera_yaml(args.camera)
    target = load_target(args.target)
    encoding = ThermalEncoding.parse(args.thermal_encoding)
    noir_camera = load_camera_yaml(args.noir_camera) if args.noir_camera else None
    cal = calibrate_extrinsics(
        args.bag,
        camera,
        target,
        args.method,
        scan_topic=args.scan_topic,
        thermal_topic=args.thermal_topic,
        thermal_encoding=encoding,
        noir_camera=noir_camera,
        noir_topic=args.noir_topic,
        noir_mapping=args.noir_mapping,
        guess=guess,
        camera_frame=args.camera_frame,
        laser_frame=args.laser_frame,
    )
    args.camera_frame, args.laser_frame = cal.camera_frame, cal.laser_frame
    if args.report:
        cal.save_report(Path(args.report))
    cal.save(args.output, command_line=recorded_command(args), run=run_record(args))
    _print_summary(cal, args)
    return 0


def _print_summary(cal: ExtrinsicsCalibration, args: argparse.Namespace) -> None:
    print(cal.summary())
    print(f"wrote {args.output}")
