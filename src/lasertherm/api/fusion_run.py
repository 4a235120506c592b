"""Fuse a recording: :func:`fuse` yields one :class:`~lasertherm.fusion.FusionResult` per fused frame.

``fuse(recording, camera, T_camera_laser)`` streams the bag (it never holds the whole recording): thermal
frames and scans are read by two readers side by side, each frame is paired with the scan nearest in header
stamp within the tolerance (:class:`lasertherm.fusion.pairing.StreamPairer`, the same rule as the ROS 1 node;
time that jumps back resets the tracks with a warning) and fused by
:class:`lasertherm.fusion.FusionPipeline`. The returned :class:`FusionRun` is the iterator; while and after
it runs it counts what it read (:attr:`FusionRun.summary`). When no frame pairs with a scan (clocks apart,
wrong tolerance) or a stream's header stamps are all equal (a driver that does not stamp), the iteration
ends with :class:`lasertherm.errors.InputError` giving the reason.

Writing is separate: sinks (:mod:`lasertherm.api.fusion_sinks`: :class:`JsonlSink`, :class:`OverlaySink`,
:class:`McapSink`, re-exported here) take each result;
:func:`fuse_to_files` is ``lasertherm fuse``: the loop over :func:`fuse` with the sinks asked for, every
file written atomically (nothing is left behind when the run fails).
"""

from __future__ import annotations

import contextlib
import os
import time
import warnings
from collections import deque
from collections.abc import Generator, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from lasertherm.api.frame_worker import AHEAD, MAX_AHEAD, FrameWorker, want_worker
from lasertherm.api.fusion_sinks import FusionSink, JsonlSink, McapSink, OverlaySink, overlay_image
from lasertherm.api.stream_checks import StampCheck, warn_implausible_temperatures
from lasertherm.errors import InputError, LaserthermWarning
from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.exposure import make_pairer
from lasertherm.fusion.pairing import Paired, TimeJump
from lasertherm.fusion.pipeline import FusionPipeline, FusionResult, PreparedFrame
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.bags import IMAGE_TYPES, SCAN_TYPES
from lasertherm.io.files import OutputSet
from lasertherm.io.recording import Recording, open_recording
from lasertherm.sensors import LaserScan, ThermalEncoding, ThermalFrame

__all__ = [
    "FuseSummary",
    "FusionRun",
    "FusionSink",
    "JsonlSink",
    "McapSink",
    "OverlaySink",
    "fuse",
    "fuse_to_files",
]


