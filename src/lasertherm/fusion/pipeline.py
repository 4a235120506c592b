"""The per-frame fusion pipeline: beams -> temperatures -> the paper's hottest target and tracked persons.

``FusionPipeline(camera, T_camera_laser, config).process(scan, frame)`` is a pure per-frame call apart from
the person tracker it keeps between calls; it imports no IO and no ROS, so the CLI (``lasertherm fuse``) and
the ROS 1 node use the same code.

The near-field blind zone (paper §3.3.3 and §4: about 35 cm for 16 cm between the sensors): at a short range
the scan line lies outside the camera's vertical field of view, because the scan plane is offset from the
camera's centre. :func:`blind_zone_range` computes that range from the calibration by projecting points of
the scan plane with the full camera model; a person nearer than it is flagged ``in_blind_zone``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.hottest import HottestTarget, hottest_target
from lasertherm.fusion.persons import (
    ClusterVerdict,
    PersonDetection,
    ScanClusters,
    cluster_scan,
    detect_persons,
    nearest_point,
)
from lasertherm.fusion.projection import BeamProjector, ProjectedBeams
from lasertherm.fusion.tracking import PersonTracker
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

FloatArray = npt.NDArray[np.float64]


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
    """

    stamp_ns: int
    persons: list[PersonDetection]
    hottest: HottestTarget | None
    beams: ProjectedBeams
    blind_zone_m: float
    frame_stamp_ns: int = 0
    verdicts: list[ClusterVerdict] = field(default_factory=list)
    frame: ThermalFrame | None = field(default=None, repr=False)

    def to_json_dict(self) -> dict[str, Any]:
        """The JSONL record of ``lasertherm fuse`` (issue 10 schema, plus ``in_blind_zone`` per person)."""
        return {
            "stamp": self.stamp_ns / 1e9,
            "persons": [p.to_json_dict() for p in self.persons],
            "hottest": None if self.hottest is None else self.hottest.to_json_dict(),
        }

    def to_dict(self) -> dict[str, Any]:
        """The result as plain data: the JSONL record of :meth:`to_json_dict`."""
        return self.to_json_dict()


def _in_view(
    camera: CameraModel, T_camera_laser: RigidTransform, p_laser: FloatArray
) -> npt.NDArray[np.bool_]:
    uv, front = camera.project(T_camera_laser.apply(p_laser.reshape(-1, 3)))
    return np.asarray(front & camera.in_image(uv), dtype=np.bool_).reshape(p_laser.shape[:-1])


def optical_axis_bearing(T_camera_laser: RigidTransform) -> float:
    """Bearing (REP-103, radians) of the camera's optical axis projected into the scan plane."""
    z_laser = T_camera_laser.R.T @ np.array([0.0, 0.0, 1.0])
    return float(np.arctan2(z_laser[1], z_laser[0]))


def blind_zone_ranges(
    camera: CameraModel, T_camera_laser: RigidTransform, bearings_rad: npt.ArrayLike, r_max: float = 50.0
) -> FloatArray:
    """Per bearing, the range below which the scan-plane point ``r (cos b, sin b, 0)`` is out of the image.

    Returns (B,) metres: the smallest ``r`` such that every range in ``[r, r_max]`` projects inside the image
    (found on a log grid and refined by bisection to < 0.1 mm); ``inf`` where the bearing is not in view at
    ``r_max``; ``0`` where it is in view down to 1 mm.
    """
    b = np.atleast_1d(np.asarray(bearings_rad, dtype=np.float64))
    d = np.stack([np.cos(b), np.sin(b), np.zeros_like(b)], axis=1)
    rs = np.geomspace(1e-3, r_max, 600)
    vis = _in_view(camera, T_camera_laser, rs[None, :, None] * d[:, None, :])
    out = np.zeros(b.size)
    out[~vis[:, -1]] = np.inf
    todo = np.flatnonzero(vis[:, -1] & ~np.all(vis, axis=1))
    if todo.size:
        # last grid range out of view, per bearing; the boundary lies between it and the next grid range
        last_bad = np.array([np.flatnonzero(~vis[k])[-1] for k in todo])
        lo, hi = rs[last_bad], rs[last_bad + 1]
        dk = d[todo]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            ok = _in_view(camera, T_camera_laser, mid[:, None] * dk)
            hi = np.where(ok, mid, hi)
            lo = np.where(ok, lo, mid)
            if float(np.max(hi - lo)) < 1e-5:
                break
        out[todo] = hi
    return out


