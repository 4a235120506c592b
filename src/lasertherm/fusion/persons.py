"""Warm persons on the scan line: clusters, the human band, halo and hot-rim rejection, nearest-point range.

The paper names person detection as future work; this module adds it on top of the fused beams.

1. **Clusters.** The valid beams of the whole scan (not only those in view, so that a body cut by the image
   border keeps its true extent) are split where consecutive ranges jump by more than
   ``max(jump_abs_m, jump_rel * r)`` or where more than ``max_gap_beams`` invalid beams lie between them.
2. **Which beams count.** Only beams in view of the camera carry a temperature. Two kinds are excluded from
   the decision ("core" beams are the rest):

   - *halo*: beams within ``halo_px`` image pixels of a cluster end whose neighbour cluster is *nearer*. The
     optics blur a warm body onto the background beside it; those beams hit the wall behind the body and read
     warm (the paper's "too long distances"). Their cluster is the far one; the near cluster keeps its beams.
   - *hot rim*: beams within ``rim_px`` pixels of a beam hotter than the band (``t > band_c[1]``). The blurred
     edge of a radiator (55 °C) passes through the human band on its way down to room temperature.

3. **Person test** per cluster: at most ``max_hot_fraction`` of its in-view beams hotter than the band (the
   beams on a radiator itself are too hot), at least ``min_core_beams`` core beams, at least ``warm_fraction``
   of them inside the band ``band_c``, and a chord width (first to last point of the cluster) within
   ``[min_width_m, max_width_m]``. If the cluster fails, a person may still stand in it, merged with the
   background at a small range step (close to a wall, or far away where the jump threshold is large): every
   run of warm core beams (gaps up to ``run_gap_beams``) with a plausible chord width whose nearest point
   lies at least ``min_bump_m`` in front of the median range of the cluster's beams beside it is a person
   too (a warm patch *on* a wall has no such bulge).
4. **Nearest point**, robustly. The raw minimum over ~100 noisy beams is biased short by 2–3 σ. Instead the
   range profile is smoothed (moving mean of ``k`` beams), its lowest beam found, and the contiguous window
   of beams whose *smoothed* range is within ``front_depth_m`` of that minimum is taken; a parabola
   ``r(θ) = c0 + c1 x + c2 x²`` (``x = θ - θ_min``) is fitted by least squares to the *raw* ranges in that
   window and its vertex (clipped to the window) gives range and bearing. The window is selected by angle, not
   by raw range, so the fit is not biased by the selection; the parabola approximates a convex body's front
   (a cylinder of radius R differs from it by < 1 mm over a 4 cm deep window for R = 0.2 m).
5. The person's temperature is the median of its core beams inside the band.

Everything is in the laser frame; bearings are REP-103 angles (counter-clockwise positive).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.fit import fit_parabola
from lasertherm.fusion.projection import ProjectedBeams
from lasertherm.sensors import LaserScan

FloatArray = npt.NDArray[np.float64]


@dataclass
class PersonDetection:
    """One person: always a bearing and an angular extent; a range only from a solid surface.

    Attributes:
        range_m: distance from the laser origin to the nearest point of the body, metres (robust fit), or
            ``None`` when no solid surface of the body was seen (smoke, below the scan plane).
        bearing_rad: angle of that point (REP-103), radians; without a range, the middle of the person in
            the thermal image.
        temperature_c: the body's temperature, °C (median of its beams in the band; without a range the
            median of its pixels, apparent: through smoke it is pulled toward the smoke's).
        width_m: chord from the body's first to its last beam, metres (``None`` without a range).
        centroid_laser: (2,) mean x, y of the body's beams in the laser frame, metres (for tracking), or
            ``None`` without a range.
        beam_first, beam_last: scan indices of the body's first and last beam (``-1`` without a range).
        n_beams: beams on the body; n_core: in-view beams used for the temperature.
        raw_min_range_m: the plain minimum range of the body's beams (NaN without a range).
        track_id: set by the tracker (``-1`` until then).
        in_blind_zone: True if ``range_m`` is below the blind-zone range (set by the pipeline).
        bearing_extent_rad: (low, high) bearings of the person in the thermal image, radians (None only for
            detections from the laser alone: the laser-only detector and the blind-zone coasting).
        range_source: ``"laser"`` or ``"none"``.
        range_age_s: age of the body echoes the range rests on, seconds: 0 for a range with an echo of the
            body in this frame's scans; for a range held over a gap in the echoes (dense smoke,
            :mod:`.held_range`) the time since the track's last range was measured.
    """

    range_m: float | None
    bearing_rad: float
    temperature_c: float
    width_m: float | None
    centroid_laser: FloatArray | None
    beam_first: int
    beam_last: int
    n_beams: int
    n_core: int
    raw_min_range_m: float
    track_id: int = -1
    in_blind_zone: bool = False
    bearing_extent_rad: tuple[float, float] | None = None
    range_source: str = "laser"
    range_age_s: float = 0.0

    @property
    def bearing_deg(self) -> float:
        return float(np.degrees(self.bearing_rad))

    @property
    def has_range(self) -> bool:
        return self.range_m is not None

    def sort_key(self) -> tuple[float, float]:
        """Persons with a range first, nearest first; then those without, by bearing."""
        return (self.range_m, 0.0) if self.range_m is not None else (float("inf"), self.bearing_rad)

    def to_json_dict(self) -> dict[str, float | int | bool | str | list[float] | None]:
        ext = self.bearing_extent_rad or (self.bearing_rad, self.bearing_rad)
        return {
            "range_m": None if self.range_m is None else round(self.range_m, 4),
            "range_source": self.range_source if self.range_m is not None else "none",
            # 0 for a range measured in this frame; > 0 for one held over a short gap in smoke
            "range_age_s": None if self.range_m is None else round(self.range_age_s, 3),
            "bearing_deg": round(self.bearing_deg, 3),
            "bearing_extent_deg": [round(float(np.degrees(ext[0])), 3), round(float(np.degrees(ext[1])), 3)],
            "temperature_c": round(self.temperature_c, 2),
            "width_m": None if self.width_m is None else round(self.width_m, 3),
            "track_id": int(self.track_id),
            "in_blind_zone": bool(self.in_blind_zone),
        }


@dataclass
class ClusterVerdict:
    """Why a warm cluster was or was not taken as a person (for debugging and tests)."""

    beam_first: int
    beam_last: int
    accepted: bool
    reason: str
    extra: dict[str, float] = field(default_factory=dict)


def _moving_mean(r: FloatArray, k: int) -> FloatArray:
    if k <= 1 or r.size < k:
        return r
    c = np.cumsum(np.concatenate([[0.0], r]))
    core = (c[k:] - c[:-k]) / k
    h = k // 2
    out = np.empty_like(r)
    out[h : h + core.size] = core
    out[:h] = core[0]
    out[h + core.size :] = core[-1]
    return out


def _median(a: npt.NDArray[np.float32]) -> float:
    n = a.size
    part = np.partition(a, n // 2)
    if n % 2:
        return float(part[n // 2])
    return 0.5 * (float(part[n // 2]) + float(np.max(part[: n // 2])))


def nearest_point(angle_rad: FloatArray, range_m: FloatArray, front_depth_m: float) -> tuple[float, float]:
    """Robust nearest point of a convex body seen as consecutive beams ``(angle_rad, range_m)`` (N,).

    Returns ``(range_m, bearing_rad)`` of the vertex of a parabola fitted to the front window (module
    docstring, step 4). With fewer than 5 beams it falls back to the median-smoothed minimum.
    """
    n = range_m.size
    if n < 5:
        k = int(np.argmin(range_m))
        return float(np.median(range_m)) if n < 3 else float(np.min(range_m)), float(angle_rad[k])
    k = max(3, (n // 10) | 1)
    s = _moving_mean(range_m, k)
    i0 = int(s.argmin())
    limit = s[i0] + front_depth_m
    # the contiguous run around i0 where the smoothed range is within front_depth_m of its minimum: from
    # the nearest beam outside it (not <= limit, NaN included) on either side (1-D: nonzero()[0] is
    # np.flatnonzero's)
    outside = ~(s <= limit)
    left = outside[:i0].nonzero()[0]
    right = outside[i0 + 1 :].nonzero()[0]
    lo = int(left[-1]) + 1 if left.size else 0
    hi = i0 + int(right[0]) if right.size else n - 1
    while hi - lo + 1 < 5:  # too narrow to fit a parabola: widen
        if lo > 0:
            lo -= 1
        if hi - lo + 1 < 5 and hi < n - 1:
            hi += 1
    x = angle_rad[lo : hi + 1] - angle_rad[i0]
    y = range_m[lo : hi + 1]
    c0, c1, c2 = fit_parabola(x, y)
    xlo, xhi = float(min(x[0], x[-1])), float(max(x[0], x[-1]))
    if c2 > 0:
        xv = min(max(-c1 / (2 * c2), xlo), xhi)
    else:  # no curvature (flat or noisy): the lower end of the fitted line/curve in the window
        xv = xlo if (c0 + c1 * xlo + c2 * xlo * xlo) < (c0 + c1 * xhi + c2 * xhi * xhi) else xhi
    return c0 + c1 * xv + c2 * xv * xv, float(angle_rad[i0] + xv)


def _dist_to_marked(idx: npt.NDArray[np.intp], marked: npt.NDArray[np.intp]) -> npt.NDArray[np.intp]:
    """Per ``idx`` (sorted): index distance to the nearest of ``marked`` (sorted); large if none."""
    if marked.size == 0:
        return np.full(idx.size, 1 << 30, dtype=np.intp)
    j = np.searchsorted(marked, idx)
    right = marked[np.minimum(j, marked.size - 1)]
    left = marked[np.maximum(j - 1, 0)]
    return np.asarray(np.minimum(np.abs(right - idx), np.abs(idx - left)), dtype=np.intp)


@dataclass(frozen=True)
class ScanClusters:
    """The valid beams of a scan split at range jumps and gaps (module docstring, step 1).

    Attributes:
        vidx: (V,) scan indices of the valid beams; range_m: (V,) their ranges.
        gap: (V-1,) True where more than ``max_gap_beams`` invalid beams separate neighbours.
        starts, ends: (C,) cluster bounds as positions into ``vidx`` (end exclusive).
        labels: (V,) cluster number of every valid beam.
    """

    vidx: npt.NDArray[np.intp]
    range_m: FloatArray
    gap: npt.NDArray[np.bool_]
    starts: npt.NDArray[np.intp]
    ends: npt.NDArray[np.intp]
    labels: npt.NDArray[np.intp]

    def points(self, scan: LaserScan, k: int) -> tuple[FloatArray, FloatArray]:
        """Angles (radians) and ranges (metres) of cluster ``k``'s beams."""
        s, e = int(self.starts[k]), int(self.ends[k])
        a = np.asarray(scan.angle_min + scan.angle_increment * self.vidx[s:e], dtype=np.float64)
        return a, self.range_m[s:e]