@dataclass
class FuseSummary:
    """What a fusion run did.

    Attributes:
        frames_read: thermal frames read; frames_fused: those paired with a scan and fused.
        frames_unpaired: frames without a scan within the tolerance; scans_read: scans read.
        frames_with_person: fused frames with at least one person; track_ids: distinct person tracks.
        frames_person_no_range: frames with persons but none with a range (smoke, below the scan plane).
        frames_smoke: frames flagged as smoky (``smoke.detected``).
        nearest_range_m: smallest person range seen (NaN if none); blind_zone_m: blind-zone range.
        persons_in_blind_zone: detections flagged ``in_blind_zone``.
        skipped: reasons for messages that could not be read (damaged bags).
        wall_s: processing time; bag_s: span of the fused stamps (for the real-time factor).
        outputs: files written.
        thermal_latency_s, thermal_latency_sigma_s: the camera delay fused with (None: pairing by the
            stamps) and its σ when estimated (``auto``).
        worker_frames: fused frames the frame worker prepared
            (:mod:`lasertherm.api.frame_worker`; 0 without one).
    """

    frames_read: int = 0
    frames_fused: int = 0
    frames_unpaired: int = 0
    scans_read: int = 0
    frames_with_person: int = 0
    frames_person_no_range: int = 0
    frames_smoke: int = 0
    track_ids: list[int] = field(default_factory=list)
    nearest_range_m: float = float("nan")
    blind_zone_m: float = float("nan")
    persons_in_blind_zone: int = 0
    skipped: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    bag_s: float = 0.0
    outputs: list[str] = field(default_factory=list)
    thermal_latency_s: float | None = None
    thermal_latency_sigma_s: float | None = None
    worker_frames: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def format(self) -> str:
        rt = f", {self.bag_s / self.wall_s:.1f}x real time" if self.wall_s > 0 and self.bag_s > 0 else ""
        if self.worker_frames:
            rt += f" ({self.worker_frames} frames prepared by the frame worker)"
        lines = [
            (
                f"fused {self.frames_fused} of {self.frames_read} thermal frames, {self.scans_read} scans "
                f"({self.frames_unpaired} without a scan within tolerance) in {self.wall_s:.2f} s{rt}"
            ),
            f"persons: {len(self.track_ids)} track(s), in {self.frames_with_person} frame(s)"
            + (f", nearest {self.nearest_range_m:.2f} m" if np.isfinite(self.nearest_range_m) else "")
            + (f"; no range in {self.frames_person_no_range}" if self.frames_person_no_range else ""),
            f"blind zone: nearer than {self.blind_zone_m:.2f} m the scan line is outside the thermal image"
            + (f" ({self.persons_in_blind_zone} detection(s) flagged)" if self.persons_in_blind_zone else ""),
        ]
        if self.frames_smoke:
            lines.append(f"smoke: {self.frames_smoke} frame(s) flagged (isolated echoes or no return)")
        if self.thermal_latency_s is not None:
            sigma = self.thermal_latency_sigma_s
            lines.insert(
                1,
                f"thermal latency: {self.thermal_latency_s * 1e3:.1f} ms"
                + (f" ± {sigma * 1e3:.1f} ms (estimated)" if sigma is not None else "")
                + ": each frame fused with the scan turned to its exposure instant",
            )
        if self.skipped:
            lines.append(f"skipped ({len(self.skipped)}): " + "; ".join(self.skipped[:5]))
            if len(self.skipped) > 5:
                lines.append(f"  ... and {len(self.skipped) - 5} more")
        return "\n".join(lines)


def _scans_ahead(it: Iterator[LaserScan]) -> Iterator[LaserScan | None]:
    yield from it
    while True:
        yield None


def _camera_from_bag(rec: Recording, thermal_topic: str, camera_info_topic: str | None) -> CameraModel:
    info = camera_info_topic or thermal_topic.rsplit("/", 1)[0] + "/camera_info"
    if info not in rec.topics():
        raise InputError(
            f"no --camera file given and the bag has no {info} topic; pass --camera thermal.yaml"
        )
    camera = rec.camera_info(info)
    if camera is None:
        raise InputError(f"{info} has no messages; pass --camera thermal.yaml")
    return camera


@dataclass(eq=False)
class _Pair:
    """A paired frame waiting to be finished: its scans as the pipeline fuses them, its preparation."""

    frame: ThermalFrame
    scan: LaserScan
    context: list[LaserScan]
    prep: PreparedFrame | None = None
    with_worker: bool = False


