"""``lasertherm calibrate-intrinsics``: intrinsic calibration from a bag topic or an image folder.

Thin wrapper over :func:`lasertherm.calibrate_intrinsics` (which reads the frames of a bag of any kind or
an image folder / glob and calls :func:`lasertherm.calibration.intrinsics.calibrate_from_frames`);
:func:`run` prints the summary, writes the ROS camera YAML (atomically) and, with ``--report``, figures.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

from lasertherm.api.calibrations import (
    calibrate_intrinsics,
    iter_source_frames,
    write_intrinsics_report,
)
from lasertherm.api.calibrations import intrinsics_header as header_comment
from lasertherm.calibration.intrinsics import IntrinsicsConfig, IntrinsicsResult
from lasertherm.calibration.patterns import PATTERN_KINDS, DetectorConfig, PatternSpec
from lasertherm.cli.main import library_defaults, recorded_command, run_record
from lasertherm.cli.options import number
from lasertherm.sensors import ThermalEncoding

__all__ = ["add_parser", "calibrate_source", "header_comment", "iter_source_frames", "run", "write_report"]

#: The options' defaults: the library's (one source for each default).
_D = library_defaults(calibrate_intrinsics)
_CONFIG = IntrinsicsConfig()
_DETECTOR = DetectorConfig()

#: ``--report``: figures and ``intrinsics.json`` (the library's ``write_intrinsics_report``).
write_report = write_intrinsics_report


def calibrate_source(
    source: str,
    pattern: PatternSpec,
    config: IntrinsicsConfig | None = None,
    detector: DetectorConfig | None = None,
    *,
    topic: str = "/thermal/image_raw",
    thermal: ThermalEncoding | None = None,
    keep_frames: bool = False,
    progress: bool = False,
    camera_name: str = "camera",
    on_frame: Callable[[int, bool], None] | None = None,
) -> IntrinsicsResult:
    """Calibrate from a bag topic or an image folder / glob (:func:`lasertherm.calibrate_intrinsics`)."""
    return calibrate_intrinsics(
        source,
        pattern,
        config,
        detector,
        topic=topic,
        thermal_encoding=thermal,
        keep_frames=keep_frames,
        progress=progress,
        camera_name=camera_name,
        on_frame=on_frame,
    ).result


def run(args: argparse.Namespace) -> int:
    pattern = PatternSpec(args.pattern, args.rows, args.cols, args.spacing)
    config = IntrinsicsConfig(
        distortion_model=args.distortion_model,
        fix_aspect_ratio=args.fix_aspect_ratio,
        max_views=args.max_views,
        min_views=min(5, args.max_views),
        refine_rounds=args.refine_rounds,
    )
    detector = DetectorConfig(
        polarity=args.polarity, corner_window=args.corner_window, refine=args.refine_centres
    )
    thermal = ThermalEncoding.parse(args.thermal_encoding) if args.thermal_encoding else None
    cal = calibrate_intrinsics(
        args.source,
        pattern,
        config,
        detector,
        topic=args.topic,
        thermal_encoding=thermal,
        keep_frames=args.report is not None,
        progress=not args.quiet and sys.stderr.isatty(),
        camera_name=args.camera_name,
    )
    cal.save(args.output, command_line=recorded_command(args), run=run_record(args))
    print(cal.summary())
    print(f"wrote {args.output}")
    if args.report is not None:
        for p in cal.save_report(args.report):
            print(f"wrote {p}")
    return 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = sub.add_parser(
        "calibrate-intrinsics",
        help="intrinsic calibration (circle grid or chessboard) from a bag topic or an image folder",
        description="Detect a circle grid / chessboard in thermal or ordinary frames, select views for "
        "coverage, calibrate (OpenCV), reject outlier views, and write the ROS camera_calibration YAML.",
    )
    p.add_argument(
        "source", metavar="SOURCE", help="bag (ROS 1 .bag, ROS 2 folder/.db3/.mcap) or image folder/glob"
    )
    p.add_argument("--pattern", choices=PATTERN_KINDS, required=True, help="grid kind")
    p.add_argument(
        "--rows",
        type=number(int, low=2, high=200),
        required=True,
        help="points per column (OpenCV pattern height)",
    )
    p.add_argument(
        "--cols",
        type=number(int, low=2, high=200),
        required=True,
        help="points per row (OpenCV pattern width)",
    )
    p.add_argument(
        "--spacing",
        type=number(low=0.0, low_open=True, high=10.0, unit="m"),
        required=True,
        help="metres: circle distance / square size (acircles: row distance, as OpenCV and ROS)",
    )
    p.add_argument("--topic", default=_D["topic"], help="image topic of a bag (default %(default)s)")
    p.add_argument(
        "--thermal-encoding",
        default=None,
        metavar="optris|lepton-centikelvin|SCALE,OFFSET",
        help="raw mono16 -> °C of a bag's thermal topic (default optris)",
    )
    p.add_argument(
        "--distortion-model",
        choices=("plumb_bob", "rational_polynomial", "equidistant", "auto"),
        default=_CONFIG.distortion_model,
        help="plumb_bob (k3 fitted only if held-out views show it predicts better), rational_polynomial, "
        "equidistant, or auto (plumb_bob or rational_polynomial by held-out error); default %(default)s",
    )
    p.add_argument("--fix-aspect-ratio", action="store_true", help="keep fx = fy (CALIB_FIX_ASPECT_RATIO)")
    p.add_argument(
        "--max-views",
        type=number(int, low=1, high=10_000),
        default=_CONFIG.max_views,
        help="views used at most (default %(default)s)",
    )
    p.add_argument(
        "--polarity", choices=("auto", "hot", "cold"), default=_DETECTOR.polarity, help="circle polarity"
    )
    p.add_argument(
        "--corner-window",
        type=number(int, low=1, high=100),
        default=_DETECTOR.corner_window,
        help="chessboard cornerSubPix half window, px (default auto)",
    )
    p.add_argument("--refine-centres", action="store_true", help="weighted-centroid refinement of circles")
    p.add_argument(
        "--refine-rounds",
        type=int,
        choices=range(6),
        default=_CONFIG.refine_rounds,
        metavar="N",
        help="rounds of control-point refinement on fronto-parallel undistorted views (0-5; default "
        "%(default)s)",
    )
    p.add_argument("--camera-name", default=_D["camera_name"], help="camera_name in the YAML")
    p.add_argument("--report", metavar="DIR", default=None, help="write figures and intrinsics.json here")
    p.add_argument("-o", "--output", required=True, help="camera YAML to write")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p
