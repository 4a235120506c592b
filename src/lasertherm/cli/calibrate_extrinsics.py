"""``lasertherm calibrate-extrinsics``: laser–thermal extrinsic calibration from a recording of the V target.

    lasertherm calibrate-extrinsics BAG --camera thermal.yaml --target target.yaml -o extrinsics.yaml \\
        [--scan-topic /scan] [--thermal-topic /thermal/image_raw] [--method target|noir] [--report DIR] \\
        [--thermal-encoding optris|lepton-centikelvin|SCALE,OFFSET] \\
        [--noir-camera noir.yaml] [--noir-topic /noir/image_raw]

Methods are dispatched through :data:`METHODS` (name -> runner). ``target`` is
:func:`lasertherm.calibration.extrinsics.calibrate_target`; ``noir`` (issue 9) calls
``lasertherm.calibration.noir.calibrate_noir(scans, frames, noir_images, camera, noir_camera, target)`` which
must return an :class:`~lasertherm.calibration.extrinsics.ExtrinsicsResult` (``method="noir"``).
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lasertherm.calibration.extrinsics import ExtrinsicsConfig, ExtrinsicsResult, calibrate_target
from lasertherm.calibration.laser_features import NOMINAL_T_CAMERA_LASER
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import outline_model
from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.extrinsics_yaml import (
    extrinsics_to_dict,
    load_extrinsics,
    save_extrinsics,
    static_transform_publisher_line,
)
from lasertherm.io.target_yaml import load_target
from lasertherm.ros.tf_export import (
    DEFAULT_CAMERA_FRAME,
    DEFAULT_LASER_FRAME,
    frame_from_header,
    validate_frame_id,
)
from lasertherm.sensors import Image, LaserScan, ThermalEncoding, ThermalFrame


@dataclass
class Recording:
    """What a method gets: the streams of the bag and the loaded files."""

    scans: list[LaserScan]
    thermal: list[ThermalFrame]
    camera: CameraModel
    target: Target
    args: argparse.Namespace
    noir: list[Image] | None = None


def _guess(rec: Recording) -> RigidTransform:
    """The rough mount that gates the beams to the camera's view and orders the scan's end points: the
    ``--guess`` file's ``T_camera_laser``, else the nominal mount (camera looking along laser +x)."""
    path = getattr(rec.args, "guess", None)
    return NOMINAL_T_CAMERA_LASER if path is None else load_extrinsics(path)


def _run_target(rec: Recording) -> ExtrinsicsResult:
    config = ExtrinsicsConfig(T_camera_laser_guess=_guess(rec))
    return calibrate_target(rec.scans, rec.thermal, rec.camera, rec.target, config)


def _run_noir(rec: Recording) -> ExtrinsicsResult:
    try:
        noir_mod = importlib.import_module("lasertherm.calibration.noir")
    except ModuleNotFoundError as err:
        if err.name != "lasertherm.calibration.noir":
            raise
        raise CalibrationError(
            "--method noir needs lasertherm.calibration.noir, which this installation lacks; "
            "use --method target"
        ) from err
    if rec.args.noir_camera is None:
        raise InputError("--method noir needs --noir-camera noir.yaml (the NoIR camera's intrinsics)")
    noir_camera = load_camera_yaml(rec.args.noir_camera)
    result: ExtrinsicsResult = noir_mod.calibrate_noir(
        rec.scans,
        rec.thermal,
        rec.noir or [],
        rec.camera,
        noir_camera,
        rec.target,
        noir_mod.NoirConfig(
            mapping=getattr(rec.args, "noir_mapping", "homography"), T_camera_laser_guess=_guess(rec)
        ),
    )
    return result