class FusionRun:
    """The iterator :func:`fuse` returns: one :class:`FusionResult` per fused frame, in frame order.

    Each result carries its thermal frame (``result.frame``) for sinks that draw on it. :attr:`summary`
    counts frames, scans, persons and tracks as the run goes; :attr:`pipeline` is the
    :class:`FusionPipeline` (its blind zone, its tracker). Iterate once; :meth:`close` ends a run that is
    not iterated to its end (it also ends when the run is garbage collected).

    With a frame worker (``workers``, :mod:`lasertherm.api.frame_worker`) paired frames are prepared in a
    second process too (the frames' persons and surfaces; the tracks' part stays here, in frame order);
    the results are the same.
    """

    def __init__(
        self,
        recording: Recording,
        camera: CameraModel,
        T_camera_laser: RigidTransform,
        config: FusionConfig,
        scan_topic: str,
        thermal_topic: str,
        thermal_encoding: ThermalEncoding | None,
        progress: bool,
        thermal_latency_s: float | None = None,
        workers: int | None = None,
    ) -> None:
        self.recording = recording
        self.thermal_latency_s = thermal_latency_s
        self.config = config
        self.scan_topic = scan_topic
        self.thermal_topic = thermal_topic
        self.pipeline = FusionPipeline(camera, T_camera_laser, config)
        self._camera = camera
        self.summary = FuseSummary(blind_zone_m=self.pipeline.blind_zone_m)
        self._tracks: set[int] = set()
        self._first_stamp: int | None = None
        self._last_stamp = 0
        self._t0 = time.perf_counter()
        self._workers = workers
        self._worker: FrameWorker | None = None
        self._want_worker = False  # a worker is to be started at the first pair
        self._pairs: deque[_Pair] = deque()  # paired frames not finished yet (with a worker: AHEAD)
        self._it = self._run(thermal_encoding, progress)

    def __iter__(self) -> Iterator[FusionResult]:
        return self

    def __next__(self) -> FusionResult:
        return next(self._it)

    def close(self) -> None:
        """End the run here (its readers closed, its frame worker stopped); idempotent."""
        self._it.close()
        self._stop_worker()

    def _stop_worker(self) -> None:
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def _run(
        self, thermal_encoding: ThermalEncoding | None, progress: bool
    ) -> Generator[FusionResult, None, None]:
        n_frames = self.recording.message_count(self.thermal_topic) or None  # 0: an index that does not tell
        cv_threads = None
        self._want_worker = want_worker(self._workers, n_frames)
        if self._want_worker:
            # the second core is the worker's: OpenCV's pool here would only compete with it (its calls on
            # these small images gain nothing from threads); put back after the pass
            cv_threads = cv2.getNumThreads()
            cv2.setNumThreads(1)
        try:
            yield from self._pass(thermal_encoding, progress)
        finally:
            self._stop_worker()
            if cv_threads is not None:
                cv2.setNumThreads(cv_threads)

    def _pass(self, thermal_encoding: ThermalEncoding | None, progress: bool) -> Iterator[FusionResult]:
        cfg, summary, rec = self.config, self.summary, self.recording
        tol_ns = round(cfg.tolerance_ms * 1e6)
        # the one pairing rule; with a thermal latency at the exposure instant, the scan turned to it
        # the frame's other scans come with each pair (the same in the ROS 1 node, whatever the arrival order)
        pairer = make_pairer(
            tol_ns,
            self.thermal_latency_s,
            widen=cfg.widen_tolerance,
            context_ns=round(cfg.surface.context_ms * 1e6),
        )
        scans = _scans_ahead(rec.scans(self.scan_topic))
        pending = next(scans)
        stamps = StampCheck()
        # with a worker, mono16 frames are decoded there (deferred: here only if it does not)
        deferred = self._want_worker
        for frame in rec.thermal(
            self.thermal_topic, thermal_encoding, progress=progress, camera=self._camera, deferred=deferred
        ):
            summary.frames_read += 1
            if summary.frames_read == 1:
                warn_implausible_temperatures(frame.temperature_c)
            stamps.see_frame(frame.stamp_ns)
            # Scans up to one beyond the frame's tolerance window: that one decides the frame.
            while pending is not None and pending.stamp_ns <= frame.stamp_ns + tol_ns:
                stamps.see_scan(pending.stamp_ns)
                self.pipeline.observe_scan(pending)  # the frame's other scans (ranges in smoke)
                yield from self._fuse(pairer.add_scan(pending))
                summary.scans_read += 1
                pending = next(scans)
            yield from self._fuse(pairer.add_frame(frame))
        # the scans left after the last frame decide the last frames; the rest count too
        while pending is not None:
            stamps.see_scan(pending.stamp_ns)
            self.pipeline.observe_scan(pending)
            yield from self._fuse(pairer.add_scan(pending))
            summary.scans_read += 1
            pending = next(scans)
        yield from self._fuse(pairer.flush())
        yield from self._finish_pairs(keep=0)
        summary.skipped = list(rec.skipped)
        self._finish()
        stamps.check(summary.frames_fused, self.scan_topic, self.thermal_topic, cfg.tolerance_ms)

    def _fuse(self, events: list[Paired[LaserScan, ThermalFrame] | TimeJump]) -> Iterator[FusionResult]:
        """Take the pairs the pairer decided (a time jump resets the tracks, with a warning) and finish those
        beyond the last :data:`~lasertherm.api.frame_worker.AHEAD` (with a worker; without one, each at
        once)."""
        for ev in events:
            if isinstance(ev, TimeJump):
                yield from self._finish_pairs(keep=0)
                warnings.warn(ev.message(), LaserthermWarning, stacklevel=3)
                self.pipeline.reset()
                continue
            if ev.scan is None:
                self.summary.frames_unpaired += 1
                continue
            scan, context = self.pipeline.frame_scans(ev.scan, ev.context)
            job = _Pair(ev.frame, scan, context)
            self._pairs.append(job)
            if self._want_worker:
                self._start_worker(job)
            self._feed_worker()
            yield from self._finish_pairs(keep=AHEAD if self._worker is not None else 0)

    def _start_worker(self, first: _Pair) -> None:
        """Prepare the first pair here, then start the worker: the fork inherits the pipeline's tables
        made for this camera and scanner on the way (the beams' candidates, the pixels' rays: ≈ 40 ms),
        which it would otherwise make again while this process makes them."""
        self._want_worker = False
        self._prepare_here(first)
        self._worker = FrameWorker(self.pipeline, (self._camera.height, self._camera.width))

    def _feed_worker(self) -> None:
        """Hand the newest pair not prepared yet to the worker if it is free (the oldest are prepared
        here)."""
        w = self._worker
        if w is None or not w.free:
            return
        for job in reversed(self._pairs):
            if job.prep is None and not job.with_worker:
                job.with_worker = w.submit(job.frame, job.scan, job.context)
                return

    def _prepare_here(self, job: _Pair) -> None:
        job.prep = self.pipeline.prepare(job.scan, job.frame, job.context, canonical=True)

    def _finish_pairs(self, keep: int) -> Iterator[FusionResult]:
        """Finish the oldest pairs until ``keep`` are left, in their order: each prepared by the worker if it
        has it back, else here. While the worker still makes the oldest, this process prepares a later pair
        that is not the worker's, or (with none, and fewer than :data:`~lasertherm.api.frame_worker.MAX_AHEAD`
        pairs kept, ``keep`` > 0) returns to read the next pair."""
        w = self._worker
        while len(self._pairs) > keep:
            head = self._pairs[0]
            if head.prep is None and head.with_worker and w is not None:
                if not w.ready(head.frame):
                    later = next((j for j in self._pairs if j.prep is None and not j.with_worker), None)
                    if later is not None:
                        self._prepare_here(later)  # work here while the worker makes the head
                        self._feed_worker()
                        continue
                    if keep > 0 and len(self._pairs) < MAX_AHEAD:
                        return  # the next pair is work for this process
                head.prep = w.take(head.frame)
                self.summary.worker_frames += head.prep is not None
            if head.prep is None:
                self._prepare_here(head)
            self._pairs.popleft()
            assert head.prep is not None  # prepared above
            res = self.pipeline.finish(head.prep)
            res.frame = head.frame  # res.scan: the scan as fused (its angles in the image's branch)
            self.summary.frames_fused += 1
            self._count(res)
            self._feed_worker()
            yield res

    def _count(self, res: FusionResult) -> None:
        s = self.summary
        self._first_stamp = res.stamp_ns if self._first_stamp is None else self._first_stamp
        self._last_stamp = res.stamp_ns
        s.frames_smoke += res.smoke_detected
        if res.persons:
            s.frames_with_person += 1
            self._tracks.update(p.track_id for p in res.persons)
            ranged = [p.range_m for p in res.persons if p.range_m is not None]
            s.frames_person_no_range += not ranged
            near = min(ranged, default=np.inf)
            if np.isfinite(near) and not (s.nearest_range_m <= near):
                s.nearest_range_m = near
            s.persons_in_blind_zone += sum(p.in_blind_zone for p in res.persons)
        self._finish()

    def _finish(self) -> None:
        s = self.summary
        s.track_ids = sorted(self._tracks)
        s.wall_s = time.perf_counter() - self._t0
        s.bag_s = 0.0 if self._first_stamp is None else (self._last_stamp - self._first_stamp) * 1e-9


