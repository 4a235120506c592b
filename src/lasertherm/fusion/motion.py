"""The rig's turn from the scans themselves, and scans turned to any instant.

Scan-to-scan matching (:func:`match_scans`): 2-D point-to-line ICP (SciPy's k-d tree for the
neighbours, linearised least squares along the neighbours' normals for the pose) between consecutive scans
gives ``T_prev_cur`` in SE(2); its rotation is the rig's yaw change between the two scans. Chained, the
yaw changes make a :class:`YawTrack`: the rig's yaw (radians, counter-clockwise about the laser's z,
relative to the first scan) as a function of time, interpolated linearly and extrapolated at the end rate.
Odometry or an IMU gives the same kind of track (:meth:`YawTrack.from_samples`).

Time of a beam (docs/conventions.md): beam ``i`` of a scan was measured at ``stamp + i * time_increment``
(the header stamp is the first beam's time; ``time_increment = 0`` is an instantaneous scan). A consecutive
pair of scans measured with a constant rate is distorted the same way, so the ICP rotation is the yaw change
between equal beam times; each scan's yaw sample is put at its mid-sweep time.

:func:`scan_at` turns a scan to an instant ``t``: every beam's angle gets ``yaw(t_i) - yaw(t)`` added (the
rig turned by ``yaw(t) - yaw(t_i)`` since the beam was measured, so a fixed point's bearing seen from the rig
at ``t`` is smaller by that much). With the yaw linear over the 20 ms of one sweep the turned scan is again a
regular :class:`LaserScan` (angle increment ``inc + ω · time_increment``), stamped ``t``, instantaneous.
Only the rotation is applied: the rig is taken to turn about the laser's vertical axis (a robot turning on
the spot with the scanner near its centre). A translation estimated by ICP is reported, not applied.

Imports no IO, ROS or CLI.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.sensors import LaserScan

if TYPE_CHECKING:
    from scipy.spatial import cKDTree


def _kd_tree(points: npt.NDArray[np.float64]) -> cKDTree:
    """SciPy's k-d tree of ``points`` (N, 2), ``scipy.spatial`` imported on first use (a fuse pass without a
    turning rig's timing never matches scans)."""
    from scipy.spatial import cKDTree

    return cKDTree(points)


FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ScanMatch:
    """``T_prev_cur`` of two scans in SE(2): ``p_prev = R(yaw) p_cur + t``.

    Attributes:
        yaw_rad: rotation, radians (counter-clockwise: the rig turned left from ``prev`` to ``cur``).
        t_m: (2,) translation, metres.
        rms_m: RMS of the inlier point distances after the last iteration, metres.
        n_inliers: point pairs used in the last iteration.
        ok: enough inliers (at least 30) for a trustworthy pose.
    """

    yaw_rad: float
    t_m: FloatArray
    rms_m: float
    n_inliers: int
    ok: bool


def _points(scan: LaserScan, max_points: int) -> FloatArray:
    ok = scan.valid
    idx = np.flatnonzero(ok)
    if idx.size > max_points:
        idx = idx[:: int(np.ceil(idx.size / max_points))]
    a = scan.angle_min + scan.angle_increment * idx
    r = scan.ranges[idx]
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def _rot2(yaw: float) -> FloatArray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def line_normals(p: FloatArray, max_gap_m: float = 0.1) -> FloatArray:
    """(N, 2) unit normals of 2-D scan points in beam order, from the chord of their two neighbours; NaN
    where a neighbour is farther than ``max_gap_m`` (a depth edge: no surface to slide along)."""
    n = np.full(p.shape, np.nan)
    if p.shape[0] < 3:
        return n
    chord = p[2:] - p[:-2]
    gap = np.maximum(np.linalg.norm(p[2:] - p[1:-1], axis=1), np.linalg.norm(p[1:-1] - p[:-2], axis=1))
    length = np.linalg.norm(chord, axis=1)
    ok = (gap <= max_gap_m) & (length > 1e-9)
    nn = np.stack([-chord[:, 1], chord[:, 0]], axis=1) / np.maximum(length, 1e-12)[:, None]
    n[1:-1] = np.where(ok[:, None], nn, np.nan)
    return n