def cluster_scan(scan: LaserScan, config: FusionConfig) -> ScanClusters:
    """Split the scan's valid beams where ``|r_i+1 - r_i| > max(jump_abs_m, jump_rel * r)`` or at gaps."""
    vidx = np.flatnonzero(scan.valid).astype(np.intp)
    r_all = scan.ranges[vidx]
    dr = np.abs(np.diff(r_all))
    thr = np.maximum(config.jump_abs_m, config.jump_rel * np.minimum(r_all[1:], r_all[:-1]))
    gap = np.diff(vidx) > config.max_gap_beams + 1
    brk = (dr > thr) | gap
    starts = np.concatenate([[0], np.flatnonzero(brk) + 1]).astype(np.intp)
    ends = np.concatenate([starts[1:], [vidx.size]]).astype(np.intp)
    labels = np.cumsum(np.concatenate([[0], brk.astype(np.intp)])).astype(np.intp)
    return ScanClusters(vidx, r_all, gap, starts, ends, labels)


def _chord(scan: LaserScan, vidx: npt.NDArray[np.intp], r_all: FloatArray, s: int, e: int) -> float:
    """Distance (m) between the first and the last point of valid positions ``[s, e)``."""
    a0 = scan.angle_min + scan.angle_increment * float(vidx[s])
    a1 = scan.angle_min + scan.angle_increment * float(vidx[e - 1])
    r0, r1 = float(r_all[s]), float(r_all[e - 1])
    return float(np.sqrt(max(r0 * r0 + r1 * r1 - 2 * r0 * r1 * np.cos(a1 - a0), 0.0)))


