"""``lasertherm calibrate-intrinsics``: intrinsic calibration from a bag topic or an image folder.

Thin wrapper: :func:`calibrate_source` reads the frames (bag via :mod:`lasertherm.io.bags`, folders/globs
via :mod:`lasertherm.io.images`) and calls :func:`lasertherm.calibration.intrinsics.calibrate_from_frames`;
:func:`run` prints the summary, writes the ROS camera YAML (atomically) and, with ``--report``, figures.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from lasertherm import __version__
from lasertherm.calibration.intrinsics import IntrinsicsConfig, IntrinsicsResult, calibrate_from_frames
from lasertherm.calibration.patterns import PATTERN_KINDS, DetectorConfig, PatternSpec
from lasertherm.errors import InputError
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.io.files import write_text_atomic
from lasertherm.sensors import ThermalEncoding

THERMAL_ENCODINGS = ("mono16", "16uc1", "32fc1")


def iter_source_frames(
    source: str,
    topic: str = "/thermal/image_raw",
    thermal: ThermalEncoding | None = None,
    progress: bool = False,
    on_warning: Callable[[str], None] | None = None,
) -> Iterator[tuple[str, npt.NDArray[Any]]]:
    """``(name, pixels)`` of every frame of a bag topic or an image folder / glob / file, in order.

    Bag thermal topics (``mono16``/``16UC1``/``32FC1``) give °C (decoded with ``thermal``); other bag image
    topics and image files give their pixels as stored (8/16 bit; the detector stretches each frame).
    A damaged bag is read as far as it goes: once its frames are read, ``on_warning`` gets each note of
    what was skipped (the bag reader's ``skipped``: cut off, undecodable messages), as the other commands
    print them. For image files it gets the image reader's notes (files skipped in the folder, palette
    colours that are not temperatures: :func:`lasertherm.io.images.iter_images`).
    """
    from lasertherm.io.images import is_image_source, iter_images

    if is_image_source(source):
        items = iter_images(source, on_note=on_warning)
        if progress:
            items = tqdm(items, desc="images", unit="img", leave=False)
        for name, image in items:
            yield name, np.asarray(image.pixels)
        return
    if not os.path.exists(source):
        raise InputError(f"source {source!r} does not exist; give a bag or an image folder / glob")
    from lasertherm.io.bags import IMAGE_TYPES, open_bag

    with open_bag(source) as bag:
        bag.require(topic, IMAGE_TYPES)
        enc = (bag.image_encoding(topic) or "").lower()
        if enc in THERMAL_ENCODINGS:
            for frame in bag.thermal(topic, thermal, progress=progress):
                yield f"{topic}@{frame.stamp_ns * 1e-9:.3f}", np.asarray(frame.temperature_c)
        else:
            for img in bag.images(topic, progress=progress):
                yield f"{topic}@{img.stamp_ns * 1e-9:.3f}", np.asarray(img.pixels)
        if on_warning is not None:
            for reason in dict.fromkeys(bag.skipped):
                on_warning(reason)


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
    on_warning: Callable[[str], None] | None = None,
) -> IntrinsicsResult:
    """Calibrate from a bag topic or an image folder / glob (what the command does, without output).

    ``on_frame(frame_index, found)`` is called after each frame (progress, per-frame detection record);
    ``on_warning(note)`` for each part of a damaged bag that could not be read (before the solve)."""
    frames = iter_source_frames(source, topic, thermal, progress, on_warning)
    return calibrate_from_frames(
        frames,
        pattern,
        config,
        detector,
        keep_frames=keep_frames,
        camera_name=camera_name,
        on_frame=on_frame,
    )


def header_comment(result: IntrinsicsResult, command_line: str | None = None) -> str:
    lines = [
        f"lasertherm {__version__} calibrate-intrinsics",
        (
            f"RMS reprojection error {result.rms:.4f} px; views used {len(result.used)}, "
            f"rejected {len(result.rejected)}, frames {result.n_frames}"
        ),
        (
            f"pattern {result.pattern.kind} {result.pattern.cols}x{result.pattern.rows}, "
            f"spacing {result.pattern.spacing} m"
        ),
    ]
    if command_line:
        lines.append(f"command: {command_line}")
    return "\n".join(lines)


def write_report(result: IntrinsicsResult, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Figures (detections, per-view errors, coverage) and ``intrinsics.json`` into ``out_dir``."""
    from lasertherm.report.intrinsics_figures import save_intrinsics_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = save_intrinsics_figures(result, out)
    js = out / "intrinsics.json"
    write_text_atomic(js, json.dumps(result.to_dict(), indent=2, allow_nan=False) + "\n")
    return [*paths, js]


