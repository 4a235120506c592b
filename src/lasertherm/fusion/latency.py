"""Estimate the thermal camera's delay: depth edges in the scan must meet temperature edges in the image.

``thermal_latency_s = τ`` means a frame stamped ``s`` was exposed at ``s - τ`` (positive: the stamps are
late, a driver that stamps on arrival). For each candidate ``τ`` and each frame:

1. the scan whose camera sector was measured nearest to ``s - τ`` is turned to that instant with the rig's
   yaw track (:func:`lasertherm.fusion.motion.scan_at`; the track comes from scan-to-scan matching, or from
   odometry / an IMU);
2. its **depth edges** (consecutive beams whose ranges differ by more than ``max(15 cm, 5 %)``, or a return
   beside no return) are placed at the mid-angle of the two beams and the nearer range — the silhouette of the
   nearer object — and projected into the image with the full camera model;
3. the frame's horizontal temperature gradient ``|∂T/∂u|`` (after a σ = 1 px Gaussian) is sampled there.

The **alignment score** ``S(τ)`` is the mean gradient at the projected edges, K/px, summed over the
frames: it peaks where the silhouettes of warm things fall on their temperature edges. Edges of things at the
wall's temperature (door frames) add a constant; temperature edges without a depth edge (a radiator flush with
a wall) add nothing. A turning rig smears the image over its integration time: edges get wider, not shifted,
so the peak stays. The estimate is the peak of ``S`` on a 1 ms grid refined by a parabola; its σ is the
spread of that estimate over a bootstrap of the frames (frames resampled with replacement).

Only relative motion between the scene and the rig tells the delay: a static rig in a static room gives a
flat score. :func:`estimate_thermal_latency` refuses such a recording with a one-line
:class:`LatencyUnobservableError` naming what to record.

Imports no IO, ROS or CLI.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.fusion.blind_zone import optical_axis_bearing
from lasertherm.fusion.motion import YawTrack, yaw_track_from_scans
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

FloatArray = npt.NDArray[np.float64]

RECORD_HINT = (
    "record the rig turning on the spot for 10 s in front of a warm object (a person, a radiator, a hot "
    "pipe in front of a wall)"
)


class LatencyUnobservableError(InputError):
    """The recording carries no information about the thermal delay (nothing moves relative to the rig)."""


@dataclass(frozen=True)
class LatencyConfig:
    """Settings of the delay estimate.

    Attributes:
        search_s: (low, high) delays searched, seconds (positive: stamps late).
        step_s: grid step of the search, seconds (refined by a parabola).
        jump_abs_m, jump_rel: a depth edge where consecutive ranges differ by more than
            ``max(jump_abs_m, jump_rel * r)``.
        min_turn_deg_s: below this peak turn rate the rig counts as static.
        min_motion_fraction: of the in-view beams that must change by more than ``jump_abs_m`` between scans
            0.2 s apart for a static rig's scene to count as moving.
        max_sigma_s: a bootstrap σ above this means the recording cannot tell the delay.
        n_bootstrap: bootstrap resamples of the frames.
        max_frames: frames used (evenly spread), to bound the time.
        margin_px: edges projected closer than this to the image border are not scored.
    """

    search_s: tuple[float, float] = (-0.05, 0.25)
    step_s: float = 0.001
    jump_abs_m: float = 0.15
    jump_rel: float = 0.05
    min_turn_deg_s: float = 3.0
    min_motion_fraction: float = 0.01
    max_sigma_s: float = 0.010
    n_bootstrap: int = 200
    max_frames: int = 400
    margin_px: float = 4.0

    def __post_init__(self) -> None:
        lo, hi = self.search_s
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi and self.step_s > 0):
            raise InputError("the latency search range must be LOW < HIGH (seconds) with a positive step")


@dataclass
class LatencyEstimate:
    """The estimated delay and how it was found.

    Attributes:
        thermal_latency_s: the delay, seconds (frame exposed this long before its stamp).
        sigma_s: its standard deviation (bootstrap over frames), seconds.
        delays_s, score: the alignment score against the delay (the curve, for plots).
        n_frames: frames scored; n_scans: scans used; n_edges: mean depth edges in view per frame.
        peak_turn_deg_s: the largest turn rate of the rig seen (from the yaw track).
        yaw_source: where the yaw came from (``scan matching``, ``odometry``, ``imu``, ``given``).
        match_failures: scan pairs the matching could not align.
    """

    thermal_latency_s: float
    sigma_s: float
    delays_s: FloatArray
    score: FloatArray
    n_frames: int
    n_scans: int
    n_edges: float
    peak_turn_deg_s: float
    yaw_source: str = "scan matching"
    match_failures: int = 0
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The YAML mapping of ``lasertherm time-offset`` (seconds)."""
        return {
            "thermal_latency_s": float(self.thermal_latency_s),
            "thermal_latency_sigma_s": float(self.sigma_s),
            "method": "depth edges in the scan meet temperature edges in the image (lasertherm time-offset)",
            "yaw_source": self.yaw_source,
            "n_frames": int(self.n_frames),
            "peak_turn_deg_s": float(self.peak_turn_deg_s),
        }