def fuse(
    recording: str | os.PathLike[str] | Recording,
    camera: CameraModel | None,
    T_camera_laser: RigidTransform,
    config: FusionConfig | None = None,
    *,
    scan_topic: str = "/scan",
    thermal_topic: str = "/thermal/image_raw",
    camera_info_topic: str | None = None,
    thermal_encoding: ThermalEncoding | None = None,
    progress: bool = False,
    thermal_latency: float | str | None = None,
    auto_latency_s: float = 10.0,
    workers: int | None = None,
) -> FusionRun:
    """Fuse a recording frame by frame (module docstring); iterate the result for the FusionResults.

    Args:
        recording: a :class:`Recording` or the path of any bag kind.
        camera: the thermal camera; ``None``: the bag's CameraInfo (``camera_info_topic``, default the
            thermal topic's ``camera_info`` sibling).
        T_camera_laser: extrinsics, ``p_camera = T_camera_laser @ p_laser``.
        config: thresholds (:class:`lasertherm.fusion.FusionConfig`; default its defaults).
        scan_topic, thermal_topic: the topics (``sensor_msgs/LaserScan``, ``sensor_msgs/Image``).
        thermal_encoding: raw ``mono16`` -> °C (default Optris).
        progress: a progress bar over the thermal frames on stderr.
        thermal_latency: the camera's delay, seconds (frames exposed that long before their stamps), or
            ``"auto"`` (estimated on the first ``auto_latency_s`` seconds, :mod:`lasertherm.api.latency`):
            each frame is paired with the scan nearest to its exposure instant and that scan is turned to
            the instant (:mod:`lasertherm.fusion.exposure`); results are stamped with the exposure instant.
            None: pairing by the stamps as they are.
        workers: processes beside this one that prepare the next frame while this one is fused
            (:mod:`lasertherm.api.frame_worker`; the results are the same): 0 none, 1 one, None (default)
            one when two cores are usable and the recording has at least
            :data:`~lasertherm.api.frame_worker.MIN_FRAMES` thermal frames.
    Raises:
        BagError / InputError: a missing topic, no camera, (while iterating) no frame paired with a scan.
        LatencyUnobservableError: ``"auto"`` on a recording that cannot tell the delay.
    """
    rec = open_recording(recording)
    rec.require(thermal_topic, IMAGE_TYPES)
    rec.require(scan_topic, SCAN_TYPES)
    if camera is None:
        camera = _camera_from_bag(rec, thermal_topic, camera_info_topic)
    sigma = None
    if thermal_latency == "auto":
        from lasertherm.api.latency import time_offset_bag

        est = time_offset_bag(
            rec.path,
            camera,
            T_camera_laser,
            scan_topic=scan_topic,
            thermal_topic=thermal_topic,
            thermal_encoding=thermal_encoding,
            max_seconds=auto_latency_s,
        )
        thermal_latency, sigma = est.thermal_latency_s, est.sigma_s
    if isinstance(thermal_latency, str):
        raise InputError(f"thermal latency must be seconds or 'auto', not {thermal_latency!r}")
    run = FusionRun(
        rec,
        camera,
        T_camera_laser,
        config or FusionConfig(),
        scan_topic,
        thermal_topic,
        thermal_encoding,
        progress,
        thermal_latency,
        workers,
    )
    run.summary.thermal_latency_s, run.summary.thermal_latency_sigma_s = thermal_latency, sigma
    return run