def match_points(
    p_prev: FloatArray,
    p_cur: FloatArray,
    yaw0: float = 0.0,
    t0: npt.ArrayLike = (0.0, 0.0),
    *,
    tree: cKDTree | None = None,
    normals_prev: FloatArray | None = None,
    max_iter: int = 30,
    max_dist_m: float = 0.3,
) -> ScanMatch:
    """Point-to-line ICP of 2-D points ``p_cur`` (N, 2) onto ``p_prev`` (M, 2, in beam order) from the guess
    ``(yaw0, t0)``.

    Each point of ``p_cur`` is paired with its nearest neighbour in ``p_prev``; pairs farther apart than
    ``max(3 · median, 5 cm)`` (and ``max_dist_m``) or at a depth edge of ``p_prev`` (no normal) are left
    out. Each step solves the linearised least squares of the distances along the neighbour's normal
    (point-to-line: the points of two scans are not the same points of a wall, so point-to-point ICP would
    be biased). Stops when the update is below 1e-6 rad and 1e-5 m."""
    if p_prev.shape[0] < 10 or p_cur.shape[0] < 10:
        return ScanMatch(float(yaw0), np.asarray(t0, dtype=np.float64), float("nan"), 0, False)
    tree = tree if tree is not None else _kd_tree(p_prev)
    nrm = normals_prev if normals_prev is not None else line_normals(p_prev)
    yaw, t = float(yaw0), np.asarray(t0, dtype=np.float64).copy()
    rms, n_in = float("nan"), 0
    for _ in range(max_iter):
        q = p_cur @ _rot2(yaw).T + t
        dist, j = tree.query(q, distance_upper_bound=max_dist_m)
        fin = np.isfinite(dist)
        if np.count_nonzero(fin) < 10:
            break
        thr = max(3.0 * float(np.median(dist[fin])), 0.05)
        jj = np.where(fin, j, 0)
        sel = fin & (dist <= thr) & np.isfinite(nrm[jj, 0])
        n_in = int(np.count_nonzero(sel))
        if n_in < 10:
            break
        qs, ps, ns = q[sel], p_prev[jj[sel]], nrm[jj[sel]]
        res = np.sum(ns * (qs - ps), axis=1)
        # new pose (yaw + dθ, t + δt): q_new = R(dθ) (q - t) + t + δt ≈ q + dθ · perp(q - t) + δt
        qc = qs - t
        J = np.stack([ns[:, 1] * qc[:, 0] - ns[:, 0] * qc[:, 1], ns[:, 0], ns[:, 1]], axis=1)
        step, *_ = np.linalg.lstsq(J, -res, rcond=None)
        yaw += float(step[0])
        t = t + step[1:]
        rms = float(np.sqrt(np.mean(res**2)))
        if abs(float(step[0])) < 1e-6 and float(np.linalg.norm(step[1:])) < 1e-5:
            break
    return ScanMatch(yaw, t, rms, n_in, n_in >= 30)


def match_scans(prev: LaserScan, cur: LaserScan, yaw0: float = 0.0, *, max_points: int = 600) -> ScanMatch:
    """``T_prev_cur`` of two scans by ICP (:func:`match_points`) on at most ``max_points`` beams each."""
    return match_points(_points(prev, 4 * max_points), _points(cur, max_points), yaw0)


def sweep_mid_ns(scan: LaserScan) -> int:
    """The scan's mid-sweep time, integer ns: ``stamp + (N - 1) / 2 * time_increment``."""
    return scan.stamp_ns + round(0.5 * (scan.n_beams - 1) * scan.time_increment * 1e9)