def _detection(
    scan: LaserScan,
    vidx: npt.NDArray[np.intp],
    r_all: FloatArray,
    s: int,
    e: int,
    temperature_c: float,
    n_core: int,
    width: float,
    config: FusionConfig,
) -> PersonDetection:
    r_c = r_all[s:e]
    a_c = np.asarray(scan.angle_min + scan.angle_increment * vidx[s:e], dtype=np.float64)
    x_c = r_c * np.cos(a_c)
    y_c = r_c * np.sin(a_c)
    rng, bearing = nearest_point(a_c, r_c, config.front_depth_m)
    return PersonDetection(
        range_m=rng,
        bearing_rad=bearing,
        temperature_c=temperature_c,
        width_m=width,
        centroid_laser=np.array([float(x_c.sum()) / x_c.size, float(y_c.sum()) / y_c.size]),
        beam_first=int(vidx[s]),
        beam_last=int(vidx[e - 1]),
        n_beams=e - s,
        n_core=n_core,
        raw_min_range_m=float(np.min(r_c)),
    )


def detect_persons(
    scan: LaserScan,
    beams: ProjectedBeams,
    config: FusionConfig,
    px_per_beam: float,
    verdicts: list[ClusterVerdict] | None = None,
    clusters: ScanClusters | None = None,
) -> list[PersonDetection]:
    """Persons on the scan line (module docstring), sorted by range.

    Args:
        scan: the whole scan (clusters use all its valid beams).
        beams: the scan's in-view beams with temperatures (:class:`ProjectedBeams`).
        config: thresholds (:class:`lasertherm.fusion.pipeline.FusionConfig`).
        px_per_beam: image pixels per beam step (``fx * |angle_increment|``), converts ``halo_px``/``rim_px``.
        verdicts: if given, a :class:`ClusterVerdict` is appended for every warm cluster examined.
        clusters: the scan's :func:`cluster_scan` if already computed.
    """
    if beams.size == 0:
        return []
    band_lo, band_hi = config.band_c
    t = beams.temperature_c
    with np.errstate(invalid="ignore"):
        warm = (t >= band_lo) & (t <= band_hi)
        hot = t > band_hi
    if not np.any(warm):
        return []

    cl = clusters if clusters is not None else cluster_scan(scan, config)
    vidx, r_all, gap, starts, ends, labels = cl.vidx, cl.range_m, cl.gap, cl.starts, cl.ends, cl.labels

    pos = np.searchsorted(vidx, beams.index)  # in-view beams are valid, so this is exact
    lab = labels[pos]

    halo_beams = int(np.ceil(config.halo_px / max(px_per_beam, 1e-9)))
    rim_beams = int(np.ceil(config.rim_px / max(px_per_beam, 1e-9)))
    near_hot = _dist_to_marked(beams.index, beams.index[hot]) <= rim_beams

    persons: list[PersonDetection] = []
    for L in np.unique(lab[warm]):
        s, e = int(starts[L]), int(ends[L])
        in_c = lab == L
        n_in = int(np.count_nonzero(in_c))
        first_beam, last_beam = int(vidx[s]), int(vidx[e - 1])

        def verdict(
            ok: bool, reason: str, first: int = first_beam, last: int = last_beam, **kw: float
        ) -> None:
            if verdicts is not None:
                verdicts.append(ClusterVerdict(first, last, ok, reason, dict(kw)))

        hot_frac = float(np.count_nonzero(hot & in_c)) / n_in
        if hot_frac > config.max_hot_fraction:
            verdict(False, "too hot", hot_fraction=hot_frac)
            continue
        core = in_c & ~near_hot
        p = pos[in_c]
        # halo: ends of the cluster that border a nearer cluster
        if s > 0 and not gap[s - 1] and r_all[s - 1] < r_all[s]:
            core[in_c] &= (p - s) >= halo_beams
        if e < vidx.size and not gap[e - 1] and r_all[e] < r_all[e - 1]:
            core[in_c] &= (e - 1 - p) >= halo_beams
        n_core = int(np.count_nonzero(core))
        if n_core < config.min_core_beams:
            verdict(False, "halo/rim only", n_core=n_core)
            continue
        warm_core = core & warm
        frac = float(np.count_nonzero(warm_core)) / n_core
        width = _chord(scan, vidx, r_all, s, e)
        if frac >= config.warm_fraction and config.min_width_m <= width <= config.max_width_m:
            verdict(True, "person", width_m=width, warm_fraction=frac)
            persons.append(_detection(scan, vidx, r_all, s, e, _median(t[warm_core]), n_core, width, config))
            continue
        # The whole cluster is no person; a person may still stand in it, merged with the background at a
        # small range step (against a wall, far away): look for warm runs that bulge out of the cluster.
        found = False
        p_warm = pos[warm_core]
        if p_warm.size >= config.min_core_beams:
            splits = np.flatnonzero(np.diff(p_warm) > config.run_gap_beams + 1)
            for run in np.split(p_warm, splits + 1):
                if run.size < config.min_core_beams:
                    continue
                rs, re_ = int(run[0]), int(run[-1]) + 1
                w_run = _chord(scan, vidx, r_all, rs, re_)
                if not (config.min_width_m <= w_run <= config.max_width_m):
                    continue
                m = max(config.min_core_beams, (re_ - rs) // 2)
                around = np.concatenate([r_all[max(s, rs - m) : rs], r_all[re_ : min(e, re_ + m)]])
                if around.size < config.min_core_beams:
                    continue
                det = _detection(scan, vidx, r_all, rs, re_, 0.0, int(run.size), w_run, config)
                assert det.range_m is not None
                bump = float(np.median(around)) - det.range_m
                if bump < config.min_bump_m:
                    continue
                in_run = warm_core & (pos >= rs) & (pos < re_)
                det.temperature_c = _median(t[in_run])
                verdict(
                    True, "person (warm run)", int(vidx[rs]), int(vidx[re_ - 1]), width_m=w_run, bump_m=bump
                )
                persons.append(det)
                found = True
        if not found:
            if frac < config.warm_fraction:
                verdict(False, "not warm", warm_fraction=frac)
            else:
                verdict(False, "implausible width", width_m=width)
    persons.sort(key=PersonDetection.sort_key)
    return persons
