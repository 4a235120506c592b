"""The per-frame fusion pipeline: beams -> temperatures -> the paper's hottest target and tracked persons.

``FusionPipeline(camera, T_camera_laser, config).process(scan, frame)`` is a pure per-frame call apart from
the person tracker it keeps between calls; it imports no IO and no ROS, so the CLI (``lasertherm fuse``) and
the ROS 1 node use the same code.

A person nearer than the near-field blind zone (:mod:`lasertherm.fusion.blind_zone`, whose functions are
re-exported here) is flagged ``in_blind_zone``.

Why this module is long: it is the orchestrator of the person rules (image regions, their surfaces, the
checks over scans and frames, the split of a region into persons), which share the frame's state (its scan,
context, pixels and smoke rule); the rules themselves live in their own modules (surface, legs,
frame_history, blind_zone, body_regions, echo_pixels), and only their calls and that state are here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property, partial
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.fusion.blind_zone import (
    BlindZone,
    blind_zone_range,
    blind_zone_ranges,
    coast_into_blind_zone,
    optical_axis_bearing,
)
from lasertherm.fusion.body_regions import merge_twins, on_a_region, wide_candidates
from lasertherm.fusion.config import FusionConfig, SurfaceConfig
from lasertherm.fusion.echo_pixels import ScanPixels
from lasertherm.fusion.end_of_travel import end_of_travel
from lasertherm.fusion.frame_history import ranges_over_frames, remember_frame
from lasertherm.fusion.held_range import hold_ranges
from lasertherm.fusion.hottest import HottestTarget, hottest_target
from lasertherm.fusion.legs import TIE_M, legs_of
from lasertherm.fusion.persons import (
    ClusterVerdict,
    PersonDetection,
    nearest_point,
)
from lasertherm.fusion.projection import BeamProjector, ProjectedBeams, sample_bilinear
from lasertherm.fusion.repeated_scan import ScanRanges, reuse_ranges
from lasertherm.fusion.scan_angles import canonical_scan
from lasertherm.fusion.stats import median
from lasertherm.fusion.surface import (
    Surface,
    extend_run,
    inliers,
    link_tol_rel,
    smoke_fraction,
    solid_surfaces,
    window_indices,
)
from lasertherm.fusion.thermal_persons import (
    ThermalBlob,
    ThermalPersonDetector,
    ThermalPersons,
)
from lasertherm.fusion.tracking import PersonTracker, Track
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "FusionPipeline",
    "FusionResult",
    "PreparedFrame",
    "blind_zone_range",
    "blind_zone_ranges",
    "optical_axis_bearing",
]


@dataclass
class FusionResult:
    """The fusion of one scan with one thermal frame.

    Attributes:
        stamp_ns: the scan's header stamp.
        persons: detected persons sorted by range (with track IDs).
        hottest: the paper's hottest target, or ``None`` if no beam is in view.
        beams: the in-view beams with their temperatures.
        blind_zone_m: the blind-zone range along the optical axis, metres.
        frame_stamp_ns: the thermal frame's stamp.
        verdicts: why each warm cluster was or was not a person.
        frame: the thermal frame fused (set by :func:`lasertherm.fuse`, for sinks that draw on it).
        smoke_fraction: share of the in-view beams that look like smoke (:func:`.surface.smoke_fraction`).
        smoke_detected: ``smoke_fraction`` at or above ``FusionConfig.smoke_threshold``.
        thermal_persons: the persons found in the thermal image (before ranges).
        scan: the scan as fused (its angles in the image's branch, :mod:`.scan_angles`), for sinks.
    """

    stamp_ns: int
    persons: list[PersonDetection]
    hottest: HottestTarget | None
    beams: ProjectedBeams
    blind_zone_m: float
    frame_stamp_ns: int = 0
    verdicts: list[ClusterVerdict] = field(default_factory=list)
    frame: ThermalFrame | None = field(default=None, repr=False)
    smoke_fraction: float = 0.0
    smoke_detected: bool = False
    thermal_persons: ThermalPersons | None = None
    scan: LaserScan | None = field(default=None, repr=False)

    def to_json_dict(self) -> dict[str, Any]:
        """The JSONL record of ``lasertherm fuse`` (docs/fusion.md: persons with ``range_m`` or null)."""
        return {
            "stamp": self.stamp_ns / 1e9,
            "frame_stamp": self.frame_stamp_ns / 1e9,
            "persons": [p.to_json_dict() for p in self.persons],
            "hottest": None if self.hottest is None else self.hottest.to_json_dict(),
            "smoke": {"fraction": round(self.smoke_fraction, 3), "detected": bool(self.smoke_detected)},
        }

    def to_dict(self) -> dict[str, Any]:
        """The result as plain data: the JSONL record of :meth:`to_json_dict`."""
        return self.to_json_dict()


@dataclass
class PreparedFrame:
    """What :meth:`FusionPipeline.prepare` made of a scan and its frame, for :meth:`FusionPipeline.finish`.

    Attributes:
        scan: the scan with its angles in the image's branch; context: the frame's other scans (so).
        frame_stamp_ns: the thermal frame's stamp.
        beams: the scan's in-view beams with their temperatures.
        smoke_fraction: :func:`.surface.smoke_fraction` of the beams.
        hottest: the paper's hottest target (or None).
        found: the thermal image's persons.
        of_blobs: per image region of ``found`` (its :class:`ThermalBlob`), the person(s) in it, each with
            the solid surface that may give its range (or None): no ranges set yet.
        pixels: the scan's beams' pixels as looked up so far (None: made again when needed).
    """

    scan: LaserScan
    context: list[LaserScan]
    frame_stamp_ns: int
    beams: ProjectedBeams
    smoke_fraction: float
    hottest: HottestTarget | None
    found: ThermalPersons
    of_blobs: list[tuple[ThermalBlob, list[tuple[PersonDetection, Surface | None]]]]
    pixels: ScanPixels | None = field(default=None, repr=False)


class FusionPipeline:
    """Fuses scans with thermal frames (module docstring). Keeps only the person tracks between calls.

    Args:
        camera: the thermal camera model (size must match the frames).
        T_camera_laser: extrinsics, ``p_camera = T_camera_laser @ p_laser``.
        config: thresholds; default :class:`FusionConfig`.
    """

    def __init__(
        self, camera: CameraModel, T_camera_laser: RigidTransform, config: FusionConfig | None = None
    ) -> None:
        self.camera = camera
        self.T_camera_laser = T_camera_laser
        self.config = config or FusionConfig()
        self.projector = BeamProjector(camera, T_camera_laser)
        self.tracker = PersonTracker(
            self.config.track_gate_m, self.config.track_max_speed_mps, self.config.track_max_age_s
        )
        self.blind_zone = BlindZone(camera, T_camera_laser)
        self.blind_zone_m = self.blind_zone.along_axis_m
        self._recent: list[LaserScan] = []
        self._context: list[LaserScan] = []
        self._gathered = False  # did the last _candidates gather the frame's other scans
        # the bearings the camera sees (the half-plane around its axis): a scan must cover them unwrapped
        z_laser = np.asarray(T_camera_laser.R, dtype=np.float64)[2]  # the optical axis in the laser frame
        axis = float(np.arctan2(z_laser[1], z_laser[0]))
        self._view_rad = (max(axis - np.pi / 2, -np.pi), min(axis + np.pi / 2, np.pi))
        self._canonical: dict[int, tuple[LaserScan, LaserScan]] = {}  # id -> (scan as given, canonical)
        self._scan: LaserScan | None = None  # this frame's scan and its beams' pixels (made on first use)
        self._pixels: ScanPixels | None = None
        self._sc = self.config.surface  # this frame's surface rule (smoky frames: every surface checked)
        self._smoky_surface = replace(self.config.surface, check_all=True)
        self._scan_ranges = ScanRanges()  # the last new scan's ranged persons (:mod:`.repeated_scan`)
        self.thermal_detector = ThermalPersonDetector(
            camera, T_camera_laser, self.config.band_c, self.config.rim_px, self.config.thermal
        )

    def reset(self) -> None:
        """Forget the person tracks and the recent scans (time went backwards: a looped bag, a restarted
        simulation)."""
        self.tracker.reset()
        self._recent = []
        self._scan_ranges = ScanRanges()

    def _canonical_scan(self, scan: LaserScan) -> LaserScan:
        """``scan`` with its angles in the image's branch (:func:`.scan_angles.canonical_scan`); the same
        object for the same scan (the frame's scan and its other scans are told apart by identity)."""
        got = self._canonical.get(id(scan))
        if got is not None and got[0] is scan:
            return got[1]
        canon = canonical_scan(scan, self._view_rad)
        if canon is not scan:
            if len(self._canonical) >= 64:
                self._canonical.pop(next(iter(self._canonical)))
            self._canonical[id(scan)] = (scan, canon)
        return canon

    def blind_zone_at(self, bearing_rad: float) -> float:
        """Blind-zone range at a bearing (:meth:`.blind_zone.BlindZone.at`)."""
        return self.blind_zone.at(bearing_rad)

    def observe_scan(self, scan: LaserScan) -> None:
        """Remember a scan of the stream (every scan, paired or not): :meth:`process` uses the scans within
        ``surface.context_ms`` of the paired one as the other scans of the frame (smoke, module
        :mod:`.surface`). Keeps the last 0.5 s."""
        scan = self._canonical_scan(scan)
        self._recent.append(scan)
        while self._recent and scan.stamp_ns - self._recent[0].stamp_ns > 500_000_000:
            self._recent.pop(0)
        if self._recent and scan.stamp_ns < self._recent[0].stamp_ns:
            self._recent = [scan]

    def process(
        self,
        scan: LaserScan,
        frame: ThermalFrame | npt.NDArray[np.float32],
        context: Sequence[LaserScan] | None = None,
        thermal_persons: ThermalPersons | None = None,
    ) -> FusionResult:
        """Fuse one scan with one thermal frame (``ThermalFrame`` or an (H, W) °C array).

        ``context``: the other scans of the frame (default: those given to :meth:`observe_scan` within
        ``surface.context_ms`` of ``scan``); a person's range may gather the echoes of all of them.
        ``thermal_persons``: ``self.thermal_detector.detect`` of this frame if it was made already (it
        depends on the frame alone); default: made here.

        The same as ``finish(prepare(scan, frame, context, thermal_persons))``: :meth:`prepare` is what
        depends on the scan, its frame and the frame's other scans alone (another process may make it ahead,
        :mod:`lasertherm.api.frame_worker`), :meth:`finish` what depends on the person tracks."""
        return self.finish(self.prepare(scan, frame, context, thermal_persons))

    def frame_scans(
        self, scan: LaserScan, context: Sequence[LaserScan] | None = None
    ) -> tuple[LaserScan, list[LaserScan]]:
        """``scan`` with its angles in the image's branch and the frame's other scans (``context``, default:
        those given to :meth:`observe_scan`) within ``surface.context_ms`` of it, as :meth:`prepare` fuses
        them (the same objects for the same scans)."""
        half = round(self.config.surface.context_ms * 1e6)
        scan = self._canonical_scan(scan)
        pool = self._recent if context is None else [self._canonical_scan(c) for c in context]
        return scan, [c for c in pool if c is not scan and abs(c.stamp_ns - scan.stamp_ns) <= half]

    def prepare(
        self,
        scan: LaserScan,
        frame: ThermalFrame | npt.NDArray[np.float32],
        context: Sequence[LaserScan] | None = None,
        thermal_persons: ThermalPersons | None = None,
        canonical: bool = False,
    ) -> PreparedFrame:
        """The part of :meth:`process` that depends on the scan, the frame and the frame's other scans alone
        (never on the tracks, which it leaves as they are): the beams in view and their temperatures, the
        smoke fraction, the paper's hottest target, the image's persons and each region's persons with the
        surface that may give each its range. ``canonical``: ``scan`` and ``context`` are
        :meth:`frame_scans`'s already (another process's copy of this pipeline gets them so)."""
        if canonical:
            self._context = list(context or ())
        else:
            scan, self._context = self.frame_scans(scan, context)
        if isinstance(frame, ThermalFrame):
            temps, frame_stamp = frame.temperature_c, frame.stamp_ns
        else:
            temps, frame_stamp = np.asarray(frame, dtype=np.float32), scan.stamp_ns
        beams = self.projector.project(scan, temps)
        self._scan, self._pixels = scan, None
        cfg = self.config
        frac = smoke_fraction(scan, beams.index, cfg.surface)
        # in a smoky frame every surface must pass the smoke checks, also a strongly supported one (a dense
        # pile-up of smoke echoes can cover a far person's few beams)
        self._sc = cfg.surface if frac < cfg.smoke_threshold else self._smoky_surface
        hottest = hottest_target(beams, cfg.hottest_window_c, scan, cfg.surface)
        found = self.thermal_detector.detect(temps) if thermal_persons is None else thermal_persons
        of_blobs = [(blob, self._persons_of_blob(scan, beams, found, blob)) for blob in found.blobs]
        return PreparedFrame(
            scan, self._context, frame_stamp, beams, frac, hottest, found, of_blobs, self._pixels
        )

    def finish(self, prep: PreparedFrame) -> FusionResult:
        """The fusion of a :meth:`prepare`'d frame: the persons' ranges as the tracks judge them, the tracks
        updated (the part of :meth:`process` that depends on the frames before). ``prep`` must be this
        pipeline's (or a copy's) for the next frame: frames are finished in their order."""
        scan, beams, found, of_blobs = prep.scan, prep.beams, prep.found, prep.of_blobs
        self._scan, self._pixels, self._context = scan, prep.pixels, list(prep.context)
        cfg = self.config
        frac = prep.smoke_fraction
        self._sc = cfg.surface if frac < cfg.smoke_threshold else self._smoky_surface
        persons = _drop_duplicates([ps for _, of in of_blobs for ps in of])
        if self._scan_ranges.is_repeat(scan.stamp_ns):
            return self._finish_repeat(prep, [p for p, _ in persons], persons)
        # strongly supported surfaces are ranges at once; weaker ones (smoke) only if consistent over frames;
        # in a smoky frame a strong one too must not jump from the track's last range (a dense pile-up of
        # smoke echoes in front of the body, sheet-like over a few beams, can be as well supported as a body)
        weak: list[tuple[PersonDetection, Surface]] = []
        for p, surf in persons:
            if surf is not None and surf.support >= self._sc.strong_support and not self._sc.check_all:
                self._set_range(scan, p, surf)
            elif surf is not None:
                weak.append((p, surf))
        dets = [p for p, _ in persons]
        cands = [None if s is None or p.centroid_laser is not None else s.range_m for p, s in persons]
        self.tracker.update(scan.stamp_ns, dets, cands)
        for p, surf in weak:
            tr = self.tracker.track_of(p)
            strong = surf.support >= self._sc.strong_support
            if (strong and not self._jumps(tr, surf, scan.stamp_ns)) or (
                not strong and self._consistent_over_frames(tr, surf, scan.stamp_ns)
            ):
                self._set_range(scan, p, surf)
                if tr is not None:
                    tr.centroid_laser = np.asarray(p.centroid_laser, dtype=np.float64)
                    tr.has_range, tr.ranged_ns = True, scan.stamp_ns
        ranges_over_frames(self, scan, beams, found, [p for p, _ in persons], of_blobs)
        for p, surf in persons:
            tr = self.tracker.track_of(p)
            if tr is not None and surf is not None:
                tr.candidate_m, tr.candidate_ns = surf.range_m, scan.stamp_ns
            if tr is not None and p.range_m is not None:
                tr.range_m, tr.range_ns = p.range_m, scan.stamp_ns
        hold_ranges(self, scan, found, of_blobs)  # after the tracks' ranges: a held range is never held again
        remember_frame(self, scan, [p for p, _ in persons])
        if cfg.coast_blind_zone and not self._sc.check_all:
            # not in a smoky frame: smoke echoes next to the rig look like a body walking into the blind zone
            dets += coast_into_blind_zone(scan, dets, self.tracker, cfg, self.blind_zone)
        self._scan_ranges = ScanRanges.of(scan.stamp_ns, dets)
        return self._result(prep, dets)

    def _result(self, prep: PreparedFrame, dets: list[PersonDetection]) -> FusionResult:
        frac = prep.smoke_fraction
        dets.sort(key=PersonDetection.sort_key)
        return FusionResult(
            prep.scan.stamp_ns,
            dets,
            prep.hottest,
            prep.beams,
            self.blind_zone_m,
            prep.frame_stamp_ns,
            smoke_fraction=frac,
            smoke_detected=frac >= self.config.smoke_threshold,
            thermal_persons=prep.found,
            scan=prep.scan,
        )

    def _finish_repeat(
        self,
        prep: PreparedFrame,
        dets: list[PersonDetection],
        persons: list[tuple[PersonDetection, Surface | None]],
    ) -> FusionResult:
        """:meth:`finish` for a frame paired with the scan of the frame before (:mod:`.repeated_scan`): its
        persons tracked at the scan's stamp; a strongly supported surface in a clear frame is a range at once
        (as in :meth:`finish`), any other person gets its track's range from that scan if it had one;
        nothing added to the frame history or the tracks' histories."""
        scan = prep.scan
        for p, surf in persons:  # a range of its own needs no earlier frame (finish's first step)
            if surf is not None and surf.support >= self._sc.strong_support and not self._sc.check_all:
                self._set_range(scan, p, surf)
        cands = [None if s is None or p.centroid_laser is not None else s.range_m for p, s in persons]
        self.tracker.update(scan.stamp_ns, dets, cands)
        for p in reuse_ranges([p for p in dets if p.range_m is None], self._scan_ranges):
            tr = self.tracker.track_of(p)
            if tr is not None and p.centroid_laser is not None:
                tr.centroid_laser = np.array(p.centroid_laser, dtype=np.float64)
        if self.config.coast_blind_zone and not self._sc.check_all:
            dets += coast_into_blind_zone(scan, dets, self.tracker, self.config, self.blind_zone)
        return self._result(prep, dets)

    def _consistent_over_frames(self, tr: Track | None, surf: Surface, stamp_ns: int) -> bool:
        """May a weakly supported surface (smoke) give its person's range? Never a jump the body cannot make
        from the track's last range (``confirm_m + track_max_speed · Δt``, a pile-up of smoke echoes in
        front of the body); then a moderately supported one at once, or one that two of the frame's scans
        agree on (each with ≥ 2 of its ≥ ``agreeing_echoes`` echoes), a weaker one only if the track's
        candidate of the previous frame (≤ half ``track_max_age_s`` before) agrees the same way."""
        cfg = self.config
        sc = cfg.surface
        if self._jumps(tr, surf, stamp_ns):
            return False
        if surf.support >= sc.moderate_support and surf.index.size >= sc.moderate_beams:
            return True
        if surf.scans_agreeing >= 2 and surf.points_range_m.size >= sc.agreeing_echoes:
            return True  # consistent over the scans of the frame
        return (
            tr is not None
            and np.isfinite(tr.candidate_m)
            and self._agrees(surf, tr.candidate_m, tr.candidate_ns, stamp_ns, cfg.track_max_age_s / 2)
        )

    def _agrees(self, surf: Surface, r_m: float, at_ns: int, stamp_ns: int, max_age_s: float) -> bool:
        """Is the surface's range within ``confirm_m + track_max_speed · Δt`` of ``r_m`` (measured at
        ``at_ns``, at most ``max_age_s`` before)?"""
        cfg = self.config
        dt = (stamp_ns - at_ns) * 1e-9
        return (
            0 < dt <= max_age_s
            and abs(surf.range_m - r_m) <= cfg.surface.confirm_m + cfg.track_max_speed_mps * dt
        )

    def _jumps(self, tr: Track | None, surf: Surface, stamp_ns: int) -> bool:
        """Does the surface's range jump from the track's last range (at most ``track_max_age_s`` old) by more
        than the body can move (:meth:`_agrees`)?"""
        max_age = self.config.track_max_age_s
        return (
            tr is not None
            and np.isfinite(tr.range_m)
            and (stamp_ns - tr.range_ns) * 1e-9 <= max_age
            and not self._agrees(surf, tr.range_m, tr.range_ns, stamp_ns, max_age)
        )

    def _persons_of_blob(
        self, scan: LaserScan, beams: ProjectedBeams, found: ThermalPersons, blob: ThermalBlob
    ) -> list[tuple[PersonDetection, Surface | None]]:
        """The person(s) of one image region with the solid surface that may give each its range.

        A region may hold several persons who touch in the image (one behind the other at the same
        temperature; a standing person's legs on a person lying on the floor). After the first person's
        surface, each part of the region's extent beside it is another person if it holds a solid surface
        at another range (more than ``confirm_m`` away), or, without one, if the region's pixels there form
        a part at least ``max(2°, 0.3 ×`` the first person's width) wide (then without a range).
        """
        cfg = self.config
        surf, verdict = self._surface_in(scan, beams, found, blob, *blob.extent_rad)
        if verdict == "not a person":
            return []
        if surf is None and (
            verdict == "no surface" or blob.extent_rad[1] - blob.extent_rad[0] > np.radians(8.0)
        ):
            # a wide region: perhaps more than one person, a surface covering only a part of it
            surf, verdict = self._surface_in(scan, beams, found, blob, *blob.extent_rad, local=True)
        surf = legs_of(self, scan, found, blob, surf) or surf  # leg height: two legs, one body
        if surf is None:
            return [(self._blob_detection(blob, blob.extent_rad), None)]
        first = self._blob_detection(blob, blob.extent_rad)
        t_on = self._temperature_on(beams, found, blob, surf)
        if t_on is not None:
            first.temperature_c, first.n_core = t_on
        out: list[tuple[PersonDetection, Surface | None]] = [(first, surf)]
        a0, a1 = self._surface_extent(scan, surf)
        step = abs(scan.angle_increment)
        min_part = max(np.radians(2.0), 0.3 * (a1 - a0))
        lo, hi = blob.extent_rad
        parts = [(lo, a0 - 3 * step), (a1 + 3 * step, hi)]
        for plo, phi in parts:
            if phi - plo < min_part:
                continue
            other, _why = self._surface_in(scan, beams, found, blob, plo, phi)
            if other is not None and abs(other.range_m - surf.range_m) > cfg.surface.confirm_m:
                det = self._blob_detection(blob, self._surface_extent(scan, other))
                det.bearing_rad = other.bearing_rad
                t2 = self._temperature_on(beams, found, blob, other)
                if t2 is not None:
                    det.temperature_c, det.n_core = t2
                out.append((det, other))
                continue
            if other is not None:
                continue  # the same body's surface: part of the first person
            # without a surface the image alone splits off another person only beside a clearly seen first
            # surface, or where the part is as wide as the first person (a surface seen through smoke has
            # holes: the rest of its own body is no second person)
            part = self._pixel_part(found, blob, plo, phi)
            wide = part is not None and part[1][1] - part[1][0] >= max(min_part, a1 - a0)
            if (
                part is not None
                and (wide or surf.support >= self._sc.strong_support)
                and (part[1][1] - part[1][0] >= min_part)
                and (hi - lo) * surf.range_m > cfg.one_body_m  # the region is wider than one body there
            ):
                det = self._blob_detection(blob, part[1])
                det.bearing_rad, det.temperature_c = part[0], part[2]
                out.append((det, None))
        # the first person's extent: the region without the other persons' parts
        if len(out) > 1:
            first.bearing_extent_rad = (
                max(lo, a0 - 3 * step) if lo < a0 - min_part else lo,
                min(hi, a1 + 3 * step) if hi > a1 + min_part else hi,
            )
        return out

    def _pixel_part(
        self, found: ThermalPersons, blob: ThermalBlob, lo: float, hi: float
    ) -> tuple[float, tuple[float, float], float] | None:
        """(bearing, extent, median temperature) of the largest connected set of ``blob``'s pixels with an
        azimuth in ``[lo, hi]``, if it has at least three times the smallest person area."""
        u0, v0, u1, v1 = blob.bbox
        lab = found.region_box(blob.label, v0, v1, u0, u1)
        az = self.thermal_detector.azimuth[v0 : v1 + 1, u0 : u1 + 1]
        mask = (lab & (az >= lo) & (az <= hi)).astype(np.uint8)
        if np.count_nonzero(mask) < 3 * self.config.thermal.min_area_px:
            return None
        _n, cc, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[k, cv2.CC_STAT_AREA] < 3 * self.config.thermal.min_area_px:
            return None
        sel = cc == k
        a = az[sel]
        temps = (
            found.temperature_c[v0 : v1 + 1, u0 : u1 + 1][sel] if found.temperature_c is not None else None
        )
        t = median(temps) if temps is not None else blob.temperature_c
        return median(a), (float(np.min(a)), float(np.max(a))), t

    @staticmethod
    def _surface_extent(scan: LaserScan, surf: Surface) -> tuple[float, float]:
        a = scan.angle_min + scan.angle_increment * surf.index.astype(np.float64)
        return float(a.min()), float(a.max())

    def _blob_detection(self, blob: ThermalBlob, extent: tuple[float, float]) -> PersonDetection:
        return PersonDetection(
            range_m=None,
            bearing_rad=blob.bearing_rad,
            temperature_c=blob.temperature_c,
            width_m=None,
            centroid_laser=None,
            beam_first=-1,
            beam_last=-1,
            n_beams=0,
            n_core=0,
            raw_min_range_m=float("nan"),
            bearing_extent_rad=extent,
            range_source="none",
        )

    def _project(
        self, angle_rad: npt.NDArray[np.float64], range_m: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """Pixels of scan-plane points ``range (cos a, sin a, 0)`` and whether they are in the image."""
        p = np.stack(
            [range_m * np.cos(angle_rad), range_m * np.sin(angle_rad), np.zeros_like(range_m)], axis=1
        )
        uv, front = self.camera.project(self.T_camera_laser.apply(p))
        return uv, np.asarray(front & self.camera.in_image(uv), dtype=bool)

    def _on_person(self, found: ThermalPersons, blob: ThermalBlob, uv: FloatArray) -> npt.NDArray[np.bool_]:
        """(M,) True where pixels ``uv`` are the person's (:meth:`_on_person_of` of their parts)."""
        return self._on_person_of(self._person_pixels(found, blob, uv))

    @staticmethod
    def _on_person_of(parts: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
        """(M,) True where a set of pixels, given by their :meth:`_person_pixels`, are the person's: on its
        region, or — in front of a hot object, whose rim was cut out of the region and may have cut the body
        into several regions, when the set touches the rim — joined by the rim rule."""
        on = parts[:, 0]
        return np.asarray(on | parts[:, 2] if parts[:, 1].any() and not on.all() else on, dtype=bool)

    def _person_pixels(
        self,
        found: ThermalPersons,
        blob: ThermalBlob,
        uv: npt.NDArray[np.float64],
        temperatures: Callable[[], npt.NDArray[np.float32]] | None = None,
        shared: Callable[[str, Callable[[FloatArray], npt.NDArray[np.intp]]], npt.NDArray[np.intp]]
        | None = None,
    ) -> npt.NDArray[np.bool_]:
        """(M, 3) for :meth:`_on_person_of`, pixel by pixel: on the region; on a hot object's rim; an in-band
        pixel inside the region's box on the rim or on another person region (the body's other part).
        ``temperatures``: the bilinear temperatures at ``uv`` if they are known already; ``shared(name, fn)``:
        ``fn(uv)`` as computed once for every person (the look-ups that do not depend on the person)."""
        look = partial(_pixel_lookups, found)
        lk = look(uv) if shared is None else shared("lookups", look)
        v, u, rim, other = lk[:, 0], lk[:, 1], lk[:, 2] > 0, lk[:, 3] > 0
        parts = np.zeros((uv.shape[0], 3), dtype=bool)
        parts[:, 0] = found.contains_at(blob, v, u)
        parts[:, 1] = rim
        if np.any(rim) and found.temperature_c is not None:
            t = sample_bilinear(found.temperature_c, uv) if temperatures is None else temperatures()
            lo, hi = self.config.band_c
            u0, v0, u1, v1 = blob.bbox
            in_box = (uv[:, 0] >= u0 - 2) & (uv[:, 0] <= u1 + 2) & (uv[:, 1] >= v0 - 2) & (uv[:, 1] <= v1 + 2)
            parts[:, 2] = (rim | other) & in_box & (t >= lo - self.config.thermal.band_slack_c) & (t <= hi)
        return parts

    def _echoes_on_person(
        self, found: ThermalPersons, blob: ThermalBlob, surf: Surface, t: bool = False
    ) -> tuple[int, npt.NDArray[np.bool_], npt.NDArray[np.float32] | None]:
        """A surface's echoes and this person (:meth:`_on_person_of`), :meth:`.echo_pixels.ScanPixels.echoes`:
        how many are in the image, which of those are on the person, (``t``) their temperatures; the frame's
        scan's own beams are looked up in its pixels projected once per frame."""
        if self._pixels is None:
            assert self._scan is not None  # set by process() before any person is looked at
            self._pixels = ScanPixels(self._scan, self.projector.candidates(self._scan), self._project)
        parts, img = partial(self._person_pixels, found, blob), found.temperature_c
        return self._pixels.echoes(
            surf.angle_rad, surf.points_range_m, blob.label, parts, self._on_person_of, img, t
        )

    def _temperature_on(
        self, beams: ProjectedBeams, found: ThermalPersons, blob: ThermalBlob, surf: Surface
    ) -> tuple[float, int] | None:
        if found.temperature_c is None:
            return None
        n_in, _on, t_on = self._echoes_on_person(found, blob, surf, t=True)
        if n_in == 0 or t_on is None:
            return None
        lo, hi = self.config.band_c
        t_band = t_on[(t_on >= lo - self.config.thermal.band_slack_c) & (t_on <= hi)]
        return (median(t_band), int(t_band.size)) if t_band.size else None

    def _candidates(
        self, scan: LaserScan, lo: float, hi: float, local: bool, gather: bool = False
    ) -> tuple[list[Surface], Surface | None]:
        """The window's solid surfaces, most echoes first — in clear air the paired scan alone sees the body
        as one strong surface, the frame's other scans are gathered only when it does not (smoke) or
        ``gather`` says so — or, in a smoky frame without one, the echoes at the end of the beams' travel
        (:mod:`.end_of_travel`) as the only candidate, which is also returned second (it is not grown over
        the scan's beams)."""
        sc = self._sc
        lw = 2 * self.config.min_width_m if local else None
        cands = [] if gather else solid_surfaces(scan, lo, hi, sc, local_min_width_m=lw)
        self._gathered = bool(self._context) and (
            gather or not (cands and cands[0].support >= sc.strong_support)
        )
        if self._gathered:
            cands = solid_surfaces(scan, lo, hi, sc, local_min_width_m=lw, context=self._context)
        far = None if cands or local or not sc.check_all else end_of_travel(scan, lo, hi, sc, self._context)
        return (cands, None) if far is None else ([far], far)

    def _surface_in(
        self,
        scan: LaserScan,
        beams: ProjectedBeams,
        found: ThermalPersons,
        blob: ThermalBlob,
        lo: float,
        hi: float,
        local: bool = False,
    ) -> tuple[Surface | None, str]:
        """The solid surface of a person between bearings ``lo`` and ``hi`` (or None, and why); ``local``:
        a surface covering only a part of the window (:func:`.surface.solid_surface`)."""
        cfg = self.config
        sc = self._sc
        cands, far = self._candidates(scan, lo, hi, local)
        if not cands:
            return None, "no surface"
        # the surface's echoes must land on the person's pixels (a person lying below the scan plane has
        # the wall behind it in its extent, and the wall's beams land on the wall); echoes out of view are
        # allowed only in the blind zone. The largest surface that does is the person's.
        surf, why = self._persons_candidate(found, blob, lo, hi, local, cands)
        if surf is None and sc.check_all and not self._gathered and self._context:
            # a smoky frame whose paired scan alone holds a strong surface that is not the person's (a dense
            # pile-up sheet in front of the body, off its pixels or too narrow there): the body's echoes may
            # be in the frame's other scans, which that strong surface kept from being gathered
            cands, far = self._candidates(scan, lo, hi, local, gather=True)
            if cands:
                surf, why = self._persons_candidate(found, blob, lo, hi, local, cands)
        if surf is None:
            return None, why
        # the whole body: grow the main scan's part outward over linked beams (the window was shrunk at its
        # edges); in clear air that is the whole body, as one scan sees it
        win_all = window_indices(scan, lo, hi)
        n_win = win_all.size
        if (
            surf is not far
            and surf.main_index.size >= sc.min_beams
            and surf.main_index.size >= 0.8 * surf.index.size
        ):
            surf = _grown(scan, surf, max(3, n_win // 2), sc)
            rng, grown = surf.range_m, surf.main_index
        else:
            rng = surf.range_m
            grown = surf.main_index
        # the laser may veto the image (a warm patch on a wall, a warm pipe) only when it clearly sees the
        # object: a weakly supported surface in smoke may be a pile-up of echoes, which vetoes nothing
        strong = surf.support >= sc.strong_support and not local
        # a warm patch flush with a wall: the surface runs on through both edges of the warm region
        overshoot = n_win // 3
        w_lo, w_hi = (int(win_all[0]), int(win_all[-1])) if n_win else (0, 0)
        if grown.size and grown.min() < w_lo - overshoot and grown.max() > w_hi + overshoot:
            inside = (grown >= w_lo) & (grown <= w_hi)
            outside_r = scan.ranges[grown[~inside]]
            if median(outside_r) - rng < cfg.min_bump_m:
                return None, "not a person" if strong else "no surface"
        if local:
            return surf, "person"
        ext_width = (hi - lo) * rng
        if ext_width < cfg.min_width_m:
            return None, "not a person" if strong else "no surface"  # too narrow (a warm pipe)
        if ext_width > cfg.max_width_m:
            return None, "no surface"  # wider than one person: perhaps several (searched locally)
        return surf, "person"

    def _persons_candidate(
        self,
        found: ThermalPersons,
        blob: ThermalBlob,
        lo: float,
        hi: float,
        local: bool,
        cands: list[Surface],
    ) -> tuple[Surface | None, str]:
        """The first of ``cands`` (most echoes first) whose echoes land on the person's pixels (or, out of
        view, lie inside the blind zone), or None and why."""
        cfg = self.config
        sc = self._sc
        why = "surface not on the person"
        # a hot object's excluded rim may cut one body into regions (2 rim_px + 2 pixels, 1/fx rad each apart)
        wide = wide_candidates(
            found,
            blob,
            (lo, hi),
            cands,
            sc=sc,
            project=self._project,
            max_gap_rad=0.0 if local else (2 * cfg.rim_px + 2) / self.camera.fx,
        )
        if not local and len(wide) < len(cands) and self._cut_by_image_edge(blob):
            # the image's left or right edge cuts the region: the body goes on out of view, and its image
            # extent is no measure of its width there; the laser's run, grown past the edge, is
            ok = {id(c) for c in wide}
            wide = [c for c in cands if id(c) in ok or self._wide_past_edge(c, lo, hi)]
        for cand in wide:
            n_in, on, _t = self._echoes_on_person(found, blob, cand)
            if n_in >= min(sc.min_beams, max(3, cand.angle_rad.size // 2)):
                if 2 * np.count_nonzero(on) >= n_in:
                    return cand, "person"
            elif cand.range_m < self.blind_zone_at(cand.bearing_rad):
                return cand, "person"
            else:
                why = "surface out of view"
        return None, why

    @cached_property
    def _image_edges(self) -> tuple[float, float]:
        """Laser-frame bearings (rad) within 3 pixels of the image's right and left edges: the largest of its
        right column's pixels plus 3 px, the smallest of its left column's minus 3 px (the camera's rays)."""
        h, w = self.camera.height, self.camera.width
        vv = np.arange(h, dtype=np.float64)
        R = self.T_camera_laser.inverse().R
        az = []
        for u in (w - 1.0, 0.0):
            d = self.camera.unproject(np.stack([np.full(h, u), vv], axis=1)) @ R.T
            az.append(np.arctan2(d[:, 1], d[:, 0]))
        m = 3.0 / self.camera.fx
        return float(np.max(az[0])) + m, float(np.min(az[1])) - m

    def _cut_by_image_edge(self, blob: ThermalBlob) -> bool:
        """Does the image's left or right edge cut the region (its half-level pixels reach it)?"""
        return blob.bbox[0] <= 0 or blob.bbox[2] >= self.camera.width - 1

    def _scan_now(self) -> LaserScan:
        assert self._scan is not None  # set by prepare() before any person is looked at
        return self._scan

    def _wide_past_edge(self, surf: Surface, lo: float, hi: float) -> bool:
        """Is ``surf``, a candidate of the region between bearings ``lo`` and ``hi`` that the image's edge
        cuts, a body's width wide where the laser looks past the edge? Its main scan's run grown outward over
        linked beams (:func:`_grown`, by up to half the window or the beams ``min_body_width_m`` takes at its
        range) must go on out of the image, be at least ``min_body_width_m`` wide (its chord) and have its
        nearest point inside ``(lo, hi)`` less the edge margin (out of view or at the edge the body may come
        nearer where the image does not show it, and the image cannot say the point is the person's)."""
        sc = self._sc
        if surf.main_index.size < sc.min_beams:
            return False
        scan = self._scan_now()
        n_win = window_indices(scan, lo, hi).size
        body_beams = math.ceil(sc.min_body_width_m / (max(surf.range_m, 1e-3) * abs(scan.angle_increment)))
        grown = _grown(scan, surf, max(3, n_win // 2, body_beams), sc)
        if grown is surf or grown.width_m < sc.min_body_width_m:
            return False
        extra = np.setdiff1d(grown.main_index, surf.main_index)
        if extra.size == 0:
            return False
        a = scan.angle_min + scan.angle_increment * extra.astype(np.float64)
        _uv, in_image = self._project(a, scan.ranges[extra].astype(np.float64))
        m = sc.edge_margin * (hi - lo)
        return not bool(np.all(in_image)) and lo + m <= grown.bearing_rad <= hi - m

    def _set_range(self, scan: LaserScan, p: PersonDetection, surf: Surface) -> None:
        a, r = surf.angle_rad, surf.points_range_m
        p.range_m = surf.range_m
        p.range_source = "laser"
        p.bearing_rad = surf.bearing_rad
        ext = p.bearing_extent_rad
        lo_edge, hi_edge = self._image_edges
        # an extent cut by the image's left or right edge has no middle of the body
        cut = ext is None or ext[0] <= lo_edge or ext[1] >= hi_edge
        image_mid = None if cut or ext is None else 0.5 * (ext[0] + ext[1])
        p.bearing_rad = _steady_bearing(surf, self._sc.strong_support, image_mid)
        p.width_m = surf.width_m
        p.centroid_laser = np.array([float((r * np.cos(a)).mean()), float((r * np.sin(a)).mean())])
        p.beam_first, p.beam_last = int(surf.index.min()), int(surf.index.max())
        p.n_beams = int(surf.index.size)
        p.raw_min_range_m = float(r.min())
        p.in_blind_zone = bool(surf.range_m < self.blind_zone_at(surf.bearing_rad))


#: Share of the main scan's echoes of a surface that must lie on the surface's judged profile (within the
#: link tolerance) for the main scan's run to be grown and give the range (:func:`_grown`).
MAIN_ON_SURFACE = 0.8


def _grown(scan: LaserScan, surf: Surface, max_extra: int, sc: SurfaceConfig) -> Surface:
    """``surf`` with its main scan's run grown outward over linked beams (:func:`.surface.extend_run`, at most
    ``max_extra`` each side): its range and bearing from the grown run's inliers, its echoes and beams
    joined with the grown run's (``main_index``: the grown run).

    Only where the main scan's run is the surface: at least ``MAIN_ON_SURFACE`` of its echoes lie within the
    link tolerance of the surface's judged profile (its inlier echoes, interpolated in bearing; clear air: all
    of them). Otherwise ``surf`` as it is: in dense smoke at a fine scanner's beam density (0.071° at 50 Hz:
    70 echoes per degree in a frame's five scans) the smoke echoes in front of a body link to each other and
    to it within ``link_gap_deg`` and the link tolerance, the whole window can become one surface, and the
    main scan's part of it is the body's echoes and the smoke's; its nearest point was a smoke echo's (0.62 m
    for a body at 1.05 m; benchmarks/smoke_family.py)."""
    if surf.angle_rad.size and surf.main_index.size:
        a_s, r_s = surf.angle_rad, surf.points_range_m
        if np.any(a_s[1:] < a_s[:-1]):
            o = np.argsort(a_s, kind="stable")
            a_s, r_s = a_s[o], r_s[o]
        r_m = scan.ranges[surf.main_index]
        profile = np.interp(
            scan.angle_min + scan.angle_increment * surf.main_index.astype(np.float64), a_s, r_s
        )
        tol = np.maximum(sc.link_tol_m, link_tol_rel(scan, sc) * profile)
        if np.count_nonzero(np.abs(r_m - profile) <= tol) < MAIN_ON_SURFACE * surf.main_index.size:
            return surf
    grown = extend_run(scan, surf.main_index, max_extra, sc)
    a = scan.angle_min + scan.angle_increment * grown.astype(np.float64)
    r = scan.ranges[grown]
    increasing = not np.any(grown[1:] <= grown[:-1])  # extend_run's indices are, unless wrapped
    if scan.angle_increment < 0 or not increasing:
        # (increasing distinct indices at a positive increment: increasing angles, the sort's order)
        order = np.argsort(a)
        a, r = a[order], r[order]
    keep = inliers(a, r)
    rng, bearing = nearest_point(a[keep], r[keep], sc.front_depth_m)
    width = float(
        np.hypot(r[-1] * np.cos(a[-1]) - r[0] * np.cos(a[0]), r[-1] * np.sin(a[-1]) - r[0] * np.sin(a[0]))
    )
    if increasing and _same_ints(surf.index, surf.main_index):
        idx = grown  # grown holds the main index and is sorted and distinct: the union is grown
    else:
        idx = np.unique(np.concatenate([grown, surf.index]))
    a_all = np.concatenate([surf.angle_rad, a[keep]])
    r_all = np.concatenate([surf.points_range_m, r[keep]])
    return Surface(rng, bearing, idx, surf.support, surf.rms_m, width, a_all, r_all, grown)


def _pixel_lookups(found: ThermalPersons, uv: FloatArray) -> npt.NDArray[np.intp]:
    """(M, 4) per pixel position ``uv`` (M, 2): its frame pixel's row and column
    (:meth:`.ThermalPersons.pixel_index`), on a hot object's rim (1/0), on any person region (1/0)."""
    v, u = found.pixel_index(uv)
    out = np.empty((uv.shape[0], 4), dtype=np.intp)
    out[:, 0], out[:, 1] = v, u
    out[:, 2] = found.on_rim_at(v, u)
    out[:, 3] = on_a_region(found, v, u)
    return out


def _same_ints(a: npt.NDArray[np.intp], b: npt.NDArray[np.intp]) -> bool:
    """``np.array_equal(a, b)`` for 1-D integer arrays, without its per-call overhead."""
    return a is b or (a.shape == b.shape and bool((a == b).all()))


def _steady_bearing(surf: Surface, strong_support: float, image_mid: float | None = None) -> float:
    """The surface's nearest-point bearing, kept within a quarter of its span of its middle where the profile
    gives it no hold: always for few or sparse echoes (smoke, a coarse scanner), else where the body is flat
    (its range in the middle within 3 cm of the nearest point's). A flat, noisy front puts the fitted vertex
    anywhere on it, often at an edge. A weakly supported surface (smoke) whose front is flat that way is at
    the middle of the person's image extent ``image_mid`` (rad), kept within that quarter: at 0.5–1.2 m a
    body's front spans 20–45° and is flat against the range noise, and its vertex fell 3–5° off the body
    (benchmarks/smoke_scenes.py ``near``, 1° scanner, dense smoke)."""
    a, r = surf.angle_rad, surf.points_range_m
    if a.size == 0:
        return surf.bearing_rad
    a_lo, a_hi = float(a.min()), float(a.max())
    mid, q = 0.5 * (a_lo + a_hi), 0.25 * (a_hi - a_lo)
    k = min(3, a.size)
    strong = surf.support >= strong_support and surf.index.size >= 10
    if image_mid is not None and a.size >= 6:
        near = np.argpartition(np.abs(a - mid), k - 1)[:k]
        if float(np.mean(r[near])) - surf.range_m < 0.03:
            return float(np.clip(image_mid, mid - q, mid + q))
    if mid - q <= surf.bearing_rad <= mid + q:
        return surf.bearing_rad
    if strong:
        near = np.argpartition(np.abs(a - mid), k - 1)[:k]
        if float(np.mean(r[near])) - surf.range_m >= 0.03:
            # the body's front really is off its middle (turned, cut by the image) — or it has two fronts
            # at one range with a hollow between them (legs side by side linked over their gap: neither
            # is nearer, the legs rule's tie)
            both = _two_fronts(a, r, surf.range_m, mid)
            return surf.bearing_rad if both is None else both
    return float(np.clip(surf.bearing_rad, mid - q, mid + q))


def _two_fronts(a: FloatArray, r: FloatArray, range_m: float, mid: float) -> float | None:
    """The middle (rad) of the nearest echoes left and right of bearing ``mid`` where both sides hold echoes
    of at least two bearings within ``legs.TIE_M`` of the surface's range ``range_m`` (``a``, ``r``: its
    echoes' bearings, rad, and ranges, m); else None."""
    tied = r <= range_m + TIE_M
    sides = [tied & (a < mid), tied & (a > mid)]
    if any(np.unique(a[s]).size < 2 for s in sides):
        return None
    a_lo, a_hi = (float(a[s][np.argmin(r[s])]) for s in sides)
    return 0.5 * (a_lo + a_hi)


def _drop_duplicates(
    persons: list[tuple[PersonDetection, Surface | None]],
) -> list[tuple[PersonDetection, Surface | None]]:
    """Two image regions of one body (parts cut apart by a hot object's excluded rim): drop a person without
    a surface whose extent lies mostly (≥ 50 %) inside that of a person with one, and a person whose surface
    shares most (≥ 50 %) of its beams with a larger surface of another person at the same range (within the
    link tolerance, :func:`.body_regions.merge_twins`)."""
    ranged = [p.bearing_extent_rad for p, s in persons if s is not None and p.bearing_extent_rad is not None]
    out: list[tuple[PersonDetection, Surface | None]] = []
    for p, s in persons:
        ext = p.bearing_extent_rad
        if s is None and ext is not None:
            width = max(ext[1] - ext[0], 1e-9)
            if any(min(ext[1], e[1]) - max(ext[0], e[0]) >= 0.5 * width for e in ranged):
                continue
        out.append((p, s))
    return merge_twins(out)
