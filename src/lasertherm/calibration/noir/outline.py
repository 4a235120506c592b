"""Step 2 of the NoIR method: the target's outline corners in the (inpainted) NoIR image.

:func:`find_outline`: a rough quadrilateral of the plates, then the sub-pixel outline by
:func:`lasertherm.calibration.thermal_target.detect_target` (edge profiles, straight sides in undistorted
coordinates, corners = side intersections), edge points near the painted-out line left out. Corners
``corners_uv`` (4, 2), distorted pixels, counter-clockwise.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.noir.config import NoirConfig
from lasertherm.calibration.noir.lines import _intersect, _segment_distance, _to_uv, _to_xy, fit_line_ransac
from lasertherm.calibration.thermal_target import (
    ThermalObservation,
    join_plates,
    quad_from_hull,
)
from lasertherm.geometry.camera import CameraModel

Array = npt.NDArray[np.float64]


def _rough_outline(
    painted: Array, keep: npt.NDArray[np.bool_], min_area_px: float, rng: np.random.Generator
) -> Array | None:
    """(4, 2) rough outline corners (counter-clockwise as displayed) of the brightest large blob.

    The convex hull of the whole contour, simplified to a quadrilateral, gives the sides roughly; then each
    side is refitted (RANSAC line) to the contour points nearest to it where ``keep`` (away from the painted-
    out line, where inpainting may have left a flag sticking out of the outline), and the corners are the
    intersections — so a corner the line passes through is found by extending its two sides."""
    bg = float(np.median(painted))
    hot = float(np.percentile(painted, 99.5))
    blob0 = (painted > (bg + hot) / 2.0).astype(np.uint8)
    blob = np.asarray(
        cv2.morphologyEx(blob0, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))),
        np.uint8,
    )
    n_lab, labels, stats, _ = cv2.connectedComponentsWithStats(blob, connectivity=8)
    if n_lab < 2:
        return None
    lab = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[lab, cv2.CC_STAT_AREA] < min_area_px:
        return None
    # a hinge slit separates the two plates: join them, and take the hull of both contours
    joined = join_plates(labels, stats, lab)
    contours, _ = cv2.findContours(joined, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    big = max(cv2.contourArea(c) for c in contours)
    c = np.concatenate([c.reshape(-1, 2) for c in contours if cv2.contourArea(c) >= 0.2 * big])
    quad = quad_from_hull(c)
    if quad is None:
        return None
    pts = c[keep[c[:, 1], c[:, 0]]].astype(np.float64)
    for max_dist in (20.0, 6.0, 3.0):
        dists = np.stack([_segment_distance(pts, quad[i], quad[(i + 1) % 4]) for i in range(4)], axis=1)
        side = np.argmin(dists, axis=1)
        lines = []
        for i in range(4):
            p = pts[(side == i) & (dists[np.arange(len(pts)), side] < max_dist)]
            if p.shape[0] < 6:
                return quad
            cl, dl, _ = fit_line_ransac(p, 1.5, rng, 100)
            lines.append((cl, dl))
        new = []
        for i in range(4):
            hit = _intersect(lines[(i - 1) % 4][0], lines[(i - 1) % 4][1], lines[i][0], lines[i][1])
            if hit is None:
                return quad
            new.append(hit[0])
        quad = np.asarray(new)
    return quad


def _side_edge_points(
    img32: npt.NDArray[np.float32],
    near_line: npt.NDArray[np.bool_],
    a: Array,
    b: Array,
    centre: Array,
    *,
    shrink: float,
    cfg: NoirConfig,
) -> tuple[list[Array], list[float], list[float]] | None:
    """Sub-pixel edge points (px) along the outline side ``a`` → ``b`` (px; ``centre`` inside the outline):
    per profile across the side the single crossing of its local mid level, none near the painted-out line
    or the image border; with the inside and outside levels of each profile used. None if the side is
    shorter than 20 px."""
    h, w = img32.shape
    length = float(np.linalg.norm(b - a))
    if length < 20:
        return None
    # profile half-length: at most profile_half_px, less on a small (far) target
    half_px = shrink * min(cfg.profile_half_px, max(4.0, 0.12 * length))
    s = np.arange(-half_px, half_px + 1e-9, 0.25)
    t_dir = (b - a) / length
    nrm = np.array([-t_dir[1], t_dir[0]])
    if nrm @ ((a + b) / 2 - centre) < 0:
        nrm = -nrm  # outward
    ex = max(0.08, (half_px + 2.0) / length)  # profiles off the neighbouring sides
    ts = np.linspace(ex, 1 - ex, max(int(length * (1 - 2 * ex)), 8))
    base = a[None] + ts[:, None] * (b - a)[None]
    pts = base[:, None, :] + s[None, :, None] * nrm[None, None, :]
    prof = cv2.remap(
        img32,
        pts[..., 0].astype(np.float32),
        pts[..., 1].astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).astype(np.float64)
    q = max(len(s) // 4, 2)
    t_in = np.median(prof[:, :q], axis=1)
    t_out = np.median(prof[:, -q:], axis=1)
    f = prof - ((t_in + t_out) / 2.0)[:, None]
    found: list[Array] = []
    t_in_used: list[float] = []
    t_out_used: list[float] = []
    for j in range(len(ts)):
        if t_in[j] - t_out[j] < cfg.noir_target.min_contrast_k:
            continue
        idx = np.flatnonzero((f[j, :-1] > 0) & (f[j, 1:] <= 0))
        if idx.size != 1:
            continue  # no clean single edge (the line, a neighbouring object)
        k = int(idx[0])
        sc = s[k] + f[j, k] / (f[j, k] - f[j, k + 1]) * (s[k + 1] - s[k])
        p = base[j] + sc * nrm
        iu, iv = round(p[0]), round(p[1])
        if not (2 <= p[0] <= w - 3 and 2 <= p[1] <= h - 3) or near_line[iv, iu]:
            continue
        found.append(p)
        t_in_used.append(float(t_in[j]))
        t_out_used.append(float(t_out[j]))
    return found, t_in_used, t_out_used


def _fit_side_line(
    found: list[Array], camera: CameraModel, rng: np.random.Generator, cfg: NoirConfig
) -> tuple[Array, float, Array, Array] | None:
    """A straight line through a side's edge points (px) in undistorted normalised coordinates (RANSAC +
    TLS): ``(line (3,) a x + b y + c = 0 with (a, b) unit, σ px, inlier uv, inlier xy)``; None if fewer than
    ``min_line_points`` inliers."""
    uv = np.asarray(found)
    xy = _to_xy(camera, uv)
    c, d, inl = fit_line_ransac(xy, 0.5 / camera.fx, rng, 100)
    if inl.sum() < cfg.min_line_points:
        return None
    nl = np.array([-d[1], d[0]])
    line = np.array([nl[0], nl[1], -(nl @ c)])
    sig = float(np.sqrt(np.mean(((xy[inl] - c) @ nl) ** 2))) * camera.fx
    return line, sig, uv[inl], xy[inl]


def _corners_uv(lines: Array, camera: CameraModel) -> Array | None:
    """Corners (4, 2) px: intersections of adjacent side lines (4, 3) in ``xy``; None if two are parallel
    or a corner does not project."""
    corners_xy = np.zeros((4, 2))
    for i in range(4):
        pc = np.cross(lines[(i - 1) % 4], lines[i])
        if abs(pc[2]) < 1e-12:
            return None
        corners_xy[i] = pc[:2] / pc[2]
    corners_uv = _to_uv(camera, corners_xy)
    if not np.all(np.isfinite(corners_uv)):
        return None
    return corners_uv


def find_outline(
    painted: npt.ArrayLike, camera: CameraModel, mask: npt.ArrayLike, config: NoirConfig | None = None
) -> ThermalObservation | None:
    """The target's outline in a NoIR image whose scan line was painted out (``mask`` 255 on the line).

    Like :func:`lasertherm.calibration.thermal_target.detect_target`, but aware of the painted-out line
    (inpainting rounds the plate edges where the line crossed them): (1) rough quadrilateral from the bright
    blob's contour (:func:`_rough_outline`); (2) per side, sub-pixel edge points at
    the crossing of the profile's *local* mid level (each plate and each background has its own brightness),
    none within ``edge_clearance_px`` of the line; (3) robust straight-line fits in undistorted normalised
    coordinates, corners = intersections; (2)–(3) twice, the second time around the refined sides."""
    cfg = config or NoirConfig()
    img = np.asarray(painted, dtype=np.float64)
    m = np.asarray(mask, dtype=np.uint8)
    r = max(int(np.ceil(cfg.edge_clearance_px)), 1)
    near_line = cv2.dilate(m, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))) > 0
    quad = _rough_outline(img, ~near_line, cfg.noir_target.min_area_px, np.random.default_rng(cfg.seed))
    if quad is None:
        return None
    img32 = cv2.GaussianBlur(img, (0, 0), 0.7).astype(np.float32)
    rng = np.random.default_rng(cfg.seed)
    corners_uv = quad
    lines = np.zeros((4, 3))
    edge_uv: list[Array] = []
    edge_xy: list[Array] = []
    sig = np.zeros(4)
    t_in_all: list[float] = []
    t_out_all: list[float] = []
    for shrink in (1.0, 0.5):
        centre = corners_uv.mean(axis=0)
        edge_uv, edge_xy, t_in_all, t_out_all = [], [], [], []
        for i in range(4):
            side = _side_edge_points(
                img32, near_line, corners_uv[i], corners_uv[(i + 1) % 4], centre, shrink=shrink, cfg=cfg
            )
            if side is None:
                return None
            found, t_in_side, t_out_side = side
            t_in_all.extend(t_in_side)
            t_out_all.extend(t_out_side)
            fitted = _fit_side_line(found, camera, rng, cfg) if len(found) >= cfg.min_line_points else None
            if fitted is None:
                return None
            lines[i], sig[i], uv_inl, xy_inl = fitted
            edge_uv.append(uv_inl)
            edge_xy.append(xy_inl)
        refined = _corners_uv(lines, camera)
        if refined is None:
            return None
        corners_uv = refined
    t_in_m, t_out_m = float(np.median(t_in_all)), float(np.median(t_out_all))
    return ThermalObservation(
        stamp_ns=0,
        corners_uv=corners_uv,
        edge_xy=tuple(edge_xy),
        edge_uv=tuple(edge_uv),
        lines_xy=lines,
        edge_sigma_px=sig,
        level_c=(t_in_m + t_out_m) / 2.0,
        inside_c=t_in_m,
        outside_c=t_out_m,
    )