def _command_line(args: argparse.Namespace) -> str:
    parts = [
        "lasertherm", "calibrate-intrinsics", args.source, "--pattern", args.pattern,
        "--rows", str(args.rows), "--cols", str(args.cols), "--spacing", str(args.spacing),
        "--distortion-model", args.distortion_model,
    ]  # fmt: skip
    if args.fix_aspect_ratio:
        parts.append("--fix-aspect-ratio")
    if args.thermal_encoding:
        parts += ["--thermal-encoding", args.thermal_encoding]
    parts += ["--topic", args.topic, "--max-views", str(args.max_views), "-o", args.output]
    return " ".join(shlex.quote(a) for a in parts)


def run(args: argparse.Namespace) -> int:
    pattern = PatternSpec(args.pattern, args.rows, args.cols, args.spacing)
    config = IntrinsicsConfig(
        distortion_model=args.distortion_model,
        fix_aspect_ratio=args.fix_aspect_ratio,
        max_views=args.max_views,
        min_views=min(5, args.max_views),
    )
    detector = DetectorConfig(
        polarity=args.polarity, corner_window=args.corner_window, refine=args.refine_centres
    )
    thermal = ThermalEncoding.parse(args.thermal_encoding) if args.thermal_encoding else None
    result = calibrate_source(
        args.source,
        pattern,
        config,
        detector,
        topic=args.topic,
        thermal=thermal,
        keep_frames=args.report is not None,
        progress=not args.quiet and sys.stderr.isatty(),
        camera_name=args.camera_name,
        on_warning=lambda reason: print(f"warning: {reason}", file=sys.stderr),
    )
    command_line = _command_line(args)
    save_camera_yaml(result.camera, args.output, comment=header_comment(result, command_line))
    print(result.summary())
    print(f"wrote {args.output}")
    if args.report is not None:
        for p in write_report(result, args.report):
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
    p.add_argument("--rows", type=int, required=True, help="points per column (OpenCV pattern height)")
    p.add_argument("--cols", type=int, required=True, help="points per row (OpenCV pattern width)")
    p.add_argument(
        "--spacing",
        type=float,
        required=True,
        help="metres: circle distance / square size (acircles: row distance, as OpenCV and ROS)",
    )
    p.add_argument("--topic", default="/thermal/image_raw", help="image topic of a bag (default %(default)s)")
    p.add_argument(
        "--thermal-encoding",
        default=None,
        metavar="optris|lepton-centikelvin|SCALE,OFFSET",
        help="raw mono16 -> °C of a bag's thermal topic (default optris)",
    )
    p.add_argument(
        "--distortion-model",
        choices=("plumb_bob", "rational_polynomial", "equidistant", "auto"),
        default="plumb_bob",
        help="plumb_bob (k3 fitted only if held-out views show it predicts better), rational_polynomial, "
        "equidistant, or auto (plumb_bob or rational_polynomial by held-out error); default %(default)s",
    )
    p.add_argument("--fix-aspect-ratio", action="store_true", help="keep fx = fy (CALIB_FIX_ASPECT_RATIO)")
    p.add_argument("--max-views", type=int, default=40, help="views used at most (default %(default)s)")
    p.add_argument("--polarity", choices=("auto", "hot", "cold"), default="auto", help="circle polarity")
    p.add_argument(
        "--corner-window",
        type=int,
        default=None,
        help="chessboard cornerSubPix half window, px (default auto)",
    )
    p.add_argument("--refine-centres", action="store_true", help="weighted-centroid refinement of circles")
    p.add_argument("--camera-name", default="camera", help="camera_name in the YAML")
    p.add_argument("--report", metavar="DIR", default=None, help="write figures and intrinsics.json here")
    p.add_argument("-o", "--output", required=True, help="camera YAML to write")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p