@dataclass
class _ScanEdges:
    """Depth edges of one scan: angle (rad), range (m), time after the stamp (s); sector time (ns)."""

    stamp_ns: int
    angle: FloatArray
    range_m: FloatArray
    dt_s: FloatArray
    sector_ns: int


def depth_edges(
    scan: LaserScan, jump_abs_m: float = 0.15, jump_rel: float = 0.05
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Depth edges of a scan: ``(angle_rad, range_m, dt_s)`` of each silhouette (module docstring, step 2).

    ``dt_s`` is the time after the stamp at which the edge was swept (``i · time_increment``)."""
    r = scan.ranges
    ok = scan.valid
    n = r.size
    i = np.arange(n - 1)
    a_ok, b_ok = ok[:-1], ok[1:]
    ra, rb = np.where(a_ok, r[:-1], np.inf), np.where(b_ok, r[1:], np.inf)
    # a beam without a return (+inf, REP-117) beside a return is an edge too; NaN (invalid) is not
    a_far = a_ok | (r[:-1] == np.inf)
    b_far = b_ok | (r[1:] == np.inf)
    near = np.minimum(ra, rb)
    with np.errstate(invalid="ignore"):
        jump = np.abs(ra - rb) > np.maximum(jump_abs_m, jump_rel * near)
    sel = jump & a_far & b_far & np.isfinite(near)
    k = i[sel]
    angle = scan.angle_min + scan.angle_increment * (k + 0.5)
    dt = scan.time_increment * (k + 0.5)
    return angle, near[sel], dt


def _gradient_u(temperature_c: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """``|∂T/∂u|`` (K/px) after a σ = 1 px Gaussian; NaN pixels count as their neighbours; border = 0."""
    t = np.asarray(temperature_c, dtype=np.float32)
    bad = ~np.isfinite(t)
    if np.any(bad):
        t = t.copy()
        t[bad] = float(np.nanmedian(t)) if np.any(~bad) else 0.0
    g = cv2.GaussianBlur(t, (0, 0), 1.0, borderType=cv2.BORDER_REPLICATE)
    gu = np.zeros(g.shape, dtype=np.float32)
    gu[:, 1:-1] = 0.5 * np.abs(g[:, 2:] - g[:, :-2])
    return gu


def _bilinear(img: npt.NDArray[np.float32], u: FloatArray, v: FloatArray) -> FloatArray:
    h, w = img.shape
    u = np.clip(u, 0.0, w - 1.001)
    v = np.clip(v, 0.0, h - 1.001)
    u0, v0 = u.astype(np.intp), v.astype(np.intp)
    fu, fv = u - u0, v - v0
    a = img[v0, u0] * (1 - fu) + img[v0, u0 + 1] * fu
    b = img[v0 + 1, u0] * (1 - fu) + img[v0 + 1, u0 + 1] * fu
    return np.asarray(a * (1 - fv) + b * fv, dtype=np.float64)


def _sector_index(scan: LaserScan, bearing: float) -> int:
    k = round((bearing - scan.angle_min) / scan.angle_increment) % scan.n_beams
    return int(k)


class AlignmentScorer:
    """The alignment score of frames against scans for any delay (module docstring).

    Args:
        camera, T_camera_laser: the thermal camera and the extrinsics.
        scans: the scans (any order); track: the rig's yaw (default: from scan-to-scan matching).
    """

    def __init__(
        self,
        camera: CameraModel,
        T_camera_laser: RigidTransform,
        scans: Sequence[LaserScan],
        track: YawTrack | None = None,
        config: LatencyConfig | None = None,
    ) -> None:
        self.camera = camera
        self.T_camera_laser = T_camera_laser
        self.config = cfg = config or LatencyConfig()
        ordered = sorted(scans, key=lambda s: s.stamp_ns)
        if len(ordered) < 3:
            raise InputError(f"{len(ordered)} scans are too few to estimate the thermal delay; record longer")
        self.match_failures = 0
        if track is None:
            track, self.match_failures = yaw_track_from_scans(ordered)
        self.track = track
        axis = optical_axis_bearing(T_camera_laser)
        self.edges: list[_ScanEdges] = []
        for s in ordered:
            a, r, dt = depth_edges(s, cfg.jump_abs_m, cfg.jump_rel)
            sector = s.stamp_ns + round(_sector_index(s, axis) * s.time_increment * 1e9)
            self.edges.append(_ScanEdges(s.stamp_ns, a, r, dt, sector))
        self.sector_ns = np.array([e.sector_ns for e in self.edges], dtype=np.int64)
        self.scans = ordered

    def frame_scores(self, frame: ThermalFrame, delays_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(D,) mean gradient at the projected depth edges per delay, and (D,) the number of edges scored
        (NaN score where no scan is within one scan period of the exposure or no edge is in view)."""
        grad = _gradient_u(frame.temperature_c)
        cam = self.camera
        h, w = cam.height, cam.width
        m = self.config.margin_px
        out = np.full(delays_s.size, np.nan)
        counts = np.zeros(delays_s.size)
        period = float(np.median(np.diff(self.sector_ns))) if self.sector_ns.size > 1 else 0.0
        for d, tau in enumerate(delays_s):
            t_exp = frame.stamp_ns - tau * 1e9
            k = int(np.searchsorted(self.sector_ns, t_exp))
            cand = [j for j in (k - 1, k) if 0 <= j < self.sector_ns.size]
            if not cand:
                continue
            j = min(cand, key=lambda j: abs(self.sector_ns[j] - t_exp))
            if abs(self.sector_ns[j] - t_exp) > period:
                continue
            e = self.edges[j]
            if e.angle.size == 0:
                continue
            t_edge = e.stamp_ns + e.dt_s * 1e9
            y_e = float(self.track.yaw(t_exp))
            ang = e.angle + self.track.yaw(t_edge) - y_e
            xy = np.stack([e.range_m * np.cos(ang), e.range_m * np.sin(ang)], 1)
            if self.track.has_translation:  # the laser moved too (a rig turning about another axis)
                dxy = self.track.position(t_edge) - self.track.position(t_exp)
                c, s_ = np.cos(-y_e), np.sin(-y_e)
                xy = xy + np.stack([c * dxy[:, 0] - s_ * dxy[:, 1], s_ * dxy[:, 0] + c * dxy[:, 1]], 1)
            p_laser = np.concatenate([xy, np.zeros((xy.shape[0], 1))], axis=1)
            uv, front = cam.project(self.T_camera_laser.apply(p_laser))
            inside = (
                front & (uv[:, 0] >= m) & (uv[:, 0] <= w - 1 - m) & (uv[:, 1] >= m) & (uv[:, 1] <= h - 1 - m)
            )
            if not np.any(inside):
                continue
            vals = _bilinear(grad, uv[inside, 0], uv[inside, 1])
            out[d] = float(np.mean(vals))
            counts[d] = float(vals.size)
        return out, counts


def _peak(delays: FloatArray, score: FloatArray) -> float:
    """Argmax of a score curve refined by a parabola through the best grid point and its neighbours."""
    k = int(np.nanargmax(score))
    if 0 < k < score.size - 1 and np.all(np.isfinite(score[k - 1 : k + 2])):
        y0, y1, y2 = score[k - 1], score[k], score[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            off = 0.5 * (y0 - y2) / den
            return float(delays[k] + np.clip(off, -0.5, 0.5) * (delays[1] - delays[0]))
    return float(delays[k])


def _scene_moves(scans: Sequence[LaserScan], cfg: LatencyConfig) -> bool:
    """Whether anything in the scans changes between scans about 0.2 s apart (a static rig's moving scene)."""
    if len(scans) < 2:
        return False
    stamps = np.array([s.stamp_ns for s in scans], dtype=np.int64)
    moved = 0.0
    n = 0
    for s in scans:
        j = int(np.searchsorted(stamps, s.stamp_ns + 200_000_000))
        if j >= len(scans) or scans[j].n_beams != s.n_beams:
            continue
        both = s.valid & scans[j].valid
        if not np.any(both):
            continue
        moved = max(moved, float(np.mean(np.abs(s.ranges[both] - scans[j].ranges[both]) > cfg.jump_abs_m)))
        n += 1
        if n > 200 or moved > cfg.min_motion_fraction:
            break
    return moved > cfg.min_motion_fraction


def estimate_thermal_latency(
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    *,
    track: YawTrack | None = None,
    yaw_source: str = "scan matching",
    config: LatencyConfig | None = None,
    seed: int = 0,
) -> LatencyEstimate:
    """Estimate ``thermal_latency_s`` and its σ from scans and thermal frames (module docstring).

    Raises:
        LatencyUnobservableError: the rig never turns and nothing moves, or the score has no clear peak.
        InputError: too few scans or frames.
    """
    cfg = config or LatencyConfig()
    if len(frames) < 5:
        raise InputError(f"{len(frames)} thermal frames are too few to estimate the delay; record longer")
    scorer = AlignmentScorer(camera, T_camera_laser, scans, track, cfg)
    tr = scorer.track
    ts = tr.times_ns
    rates = np.abs(np.diff(tr.yaws) / np.maximum(np.diff(ts) * 1e-9, 1e-9)) if ts.size > 1 else np.zeros(1)
    peak_turn = float(np.rad2deg(np.percentile(rates, 98))) if rates.size else 0.0
    if peak_turn < cfg.min_turn_deg_s and not _scene_moves(scorer.scans, cfg):
        raise LatencyUnobservableError(
            "the recording cannot tell the thermal delay: the rig never turns "
            f"(at most {peak_turn:.1f} deg/s) and nothing moves; {RECORD_HINT}"
        )
    frames_sorted = sorted(frames, key=lambda f: f.stamp_ns)
    if len(frames_sorted) > cfg.max_frames:
        pick = np.linspace(0, len(frames_sorted) - 1, cfg.max_frames).round().astype(int)
        frames_sorted = [frames_sorted[i] for i in pick]
    lo, hi = cfg.search_s
    delays = np.arange(lo, hi + 0.5 * cfg.step_s, cfg.step_s)
    rows, counts = [], []
    for f in frames_sorted:
        s, c = scorer.frame_scores(f, delays)
        if np.all(np.isnan(s)):
            continue
        rows.append(s)
        counts.append(c)
    if len(rows) < 5:
        raise LatencyUnobservableError(
            f"only {len(rows)} thermal frames see a depth edge of the scan within the search range "
            f"{lo * 1e3:g}..{hi * 1e3:g} ms; check the extrinsics and the clocks, or {RECORD_HINT}"
        )
    S = np.asarray(rows)
    # a frame contributes only where it is scored at every delay (else its NaNs would bias the sum)
    full = np.all(np.isfinite(S), axis=1)
    if np.count_nonzero(full) >= 5:
        S = S[full]
        counts_arr = np.asarray(counts)[full]
    else:
        S = np.where(np.isfinite(S), S, np.nanmean(S, axis=0, keepdims=True))
        counts_arr = np.asarray(counts)
    score = S.mean(axis=0)
    best = _peak(delays, score)
    rng = np.random.default_rng(seed)
    boots = np.empty(cfg.n_bootstrap)
    for b in range(cfg.n_bootstrap):
        idx = rng.integers(0, S.shape[0], S.shape[0])
        boots[b] = _peak(delays, S[idx].mean(axis=0))
    sigma = float(np.std(boots))
    notes: list[str] = []
    at_edge = best <= lo + 2 * cfg.step_s or best >= hi - 2 * cfg.step_s
    if sigma > cfg.max_sigma_s or at_edge:
        why = (
            f"the alignment peaks at the edge of the search range ({best * 1e3:.0f} ms)"
            if at_edge
            else f"the alignment score has no clear peak (sigma {sigma * 1e3:.0f} ms)"
        )
        raise LatencyUnobservableError(f"the recording cannot tell the thermal delay: {why}; {RECORD_HINT}")
    return LatencyEstimate(
        thermal_latency_s=best,
        sigma_s=sigma,
        delays_s=delays,
        score=score,
        n_frames=int(S.shape[0]),
        n_scans=len(scorer.scans),
        n_edges=float(np.mean(counts_arr[counts_arr > 0])) if np.any(counts_arr > 0) else 0.0,
        peak_turn_deg_s=peak_turn,
        yaw_source=yaw_source,
        match_failures=scorer.match_failures,
        notes=notes,
    )


class LatencyWarmup:
    """Collects the first ``window_s`` seconds of a live stream for the delay estimate (the ROS 1 node's
    ``~thermal_latency: auto``): feed scans and frames; when :attr:`ready`, call :meth:`estimate`. A
    recording that cannot tell raises :class:`LatencyUnobservableError`; :meth:`restart` then drops the
    data so the next window is tried (the robot may start turning later)."""

    def __init__(
        self,
        camera: CameraModel,
        T_camera_laser: RigidTransform,
        window_s: float = 10.0,
        config: LatencyConfig | None = None,
    ) -> None:
        if not window_s > 0:
            raise InputError(f"the latency warm-up must last a positive time, got {window_s} s")
        self.camera, self.T_camera_laser = camera, T_camera_laser
        self.window_ns = round(window_s * 1e9)
        self.config = config or LatencyConfig()
        self.scans: list[LaserScan] = []
        self.frames: list[ThermalFrame] = []

    def add_scan(self, scan: LaserScan) -> None:
        self.scans.append(scan)

    def add_frame(self, frame: ThermalFrame) -> None:
        if len(self.frames) < 4 * self.config.max_frames:
            self.frames.append(frame)

    @property
    def ready(self) -> bool:
        return bool(self.scans) and self.scans[-1].stamp_ns - self.scans[0].stamp_ns >= self.window_ns

    def estimate(self) -> LatencyEstimate:
        return estimate_thermal_latency(
            self.camera, self.T_camera_laser, self.scans, self.frames, config=self.config
        )

    def restart(self) -> None:
        self.scans.clear()
        self.frames.clear()
