"""``lasertherm fuse``: temperature per beam, the hottest target and tracked persons from a bag.

``fuse_bag`` streams the bag (it never holds the whole recording): thermal frames and scans are read by two
readers side by side, each frame is paired with the scan nearest in header stamp within the tolerance
(:class:`lasertherm.fusion.pairing.StreamPairer`, the same rule as the ROS 1 node), fused by
:class:`lasertherm.fusion.FusionPipeline`, and written
as one JSON line (atomically: the JSONL file appears only when the whole bag is done). Overlay pictures (PNG)
and an MCAP file for Foxglove are optional. A damaged bag is read as far as it goes; what was skipped and why
is reported. When no frame pairs with a scan (clocks apart, wrong tolerance) or a stream's header stamps are
all equal (a driver that does not stamp), ``fuse`` fails with the reason and writes nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from lasertherm.errors import InputError
from lasertherm.fusion.pairing import Paired, StreamPairer, TimeJump
from lasertherm.fusion.pipeline import FusionConfig, FusionPipeline, FusionResult
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.bags import open_bag
from lasertherm.io.extrinsics_yaml import load_extrinsics
from lasertherm.io.files import atomic_write, write_bytes_atomic
from lasertherm.sensors import LaserScan, ThermalEncoding, ThermalFrame


@dataclass
class FuseSummary:
    """What ``fuse_bag`` did.

    Attributes:
        frames_read: thermal frames read; frames_fused: those paired with a scan and fused.
        frames_unpaired: frames without a scan within the tolerance; scans_read: scans read.
        frames_with_person: fused frames with at least one person; track_ids: distinct person tracks.
        nearest_range_m: smallest person range seen (NaN if none); blind_zone_m: blind-zone range.
        persons_in_blind_zone: detections flagged ``in_blind_zone``.
        skipped: reasons for messages that could not be read (damaged bags).
        wall_s: processing time; bag_s: span of the fused stamps (for the real-time factor).
        outputs: files written.
    """

    frames_read: int = 0
    frames_fused: int = 0
    frames_unpaired: int = 0
    scans_read: int = 0
    frames_with_person: int = 0
    track_ids: list[int] = field(default_factory=list)
    nearest_range_m: float = float("nan")
    blind_zone_m: float = float("nan")
    persons_in_blind_zone: int = 0
    skipped: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    bag_s: float = 0.0
    outputs: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def format(self) -> str:
        rt = f", {self.bag_s / self.wall_s:.1f}x real time" if self.wall_s > 0 and self.bag_s > 0 else ""
        lines = [
            (
                f"fused {self.frames_fused} of {self.frames_read} thermal frames, {self.scans_read} scans "
                f"({self.frames_unpaired} without a scan within tolerance) in {self.wall_s:.2f} s{rt}"
            ),
            f"persons: {len(self.track_ids)} track(s), in {self.frames_with_person} frame(s)"
            + (f", nearest {self.nearest_range_m:.2f} m" if np.isfinite(self.nearest_range_m) else ""),
            f"blind zone: nearer than {self.blind_zone_m:.2f} m the scan line is outside the thermal image"
            + (f" ({self.persons_in_blind_zone} detection(s) flagged)" if self.persons_in_blind_zone else ""),
        ]
        if self.skipped:
            lines.append(f"skipped ({len(self.skipped)}): " + "; ".join(self.skipped[:5]))
            if len(self.skipped) > 5:
                lines.append(f"  ... and {len(self.skipped) - 5} more")
        return "\n".join(lines)


def load_extrinsics_file(path: str) -> RigidTransform:
    """``T_camera_laser`` from an extrinsics YAML (:func:`lasertherm.io.extrinsics_yaml.load_extrinsics`)."""
    return load_extrinsics(path)


class _StampCheck:
    """Watches the header stamps of both streams; :meth:`check` raises when pairing by stamp failed."""

    def __init__(self) -> None:
        self.frame_first: int | None = None
        self.scan_first: int | None = None
        self.frames_constant = True
        self.scans_constant = True
        self.n_frames = 0
        self.n_scans = 0

    def see_frame(self, stamp_ns: int) -> None:
        self.n_frames += 1
        if self.frame_first is None:
            self.frame_first = stamp_ns
        elif stamp_ns != self.frame_first:
            self.frames_constant = False

    def see_scan(self, stamp_ns: int) -> None:
        self.n_scans += 1
        if self.scan_first is None:
            self.scan_first = stamp_ns
        elif stamp_ns != self.scan_first:
            self.scans_constant = False

    def check(self, summary: FuseSummary, scan_topic: str, thermal_topic: str, tolerance_ms: float) -> None:
        for topic, n, constant, first in (
            (thermal_topic, self.n_frames, self.frames_constant, self.frame_first),
            (scan_topic, self.n_scans, self.scans_constant, self.scan_first),
        ):
            if n >= 2 and constant:
                raise InputError(
                    f"all {n} header stamps of {topic} are {first} ns, so frames cannot be paired with scans "
                    "by time; record with drivers that stamp their messages"
                )
        if self.n_frames == 0:
            raise InputError(f"no readable thermal frame on {thermal_topic}; check the topic and the bag")
        if summary.frames_fused == 0:
            offset = ""
            if self.frame_first is not None and self.scan_first is not None:
                dt = (self.frame_first - self.scan_first) * 1e-9
                offset = f"; the first frame is stamped {dt:+.3f} s from the first scan (clocks apart?)"
            raise InputError(
                f"none of {self.n_frames} thermal frames could be paired with one of {self.n_scans} scans "
                f"within {tolerance_ms:g} ms{offset}; check the topics, --tolerance-ms or the clocks"
            )


def _warn_implausible_temperatures(temperature_c: Any) -> None:
    """Warn (stderr) when a frame's median lies outside -50..150 °C: most likely a wrong --thermal-encoding
    (e.g. Optris counts decoded as Lepton centikelvin read as -260 °C)."""
    t = np.asarray(temperature_c)[np.isfinite(temperature_c)]
    if t.size and not -50.0 <= float(np.median(t)) <= 150.0:
        print(
            f"warning: the first thermal frame reads {float(np.median(t)):.1f} °C (median); "
            "is --thermal-encoding right for this camera?",
            file=sys.stderr,
        )


def _scans_ahead(it: Iterator[LaserScan]) -> Iterator[LaserScan | None]:
    yield from it
    while True:
        yield None


def fuse_bag(
    bag_path: str,
    camera: CameraModel | None,
    T_camera_laser: RigidTransform,
    output: str,
    *,
    config: FusionConfig | None = None,
    scan_topic: str = "/scan",
    thermal_topic: str = "/thermal/image_raw",
    camera_info_topic: str | None = None,
    thermal_encoding: ThermalEncoding | None = None,
    overlay_dir: str | None = None,
    mcap_path: str | None = None,
    progress: bool = False,
    on_result: Any = None,
) -> FuseSummary:
    """Fuse a bag (module docstring). ``camera`` None: taken from the bag's CameraInfo topic
    (``camera_info_topic``, default the thermal topic's ``camera_info`` sibling). ``on_result`` (optional)
    is called with each :class:`FusionResult` and its thermal frame."""
    cfg = config or FusionConfig()
    tol_ns = round(cfg.tolerance_ms * 1e6)
    summary = FuseSummary()
    t0 = time.perf_counter()
    tracks: set[int] = set()
    first_stamp: int | None = None
    last_stamp = 0
    with open_bag(bag_path) as frames_bag, open_bag(bag_path) as scans_bag:
        frames_bag.require(thermal_topic, ("sensor_msgs/msg/Image",))
        scans_bag.require(scan_topic, ("sensor_msgs/msg/LaserScan",))
        if camera is None:
            info = camera_info_topic or thermal_topic.rsplit("/", 1)[0] + "/camera_info"
            if info not in frames_bag.topics():
                raise InputError(
                    f"no --camera file given and the bag has no {info} topic; pass --camera thermal.yaml"
                )
            camera = frames_bag.camera_info(info)
            if camera is None:
                raise InputError(f"{info} has no messages; pass --camera thermal.yaml")
        pipe = FusionPipeline(camera, T_camera_laser, cfg)
        summary.blind_zone_m = pipe.blind_zone_m
        pairer: StreamPairer[LaserScan, ThermalFrame] = StreamPairer(tol_ns)
        scans = _scans_ahead(scans_bag.scans(scan_topic))
        pending = next(scans)
        mcap = None
        if mcap_path:
            from lasertherm.io.mcap_out import FusionMcapWriter

            mcap = FusionMcapWriter(mcap_path, T_camera_laser)
        stamps = _StampCheck()
        overlays_written: list[Path] = []
        render = None
        if overlay_dir or mcap is not None:
            from lasertherm.report.overlay import render_overlay

            render = render_overlay
        try:
            with atomic_write(output, "w") as out:

                def handle(events: list[Paired[LaserScan, ThermalFrame] | TimeJump]) -> None:
                    nonlocal first_stamp, last_stamp
                    for ev in events:
                        if isinstance(ev, TimeJump):
                            print(f"warning: {ev.message()}", file=sys.stderr)
                            pipe.reset()
                            continue
                        if ev.scan is None:
                            summary.frames_unpaired += 1
                            continue
                        frame = ev.frame
                        res: FusionResult = pipe.process(ev.scan, frame)
                        summary.frames_fused += 1
                        out.write(json.dumps(res.to_json_dict(), separators=(",", ":")) + "\n")
                        first_stamp = res.stamp_ns if first_stamp is None else first_stamp
                        last_stamp = res.stamp_ns
                        if res.persons:
                            summary.frames_with_person += 1
                            tracks.update(p.track_id for p in res.persons)
                            near = min(p.range_m for p in res.persons)
                            if not (summary.nearest_range_m <= near):
                                summary.nearest_range_m = near
                            summary.persons_in_blind_zone += sum(p.in_blind_zone for p in res.persons)
                        if render is not None:
                            img = render(frame, res)
                            if overlay_dir:
                                ok, buf = cv2.imencode(".png", img)
                                if ok:
                                    name = Path(overlay_dir) / f"overlay_{summary.frames_fused - 1:06d}.png"
                                    write_bytes_atomic(name, buf.tobytes())
                                    overlays_written.append(name)
                            if mcap is not None:
                                mcap.write(res, img)
                        if on_result is not None:
                            on_result(res, frame)

                for frame in frames_bag.thermal(thermal_topic, thermal_encoding, progress=progress):
                    summary.frames_read += 1
                    if summary.frames_read == 1:
                        _warn_implausible_temperatures(frame.temperature_c)
                    stamps.see_frame(frame.stamp_ns)
                    # Scans up to one beyond the frame's tolerance window: that one decides the frame.
                    while pending is not None and pending.stamp_ns <= frame.stamp_ns + tol_ns:
                        stamps.see_scan(pending.stamp_ns)
                        handle(pairer.add_scan(pending))
                        summary.scans_read += 1
                        pending = next(scans)
                    handle(pairer.add_frame(frame))
                # the scans left after the last frame decide the last frames; the rest count too
                while pending is not None:
                    stamps.see_scan(pending.stamp_ns)
                    handle(pairer.add_scan(pending))
                    summary.scans_read += 1
                    pending = next(scans)
                handle(pairer.flush())
                stamps.check(summary, scan_topic, thermal_topic, cfg.tolerance_ms)
            if mcap is not None:
                mcap.close()
        except BaseException:
            if mcap is not None:
                mcap.abort()
            for f in overlays_written:
                with contextlib.suppress(OSError):
                    f.unlink()
            raise
        summary.skipped = list(dict.fromkeys(frames_bag.skipped + scans_bag.skipped))
    summary.track_ids = sorted(tracks)
    summary.wall_s = time.perf_counter() - t0
    summary.bag_s = 0.0 if first_stamp is None else (last_stamp - first_stamp) * 1e-9
    summary.outputs = [output] + ([overlay_dir] if overlay_dir else []) + ([mcap_path] if mcap_path else [])
    return summary


def _band(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"--band wants LOW,HIGH in °C, got {text!r}") from err
    return lo, hi


def run(args: argparse.Namespace) -> int:
    from lasertherm.io.camera_yaml import load_camera_yaml

    camera = load_camera_yaml(args.camera) if args.camera else None
    T = load_extrinsics_file(args.extrinsics)
    config = FusionConfig(band_c=args.band, tolerance_ms=args.tolerance_ms, hottest_window_c=args.window)
    enc = ThermalEncoding.parse(args.thermal_encoding) if args.thermal_encoding else None
    summary = fuse_bag(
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
    )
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
    p.add_argument("--scan-topic", default="/scan")
    p.add_argument("--thermal-topic", default="/thermal/image_raw")
    p.add_argument("--overlay-dir", metavar="DIR", help="write an overlay PNG per fused frame here")
    p.add_argument("--mcap", metavar="fused.mcap", help="write overlays and detections for Foxglove")
    p.add_argument("--tolerance-ms", type=float, default=15.0, help="max scan-frame stamp difference (15)")
    p.add_argument(
        "--band",
        type=_band,
        default=(28.0, 38.0),
        metavar="LOW,HIGH",
        help="human surface-temperature band in °C (28,38)",
    )
    p.add_argument("--window", type=float, default=3.0, help="the paper's window below t_max in °C (3)")
    p.add_argument(
        "--thermal-encoding",
        metavar="ENC",
        help="mono16 scale: optris (default), lepton-centikelvin or SCALE,OFFSET",
    )
    p.set_defaults(func=run)
    return p