def fuse_to_files(
    recording: str | os.PathLike[str] | Recording,
    camera: CameraModel | None,
    T_camera_laser: RigidTransform,
    output: str | os.PathLike[str],
    *,
    config: FusionConfig | None = None,
    scan_topic: str = "/scan",
    thermal_topic: str = "/thermal/image_raw",
    camera_info_topic: str | None = None,
    thermal_encoding: ThermalEncoding | None = None,
    overlay_dir: str | os.PathLike[str] | None = None,
    mcap_path: str | os.PathLike[str] | None = None,
    progress: bool = False,
    sinks: Sequence[FusionSink] = (),
    thermal_latency: float | str | None = None,
    live: Any = None,
    laser_height_m: float | None = None,
    frame_names: tuple[str | None, str | None] = (None, None),
    default_frame_names: tuple[str | None, str | None] = (None, None),
    workers: int | None = None,
) -> FuseSummary:
    """``lasertherm fuse``: :func:`fuse` into a JSONL file and, if asked, overlay PNGs and an MCAP file.

    Every file is complete or absent: when the run fails (no pairing, a damaged stream, Ctrl-C) what was
    written is removed. ``sinks``: further sinks fed with every result (closed or aborted with the others).
    ``live``: a :class:`lasertherm.ros.live.LiveView` served the same channels as the MCAP file;
    ``laser_height_m``, ``frame_names``, ``default_frame_names``: see :class:`McapSink`; ``workers``: see
    :func:`fuse`.
    Returns the run's :class:`FuseSummary` (``outputs``: the files written).
    """
    run = fuse(
        recording,
        camera,
        T_camera_laser,
        config,
        scan_topic=scan_topic,
        thermal_topic=thermal_topic,
        camera_info_topic=camera_info_topic,
        thermal_encoding=thermal_encoding,
        progress=progress,
        thermal_latency=thermal_latency,
        workers=workers,
    )
    outputs = OutputSet()  # every file of the run, staged, committed together after the last frame
    out_file = outputs.file(output, "w")  # an output that is not writable is refused before any work
    try:  # a sink that cannot be made: nothing staged stays behind
        overlay_folder = outputs.folder(overlay_dir) if overlay_dir else None
        mcap = (
            McapSink(
                outputs.path(mcap_path) if mcap_path else None,
                T_camera_laser,
                camera=run.pipeline.camera,
                live=live,
                laser_height_m=laser_height_m,
                frame_names=frame_names,
                default_frame_names=default_frame_names,
            )
            if mcap_path or live is not None
            else None
        )
    except BaseException:
        run.close()
        outputs.abort()
        raise
    overlays = OverlaySink(overlay_dir, folder=overlay_folder) if overlay_dir else None
    drawn: list[McapSink | OverlaySink] = [s for s in (overlays, mcap) if s is not None]
    opened: list[FusionSink] = [*drawn, *sinks]
    try:
        jsonl = JsonlSink(output, fh=out_file)
        opened.insert(0, jsonl)
        for res in run:
            jsonl.write(res)
            if drawn:
                img = overlay_image(res)
                for d in drawn:
                    d.write(res, img)
            for s in sinks:
                s.write(res)
        for s in opened:
            s.close()
        outputs.commit()
    except BaseException:
        run.close()
        for s in opened:
            with contextlib.suppress(Exception):
                s.abort()
        outputs.abort()
        raise
    summary = run.summary
    summary.outputs = (
        [str(output)] + ([str(overlay_dir)] if overlay_dir else []) + ([str(mcap_path)] if mcap_path else [])
    )
    return summary
