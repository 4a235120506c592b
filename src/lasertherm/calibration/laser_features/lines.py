"""Step 4–5 helpers of the laser side: segments of a scan and straight lines through them.

Segmentation at depth jumps with slit joining (:func:`_segments`, :func:`_candidates`), total-least-squares
line fits in the scan plane (points (n, 2) metres, laser frame: centre (2,), unit direction (2,), RMS),
all splits of a segment in O(n) by prefix sums, robust refits, line–line and ray–line intersections.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.laser_features.observation import LaserFeatureConfig

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class _Segment:
    idx: IntArray  # positions in the (rolled) beam order
    xy: Array  # (n, 2)


def _segments(r: Array, ang: Array, angle_increment: float, cfg: LaserFeatureConfig) -> list[_Segment]:
    valid = np.flatnonzero(np.isfinite(r))
    if valid.size == 0:
        return []
    xy = np.stack([r[valid] * np.cos(ang[valid]), r[valid] * np.sin(ang[valid])], axis=1)
    step = np.diff(valid)
    dist = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    rr = r[valid]
    thr = np.maximum(cfg.jump_min, cfg.jump_beams * np.minimum(rr[:-1], rr[1:]) * abs(angle_increment))
    breaks = np.flatnonzero((step > 3) | (dist > thr * np.maximum(step, 1)))
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [valid.size]])
    return [_Segment(valid[s:e], xy[s:e]) for s, e in zip(starts, ends, strict=True) if e - s >= 2]


def _candidates(
    segs: list[_Segment], r: Array, angle_increment: float, cfg: LaserFeatureConfig, slit: float = 0.0
) -> list[_Segment]:
    """Every segment, and every pair joined across a slit (beams seeing farther / nothing in between).

    Two segments are joined if the gap between them is at most ``max(max_gap_beams, beams(slit_allow))``
    beams and ``max(max_gap_distance, slit_allow)`` metres, where ``slit_allow = slit_margin * slit +
    slit_extra`` for the target's hinge slit ``slit`` (0: no slit) and ``beams(d) = d / (r |da|) + 3`` at
    the nearer end's range ``r`` (two mixed pixels and rounding)."""
    out = list(segs)
    allow = cfg.slit_margin * slit + cfg.slit_extra if slit > 0 else 0.0
    max_dist = max(cfg.max_gap_distance, allow)
    never = cfg.max_gap_beams
    if allow > 0:
        never = max(never, int(np.ceil(allow / (max(cfg.range_min, 0.05) * abs(angle_increment)))) + 3)
    for i, a in enumerate(segs):
        for b in segs[i + 1 :]:
            gap = int(b.idx[0] - a.idx[-1])
            if gap > never:
                break
            near = min(r[a.idx[-1]], r[b.idx[0]])
            limit = cfg.max_gap_beams
            if allow > 0:
                limit = max(limit, int(np.ceil(allow / (near * abs(angle_increment)))) + 3)
            if gap > limit:
                continue
            if np.linalg.norm(b.xy[0] - a.xy[-1]) > max_dist:
                continue
            between = r[a.idx[-1] + 1 : b.idx[0]]
            with np.errstate(invalid="ignore"):
                if np.any(np.isfinite(between) & (between < near + cfg.jump_min)):
                    continue  # something nearer in between: not a slit
            out.append(_Segment(np.concatenate([a.idx, b.idx]), np.concatenate([a.xy, b.xy])))
    return out


def _tls_sse_prefix(xy: Array) -> tuple[Array, Array]:
    """SSE of the TLS line through ``xy[:k]`` for every k (index k), and through ``xy[k:]``."""
    n = xy.shape[0]
    x, y = xy[:, 0] - xy[:, 0].mean(), xy[:, 1] - xy[:, 1].mean()

    def sse(cx: Array, cy: Array, cxx: Array, cxy: Array, cyy: Array, cnt: Array) -> Array:
        with np.errstate(invalid="ignore", divide="ignore"):
            sxx = cxx - cx * cx / cnt
            syy = cyy - cy * cy / cnt
            sxy = cxy - cx * cy / cnt
            tr = sxx + syy
            det = sxx * syy - sxy * sxy
            lam = tr / 2 - np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
        return np.where(cnt >= 2, np.maximum(lam, 0.0), 0.0)

    z = np.zeros(1)
    cx = np.concatenate([z, np.cumsum(x)])
    cy = np.concatenate([z, np.cumsum(y)])
    cxx = np.concatenate([z, np.cumsum(x * x)])
    cxy = np.concatenate([z, np.cumsum(x * y)])
    cyy = np.concatenate([z, np.cumsum(y * y)])
    cnt = np.arange(n + 1, dtype=np.float64)
    left = sse(cx, cy, cxx, cxy, cyy, cnt)
    right = sse(cx[-1] - cx, cy[-1] - cy, cxx[-1] - cxx, cxy[-1] - cxy, cyy[-1] - cyy, n - cnt)
    return left, right


def fit_line(xy: Array) -> tuple[Array, Array, float]:
    """Total least squares line: ``(centroid (2,), unit direction (2,), rms orthogonal residual)``."""
    c = xy.mean(axis=0)
    d = xy - c
    _, _, vt = np.linalg.svd(d, full_matrices=False)
    direction = vt[0]
    res = d @ np.array([-direction[1], direction[0]])
    return c, direction, float(np.sqrt(np.mean(res * res)))


def _robust_line(xy: Array, sigmas: float = 3.0) -> tuple[Array, Array, float, BoolArray]:
    keep = np.ones(xy.shape[0], dtype=np.bool_)
    c, d, rms = fit_line(xy)
    for _ in range(3):
        nrm = np.array([-d[1], d[0]])
        res = np.abs((xy - c) @ nrm)
        mad = 1.4826 * float(np.median(res)) * 1.25 + 1e-4
        new = res <= sigmas * max(mad, rms * 0.5, 1e-4)
        if new.sum() < 3 or np.array_equal(new, keep):
            break
        keep = new
        c, d, rms = fit_line(xy[keep])
    return c, d, rms, keep


def _intersect_lines(c0: Array, d0: Array, c1: Array, d1: Array) -> Array | None:
    A = np.array([[d0[0], -d1[0]], [d0[1], -d1[1]]])
    if abs(np.linalg.det(A)) < 1e-9:
        return None
    s = np.linalg.solve(A, c1 - c0)
    return np.asarray(c0 + s[0] * d0, dtype=np.float64)


def _ray_line(theta: float, c: Array, d: Array) -> Array | None:
    """Intersection of the ray ``t (cos theta, sin theta)``, t > 0, with the line ``c + s d``."""
    p = _intersect_lines(np.zeros(2), np.array([np.cos(theta), np.sin(theta)]), c, d)
    if p is None or p @ np.array([np.cos(theta), np.sin(theta)]) <= 0:
        return None
    return p