class YawTrack:
    """The rig's yaw against time: samples ``(t_ns, yaw_rad)`` in time order, linear in between,
    extrapolated at the first/last rate (over at most ``max_extrapolation_s``; beyond it the yaw is held).

    Optionally also the laser's position ``(x, y)`` (metres, in the frame of the first sample: scan
    matching chains the ICP translations): :meth:`position`; zero when not given."""

    def __init__(self, max_extrapolation_s: float = 0.5) -> None:
        self.max_extrapolation_s = float(max_extrapolation_s)
        self._t: list[int] = []
        self._yaw: list[float] = []
        self._xy: list[tuple[float, float]] = []

    @classmethod
    def from_samples(
        cls,
        t_ns: Sequence[int],
        yaw_rad: Sequence[float],
        xy_m: Sequence[Sequence[float]] | None = None,
    ) -> YawTrack:
        """A track from yaw samples (odometry, an integrated gyro, the simulator's truth), sorted by time;
        ``xy_m``: the laser's positions at those times (optional)."""
        order = np.argsort(np.asarray(t_ns, dtype=np.int64), kind="stable")
        tr = cls()
        for k in order:
            x, y = (0.0, 0.0) if xy_m is None else (float(xy_m[k][0]), float(xy_m[k][1]))
            tr.add(int(t_ns[k]), float(yaw_rad[k]), x, y)
        return tr

    def add(self, t_ns: int, yaw_rad: float, x_m: float = 0.0, y_m: float = 0.0) -> None:
        if self._t and t_ns <= self._t[-1]:
            raise InputError("yaw samples must come in increasing time")
        self._t.append(int(t_ns))
        self._yaw.append(float(yaw_rad))
        self._xy.append((float(x_m), float(y_m)))

    def drop_before(self, t_ns: int) -> None:
        """Forget samples older than ``t_ns`` (keeps the last one before it, for interpolation)."""
        k = int(np.searchsorted(np.asarray(self._t, dtype=np.int64), t_ns)) - 1
        if k > 0:
            del self._t[:k]
            del self._yaw[:k]
            del self._xy[:k]

    def __len__(self) -> int:
        return len(self._t)

    @property
    def times_ns(self) -> npt.NDArray[np.int64]:
        return np.asarray(self._t, dtype=np.int64)

    @property
    def yaws(self) -> FloatArray:
        return np.asarray(self._yaw, dtype=np.float64)

    def yaw(self, t_ns: npt.ArrayLike) -> FloatArray:
        """Yaw (radians) at times ``t_ns`` (integer ns or float ns), any shape."""
        if not self._t:
            raise InputError("the yaw track is empty")
        t = np.asarray(t_ns, dtype=np.float64)
        ts = (self.times_ns - self._t[0]).astype(np.float64)
        tt = t - self._t[0]
        y = self.yaws
        if ts.size == 1:
            return np.full(t.shape, y[0])
        out = np.interp(tt, ts, y)
        lim = self.max_extrapolation_s * 1e9
        lo = tt < ts[0]
        hi = tt > ts[-1]
        if np.any(lo):
            w0 = (y[1] - y[0]) / (ts[1] - ts[0])
            out = np.where(lo, y[0] + w0 * np.maximum(tt - ts[0], -lim), out)
        if np.any(hi):
            w1 = (y[-1] - y[-2]) / (ts[-1] - ts[-2])
            out = np.where(hi, y[-1] + w1 * np.minimum(tt - ts[-1], lim), out)
        return np.asarray(out, dtype=np.float64)

    @property
    def has_translation(self) -> bool:
        return bool(self._xy) and bool(np.any(np.asarray(self._xy) != 0.0))

    def position(self, t_ns: npt.ArrayLike) -> FloatArray:
        """(..., 2) laser position (metres) at ``t_ns``: linear in between, held beyond the ends."""
        t = np.asarray(t_ns, dtype=np.float64)
        if not self._t:
            raise InputError("the yaw track is empty")
        ts = (self.times_ns - self._t[0]).astype(np.float64)
        xy = np.asarray(self._xy, dtype=np.float64)
        tt = t - self._t[0]
        return np.stack([np.interp(tt, ts, xy[:, 0]), np.interp(tt, ts, xy[:, 1])], axis=-1)

    def rate(self, t_ns: npt.ArrayLike, half_window_s: float = 0.02) -> FloatArray:
        """Yaw rate (rad/s) at ``t_ns``: central difference over ``± half_window_s``."""
        t = np.asarray(t_ns, dtype=np.float64)
        h = half_window_s * 1e9
        return np.asarray((self.yaw(t + h) - self.yaw(t - h)) / (2 * half_window_s), dtype=np.float64)