def blind_zone_range(camera: CameraModel, T_camera_laser: RigidTransform) -> float:
    """The blind-zone range along the optical axis's bearing, metres (paper: ≈ 0.35 m for 16 cm offset).

    Nearer than this, the scan line leaves the thermal camera's field of view (for an upright rig: its
    vertical field of view), so nothing there gets a temperature.
    """
    return float(blind_zone_ranges(camera, T_camera_laser, [optical_axis_bearing(T_camera_laser)])[0])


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
        self.blind_zone_m = blind_zone_range(camera, T_camera_laser)
        # blind zone as a function of bearing, for the per-person flag
        left, right = camera.horizontal_fov()
        axis = optical_axis_bearing(T_camera_laser)
        half = max(abs(left), abs(right)) + np.radians(5.0)
        self._bz_bearings = np.linspace(axis - half, axis + half, 73)
        self._bz_ranges = blind_zone_ranges(camera, T_camera_laser, self._bz_bearings)
        self._bz_fin = np.flatnonzero(np.isfinite(self._bz_ranges))

    def reset(self) -> None:
        """Forget the person tracks (time went backwards: a looped bag, a restarted simulation)."""
        self.tracker.reset()

    def blind_zone_at(self, bearing_rad: float) -> float:
        """Blind-zone range at a bearing (interpolated from a table over the horizontal field of view)."""
        c = float(self._bz_bearings[self._bz_bearings.size // 2])
        b = (bearing_rad - c + np.pi) % (2 * np.pi) - np.pi + c
        if b < self._bz_bearings[0] or b > self._bz_bearings[-1] or self._bz_fin.size == 0:
            return self.blind_zone_m
        return float(np.interp(b, self._bz_bearings[self._bz_fin], self._bz_ranges[self._bz_fin]))

    def process(self, scan: LaserScan, frame: ThermalFrame | npt.NDArray[np.float32]) -> FusionResult:
        """Fuse one scan with one thermal frame (``ThermalFrame`` or an (H, W) °C array)."""
        if isinstance(frame, ThermalFrame):
            temps, frame_stamp = frame.temperature_c, frame.stamp_ns
        else:
            temps, frame_stamp = np.asarray(frame, dtype=np.float32), scan.stamp_ns
        beams = self.projector.project(scan, temps)
        cfg = self.config
        hottest = hottest_target(beams, cfg.hottest_window_c)
        px_per_beam = self.camera.fx * abs(scan.angle_increment)
        verdicts: list[ClusterVerdict] = []
        clusters = cluster_scan(scan, cfg)
        persons = detect_persons(scan, beams, cfg, px_per_beam, verdicts, clusters)
        for p in persons:
            p.in_blind_zone = bool(p.range_m < self.blind_zone_at(p.bearing_rad))
        self.tracker.update(scan.stamp_ns, persons)
        if cfg.coast_blind_zone:
            persons += self._coast_into_blind_zone(scan, clusters, persons)
            persons.sort(key=lambda d: d.range_m)
        return FusionResult(scan.stamp_ns, persons, hottest, beams, self.blind_zone_m, frame_stamp, verdicts)

    def _coast_into_blind_zone(
        self, scan: LaserScan, clusters: ScanClusters, persons: list[PersonDetection]
    ) -> list[PersonDetection]:
        """Laser-only detections continuing tracks not matched in this frame (module docstring)."""
        cfg = self.config
        out: list[PersonDetection] = []
        n_cl = int(clusters.starts.size)
        if n_cl == 0 or clusters.vidx.size == 0:
            return out
        taken = [(p.beam_first, p.beam_last) for p in persons]
        for tr in self.tracker.tracks:
            if tr.last_stamp_ns == scan.stamp_ns:
                continue
            cx, cy = float(tr.centroid_laser[0]), float(tr.centroid_laser[1])
            i = round((np.arctan2(cy, cx) - scan.angle_min) / scan.angle_increment) % scan.n_beams
            pos = min(int(np.searchsorted(clusters.vidx, i)), clusters.vidx.size - 1)
            k0 = int(clusters.labels[pos])
            gate = self.tracker.gate(tr, scan.stamp_ns)
            best: tuple[float, PersonDetection] | None = None
            for k in range(max(0, k0 - 2), min(n_cl, k0 + 3)):
                a, r = clusters.points(scan, k)
                first, last = int(clusters.vidx[clusters.starts[k]]), int(clusters.vidx[clusters.ends[k] - 1])
                if r.size < 3 or any(f <= last and first <= l_ for f, l_ in taken):
                    continue
                x, y = r * np.cos(a), r * np.sin(a)
                width = float(np.hypot(x[-1] - x[0], y[-1] - y[0]))
                if not (cfg.min_width_m <= width <= cfg.max_width_m):
                    continue
                cen = np.array([float(x.sum()) / x.size, float(y.sum()) / y.size])
                d = float(np.hypot(cen[0] - cx, cen[1] - cy))
                if d > gate:
                    continue
                rng, bearing = nearest_point(a, r, cfg.front_depth_m)
                if rng >= self.blind_zone_at(bearing):
                    continue
                det = PersonDetection(
                    range_m=rng,
                    bearing_rad=bearing,
                    temperature_c=tr.temperature_c,
                    width_m=width,
                    centroid_laser=cen,
                    beam_first=first,
                    beam_last=last,
                    n_beams=int(r.size),
                    n_core=0,
                    raw_min_range_m=float(np.min(r)),
                    in_blind_zone=True,
                )
                if best is None or d < best[0]:
                    best = (d, det)
            if best is not None:
                self.tracker.continue_track(tr, best[1], scan.stamp_ns)
                taken.append((best[1].beam_first, best[1].beam_last))
                out.append(best[1])
        return out