#: Calibration methods: name -> (runner, needs NoIR images).
METHODS: dict[str, tuple[Callable[[Recording], ExtrinsicsResult], bool]] = {
    "target": (_run_target, False),
    "noir": (_run_noir, True),
}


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
    p.add_argument("--scan-topic", default="/scan")
    p.add_argument("--thermal-topic", default="/thermal/image_raw")
    p.add_argument("--method", choices=sorted(METHODS), default="target")
    p.add_argument("--report", default=None, help="folder for figures (scan with fitted V, residuals)")
    p.add_argument(
        "--thermal-encoding",
        default="optris",
        help="mono16 scale: optris (default, raw/10-100), lepton-centikelvin, or SCALE,OFFSET",
    )
    p.add_argument("--noir-camera", default=None, help="NoIR camera intrinsics (--method noir)")
    p.add_argument("--noir-topic", default="/noir/image_raw", help="NoIR image topic (--method noir)")
    p.add_argument(
        "--noir-mapping",
        choices=["homography", "affine"],
        default="homography",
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


def read_recording(args: argparse.Namespace, needs_noir: bool) -> Recording:
    from lasertherm.io.bags import open_bag

    camera = load_camera_yaml(args.camera)
    target = load_target(args.target)
    outline_model(target)  # refuse a target that is not a V of two triangles before reading the bag
    encoding = ThermalEncoding.parse(args.thermal_encoding)
    with open_bag(args.bag) as bag:
        bag.require(args.scan_topic, ["sensor_msgs/msg/LaserScan", "sensor_msgs/LaserScan"])
        bag.require(args.thermal_topic, ["sensor_msgs/msg/Image", "sensor_msgs/Image"])
        scans = list(bag.scans(args.scan_topic))
        frames = list(bag.thermal(args.thermal_topic, encoding))
        noir = list(bag.images(args.noir_topic)) if needs_noir else None
        for reason in bag.skipped:
            print(f"warning: {reason}", file=sys.stderr)
    if not scans:
        raise InputError(f"topic {args.scan_topic} has no readable scans")
    if not frames:
        raise InputError(f"topic {args.thermal_topic} has no readable thermal frames")
    return Recording(scans, frames, camera, target, args, noir)


def run(args: argparse.Namespace) -> int:
    runner, needs_noir = METHODS[args.method]
    if getattr(args, "guess", None):
        load_extrinsics(args.guess)  # a broken --guess file fails before the bag is read
    for name, option in ((args.camera_frame, "--camera-frame"), (args.laser_frame, "--laser-frame")):
        if name is not None:
            validate_frame_id(name, option)
    rec = read_recording(args, needs_noir)
    if args.camera_frame is None:
        args.camera_frame = frame_from_header(
            rec.thermal[0].frame_id, DEFAULT_CAMERA_FRAME, "thermal image", "--camera-frame"
        )
    if args.laser_frame is None:
        args.laser_frame = frame_from_header(
            rec.scans[0].frame_id, DEFAULT_LASER_FRAME, "scan", "--laser-frame"
        )
    result = runner(rec)
    command = _command_line(args)
    mapping = extrinsics_to_dict(
        result.T_camera_laser,
        sigma=result.sigma,
        residuals=result.residuals,
        poses_used=result.poses_used,
        poses_rejected=result.poses_rejected,
        method=result.method,
        command_line=command,
        camera_frame=args.camera_frame,
        laser_frame=args.laser_frame,
    )
    if args.report:
        from lasertherm.report.extrinsics_figures import write_extrinsics_figures

        write_extrinsics_figures(result, rec.camera, rec.target, Path(args.report))
    save_extrinsics(args.output, mapping)
    _print_summary(result, args)
    return 0


def _command_line(args: argparse.Namespace) -> str:
    """The command as run (rebuilt from the parsed arguments, so it is right however it was called)."""
    parts = ["lasertherm", "calibrate-extrinsics", args.bag, "--camera", args.camera, "--target", args.target]
    parts += ["-o", args.output, "--scan-topic", args.scan_topic, "--thermal-topic", args.thermal_topic]
    parts += ["--method", args.method, "--thermal-encoding", args.thermal_encoding]
    if args.report:
        parts += ["--report", args.report]
    if args.noir_camera:
        parts += ["--noir-camera", args.noir_camera, "--noir-topic", args.noir_topic]
    if getattr(args, "guess", None):
        parts += ["--guess", args.guess]
    return " ".join(shlex.quote(str(a)) for a in parts)


def _print_summary(result: ExtrinsicsResult, args: argparse.Namespace) -> None:
    T = result.T_camera_laser
    s = result.sigma
    print(f"T_camera_laser ({result.method}, {len(result.poses_used)} poses used):")
    for row in T.matrix:
        print("  [" + ", ".join(f"{v: .6f}" for v in row) + "]")
    print(
        f"sigma: rotation {s[0]:.3f} {s[1]:.3f} {s[2]:.3f} deg, "
        f"translation {s[3]:.1f} {s[4]:.1f} {s[5]:.1f} mm"
    )
    r = result.residuals
    if "pnp_rmse_px" in r:
        print(
            f"residuals: PnP reprojection RMS {r['pnp_rmse_px']:.3f} px, median {r['pnp_median_px']:.3f} px, "
            f"max {r['pnp_max_px']:.3f} px ({int(r['pairs_inliers'])} of {int(r['pairs'])} pairs inliers)"
        )
    elif r:
        print(
            f"residuals: laser-plane {r.get('laser_plane_rms_mm', float('nan')):.2f} mm, "
            f"edge ends {r.get('laser_end_rms_mm', float('nan')):.2f} mm, "
            f"image edges {r.get('image_edge_rms_px', float('nan')):.3f} px"
        )
    for pose, reason in result.poses_rejected:
        print(f"rejected {pose}: {reason}")
    print("ROS 1: " + static_transform_publisher_line(T, args.camera_frame, args.laser_frame, 1))
    print("ROS 2: " + static_transform_publisher_line(T, args.camera_frame, args.laser_frame, 2))
    print(f"wrote {args.output}")