class ScanMatcher:
    """Builds a :class:`YawTrack` from a stream of scans (each matched with the one before).

    The guess of each match is the previous yaw change (constant turn rate). A match with too few inliers
    (an empty scan, a different scanner) restarts from the guess, noted in :attr:`failures`."""

    def __init__(self, track: YawTrack | None = None, max_points: int = 600) -> None:
        self.track = track if track is not None else YawTrack()
        self.max_points = int(max_points)
        self.failures = 0
        self._prev_pts: FloatArray | None = None
        self._prev_tree: cKDTree | None = None
        self._prev_normals: FloatArray | None = None
        self._prev_t: int | None = None
        self._last_dyaw = 0.0
        self._last_t = np.zeros(2)
        self._yaw = 0.0
        self._xy = np.zeros(2)

    def add(self, scan: LaserScan) -> float:
        """Match ``scan`` with the previous one; returns the yaw (radians) now on the track."""
        t = sweep_mid_ns(scan)
        if self._prev_t is not None and t <= self._prev_t:
            return self._yaw  # a repeated or out-of-order scan: ignored
        pts = _points(scan, 4 * self.max_points)
        cur = pts[:: max(1, pts.shape[0] // self.max_points)]
        if self._prev_pts is not None and self._prev_t is not None:
            assert self._prev_tree is not None
            m = match_points(
                self._prev_pts,
                cur,
                self._last_dyaw,
                self._last_t,
                tree=self._prev_tree,
                normals_prev=self._prev_normals,
            )
            if m.ok:
                self._last_dyaw, self._last_t = m.yaw_rad, m.t_m
            else:
                self.failures += 1
            self._xy = self._xy + _rot2(self._yaw) @ self._last_t  # T_odom_cur = T_odom_prev ∘ T_prev_cur
            self._yaw += self._last_dyaw
        self.track.add(t, self._yaw, float(self._xy[0]), float(self._xy[1]))
        self._prev_pts, self._prev_t = pts, t
        self._prev_tree = _kd_tree(pts) if pts.shape[0] >= 10 else None
        self._prev_normals = line_normals(pts)
        if self._prev_tree is None:
            self._prev_pts = None
        return self._yaw


def yaw_track_from_scans(scans: Sequence[LaserScan], max_points: int = 600) -> tuple[YawTrack, int]:
    """The rig's yaw over a list of scans (time order) and the number of failed matches."""
    m = ScanMatcher(max_points=max_points)
    for s in sorted(scans, key=lambda s: s.stamp_ns):
        m.add(s)
    return m.track, m.failures


def scan_at(scan: LaserScan, track: YawTrack, t_ns: int) -> LaserScan:
    """``scan`` turned to the instant ``t_ns`` (module docstring): beam angles
    ``a_i + yaw(t_i) - yaw(t)``, ``t_i = stamp + i · time_increment``; stamped ``t_ns``, instantaneous.

    A turned 360° scan that would cover more than one revolution loses the last beams that overlap its
    first ones."""
    n = scan.n_beams
    y_t = float(track.yaw(t_ns))
    y0 = float(track.yaw(scan.stamp_ns))
    inc = scan.angle_increment
    if scan.time_increment != 0.0 and n > 1:
        t_last = scan.stamp_ns + (n - 1) * scan.time_increment * 1e9
        w = (float(track.yaw(t_last)) - y0) / ((n - 1) * scan.time_increment)
        inc = inc + w * scan.time_increment
    ranges, inten = scan.ranges, scan.intensities
    limit = 2 * np.pi * (1 + 1e-7)
    if abs(inc) * (n - 1) >= limit - 1e-12 or abs(inc) * n > limit + abs(inc):
        keep = max(1, int(np.floor(2 * np.pi / abs(inc))))
        ranges = ranges[:keep]
        inten = inten[:keep] if inten.size else inten
    return replace(
        scan,
        stamp_ns=int(t_ns),
        angle_min=scan.angle_min + y0 - y_t,
        angle_increment=inc,
        ranges=ranges,
        intensities=inten,
        time_increment=0.0,
    )


def yaw_track_from_rates(t_ns: Sequence[int], rate_rad_s: Sequence[float]) -> YawTrack:
    """A yaw track from gyro rates about z (``sensor_msgs/Imu.angular_velocity.z``), integrated by the
    trapezoid rule; samples out of time order are sorted first, repeated stamps dropped."""
    t = np.asarray(t_ns, dtype=np.int64)
    w = np.asarray(rate_rad_s, dtype=np.float64)
    order = np.argsort(t, kind="stable")
    t, w = t[order], w[order]
    keep = np.concatenate([[True], np.diff(t) > 0]) & np.isfinite(w)
    t, w = t[keep], w[keep]
    if t.size < 2:
        raise InputError("fewer than two gyro samples: cannot integrate a yaw")
    yaw = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t) * 1e-9)])
    return YawTrack.from_samples([int(v) for v in t], [float(v) for v in yaw])


def agreeing_track(scans_track: YawTrack, other: YawTrack, min_corr: float = 0.9) -> tuple[bool, str]:
    """Whether another yaw source (odometry, IMU) agrees with the scan-matched yaw: the correlation of their
    turn rates over the scans' span must be at least ``min_corr`` and their scale within 10 % (an IMU mounted
    upside down, or an odometry of another frame, fails). Returns (agrees, why not)."""
    t = scans_track.times_ns
    if t.size < 5 or len(other) < 5:
        return False, "too few samples"
    ts = np.linspace(float(t[0]), float(t[-1]), 200)
    a, b = scans_track.rate(ts), other.rate(ts)
    if float(np.std(a)) < 1e-3 and float(np.std(b)) < 1e-3:
        return True, ""
    corr = float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else 0.0
    scale = float(np.dot(a, b) / max(float(np.dot(a, a)), 1e-12))
    if corr < min_corr or not 0.9 <= scale <= 1.1:
        return False, f"its turn rate does not follow the scans' (correlation {corr:.2f}, scale {scale:.2f})"
    return True, ""
