"""``lasertherm fuse``: temperature per beam, the hottest target and tracked persons from a bag.

A thin wrapper: :func:`lasertherm.api.fusion_run.fuse_to_files` is the loop over :func:`lasertherm.fuse`
with the sinks the flags ask for (JSONL always; ``--overlay-dir`` PNGs; ``--mcap`` for Foxglove). The
defaults of the thresholds come from :class:`lasertherm.fusion.FusionConfig`.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from lasertherm.api.fusion_run import FuseSummary, fuse, fuse_to_files
from lasertherm.cli.main import library_defaults
from lasertherm.cli.options import number, number_list
from lasertherm.errors import InputError
from lasertherm.fusion.config import FusionConfig
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.extrinsics_yaml import load_extrinsics_frames
from lasertherm.io.tf_export import validate_frame_id
from lasertherm.sensors import ThermalEncoding

__all__ = ["FuseSummary", "add_parser", "run"]

_DEFAULTS = FusionConfig()
_TOPICS = library_defaults(fuse)


def _band(text: str) -> tuple[float, float]:
    values = number_list(text, "--band")
    if len(values) != 2:
        raise argparse.ArgumentTypeError(f"--band wants LOW,HIGH in °C, got {text!r}")
    return values[0], values[1]


def _start_live(args: argparse.Namespace) -> Any:
    """The Foxglove WebSocket live view of ``--live [HOST:]PORT`` (:mod:`lasertherm.ros.live`)."""
    from lasertherm.io.fusion_messages import CHANNELS, schema_text
    from lasertherm.ros.live import LiveView, parse_address

    host, port = parse_address(args.live)
    if not (args.live_wait >= 0 and args.live_wait < float("inf")):
        raise InputError(f"--live-wait must be a finite number of seconds >= 0, got {args.live_wait}")
    live = LiveView(CHANNELS, schema_text, host=host, port=port, rate=args.live_rate, wait_s=args.live_wait)
    print(
        f"live view: {live.url} (Foxglove: Open connection, Foxglove WebSocket); "
        f"waiting up to {args.live_wait:g} s for a client",
        file=sys.stderr,
        flush=True,
    )
    return live


def run(args: argparse.Namespace) -> int:
    camera = load_camera_yaml(args.camera) if args.camera else None
    T, file_camera, file_laser = load_extrinsics_frames(args.extrinsics)
    for name, option in ((args.camera_frame, "--camera-frame"), (args.laser_frame, "--laser-frame")):
        if name is not None:
            validate_frame_id(name, option)
    config = FusionConfig(
        band_c=args.band,
        tolerance_ms=args.tolerance_ms,
        widen_tolerance=not args.strict_tolerance,
        hottest_window_c=args.window,
    )
    enc = ThermalEncoding.parse(args.thermal_encoding) if args.thermal_encoding else None
    latency = None
    if args.thermal_latency is not None:
        from lasertherm.io.latency_yaml import parse_thermal_latency

        latency = parse_thermal_latency(args.thermal_latency)
    live = _start_live(args) if args.live is not None else None
    try:
        summary = fuse_to_files(
            args.bag,
            camera,
            T,
            args.output,
            config=config,
            scan_topic=args.scan_topic,
            thermal_topic=args.thermal_topic,
            thermal_encoding=enc,
            overlay_dir=args.overlay_dir,
            mcap_path=args.mcap,
            progress=sys.stderr.isatty(),
            live=live,
            laser_height_m=args.laser_height,
            frame_names=(args.camera_frame, args.laser_frame),
            default_frame_names=(file_camera, file_laser),
            thermal_latency=latency,
            workers=None if args.workers == "auto" else int(args.workers),
        )
    finally:
        if live is not None:
            live.close()
    print(summary.format())
    print(
        f"detections: {args.output}"
        + (f"; overlays: {args.overlay_dir}" if args.overlay_dir else "")
        + (f"; mcap: {args.mcap}" if args.mcap else "")
    )
    return 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = sub.add_parser(
        "fuse",
        help="temperature per laser beam, the hottest target and the distance to each warm person",
        description="Pair each thermal frame with the nearest scan, project the beams into the thermal "
        "image, and write one JSON line per fused frame: persons (range, bearing, temperature, width, track) "
        "and the paper's hottest target.",
    )
    p.add_argument("bag", metavar="BAG", help="ROS 1 .bag file or ROS 2 bag folder (.db3/.mcap)")
    p.add_argument(
        "--camera", metavar="thermal.yaml", help="thermal camera YAML (default: the bag's CameraInfo)"
    )
    p.add_argument("--extrinsics", required=True, metavar="extrinsics.yaml", help="file with T_camera_laser")
    p.add_argument("-o", "--output", required=True, metavar="detections.jsonl")
    p.add_argument("--scan-topic", default=_TOPICS["scan_topic"])
    p.add_argument("--thermal-topic", default=_TOPICS["thermal_topic"])
    p.add_argument("--overlay-dir", metavar="DIR", help="write an overlay PNG per fused frame here")
    p.add_argument(
        "--mcap",
        metavar="fused.mcap",
        help="write one MCAP file for Foxglove: scan, thermal image, CameraInfo, overlay, detections, "
        "person markers, /tf_static",
    )
    p.add_argument(
        "--live",
        metavar="[HOST:]PORT",
        help="serve the same channels live over the Foxglove WebSocket protocol while fusing "
        "(e.g. 8765; needs foxglove-sdk)",
    )
    p.add_argument(
        "--live-rate", type=float, default=1.0, help="live pace: 1 = real time (default), 0 = no pause"
    )
    p.add_argument(
        "--live-wait",
        type=float,
        default=60.0,
        help="seconds to wait for a Foxglove client before fusing (60)",
    )
    p.add_argument(
        "--laser-height",
        type=float,
        default=None,
        metavar="M",
        help="scan plane above the floor in m, for the person markers (default 1.0)",
    )
    p.add_argument("--camera-frame", help="TF name of the camera (default: the images' frame_id)")
    p.add_argument("--laser-frame", help="TF name of the laser (default: the scans' frame_id)")
    p.add_argument(
        "--tolerance-ms",
        type=number(low=0.0, high=10_000.0, unit="ms"),
        default=_DEFAULTS.tolerance_ms,
        help="max scan-frame stamp difference (%(default)g); a scanner slower than 1/(2 x this) pairs up to "
        "0.55 of its period away (see --strict-tolerance)",
    )
    p.add_argument(
        "--strict-tolerance",
        action="store_true",
        help="fuse only frames with a scan within --tolerance-ms, whatever the scanner's rate",
    )
    p.add_argument(
        "--thermal-latency",
        metavar="SECONDS|auto|FILE",
        help="the camera's delay (frames exposed that long before their stamps; auto: estimated on the "
        "first 10 s; FILE: from 'time-offset -o'): pair at the exposure instant, scans turned to it",
    )
    p.add_argument(
        "--band",
        type=_band,
        default=_DEFAULTS.band_c,
        metavar="LOW,HIGH",
        help=f"human surface-temperature band in °C ({_DEFAULTS.band_c[0]:g},{_DEFAULTS.band_c[1]:g})",
    )
    p.add_argument(
        "--window",
        type=number(low=0.0, high=100.0, unit="°C"),
        default=_DEFAULTS.hottest_window_c,
        help="the paper's window below t_max in °C (%(default)g)",
    )
    p.add_argument(
        "--thermal-encoding",
        metavar="ENC",
        help="mono16 scale: optris (default), lepton-centikelvin or SCALE,OFFSET",
    )
    p.add_argument(
        "--workers",
        choices=("auto", "0", "1"),
        default="auto",
        help="a second process that prepares the next frame (beams, image persons) while one is fused; "
        "the output is the same. auto (default): when two cores are usable and the bag has at least "
        "100 thermal frames",
    )
    p.set_defaults(func=run)
    return p
