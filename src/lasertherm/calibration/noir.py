"""The paper's NoIR-assisted extrinsic calibration (§3.3.2–3.3.3), automated.

A helper NoIR camera (no infrared filter, next to the thermal camera) sees the laser's scan line on the V
target. Per still pose:

1. **NoIR image** (mean of the pose's frames): CLAHE histogram equalisation, then the scan line as a *ridge*:
   the multi-scale, scale-normalised Hessian ridge strength ``max_σ σ² max(0, −λ_min(H_σ))`` (robust to the
   stripe's width), column-wise maxima with a parabolic sub-pixel peak (robust to gaps: no peak, no point).
2. The line is **painted out** of the (raw, not equalised) image with ``cv2.inpaint`` — masking it would cut
   the plates in two, and it is as bright on far walls as on the target — and the plates' outline corners are
   found on the inpainted image by :func:`lasertherm.calibration.thermal_target.detect_target` (sub-pixel
   edge profiles, straight-line fits in undistorted coordinates, corners = line intersections). The same
   detector finds the outline corners in the thermal image.
3. The ridge points **on the target alone** (inside the outline) are undistorted and split at the hinge (the
   outline diagonal that the scan line crosses, the more upright one if both); per half a straight line is
   fitted by RANSAC then total least squares on the inliers. The intersections of each half's line with its
   outer edge, and with the hinge diagonal (the apex: the mean of the two halves' hinge crossings), are the
   three image points of the pose. A crossing at a grazing angle (below ``min_crossing_angle_deg``) is
   dropped.
4. **NoIR → thermal.** ``mapping="affine"`` is the paper's way: per triangle half, ``cv2.getAffineTransform``
   from the half's three outline corners in the NoIR image to the same corners in the thermal image (raw
   pixels), applied to that half's crossings (the apex, on the hinge both halves share, maps identically by
   both). ``mapping="homography"`` is the better-founded one: a plate is a plane, and between two pinhole
   views a plane induces a homography — exactly, in *undistorted* coordinates. A triangle has only three
   corners (a homography needs four), so the homography is taken as the plane-induced one
   ``H = R + t mᵀ`` (Hartley & Zisserman §13.1) with the rig's relative pose ``(R, t)`` from the essential
   matrix of all outline corners of all poses (``cv2.findEssentialMat`` + ``cv2.recoverPose``; the NoIR–
   thermal rig is rigid) and the plane ``m = n / d`` from the plate's three corners (linear least squares).
   ``(R, t)`` is then refined so that every plate's homography transfers its corners (Levenberg–Marquardt).
   The affine map is exact only at the three corners; it ignores both lens distortions and perspective.
5. The laser side (:func:`lasertherm.calibration.laser_features.detect_v`, shared with the target method)
   gives the three 3D edge points (first end, apex, last end) of the averaged scan; they are paired with the
   image points by their left-to-right order in the image (projected with the rough mount guess).
6. :func:`lasertherm.calibration.pnp.solve_pnp` over the pairs of all poses (RANSAC + LM refinement).

Frames: ``uv`` distorted pixels, ``xy`` undistorted normalised coordinates ``(X/Z, Y/Z)`` of the named
camera, laser points in the laser frame (metres). Pure: no file IO.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt
from scipy import ndimage
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from lasertherm.calibration.extrinsics import ExtrinsicsResult, PoseData
from lasertherm.calibration.laser_features import (
    NOMINAL_T_CAMERA_LASER,
    LaserFeatureConfig,
    VObservation,
    detect_v,
)
from lasertherm.calibration.pnp import PnPConfig, PnPResult, solve_pnp
from lasertherm.calibration.still_poses import StillPose, StillPoseConfig, find_still_poses
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import (
    ThermalObservation,
    ThermalTargetConfig,
    detect_target,
    join_plates,
    quad_from_hull,
)
from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import Image, LaserScan, ThermalFrame

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Mapping = Literal["affine", "homography"]


@dataclass(frozen=True)
class NoirConfig:
    """Settings of the NoIR method (pixels of the named image, degrees where ``_deg``).

    Attributes:
        clahe_clip, clahe_tile: CLAHE clip limit and tile grid.
        ridge_scales: Gaussian scales (px) of the Hessian ridge filter.
        ridge_rel: a ridge point needs at least this fraction of the stripe's typical strength.
        ridge_symmetry: the intensity drop on the ridge's weaker side must be at least this fraction of the
            drop on its stronger side (a line falls off on both sides, a plate's edge on one).
        ridge_min_run: ridge points must form chains spanning at least this many columns.
        mask_sigmas, mask_extra_px: inpainting mask half-width ``mask_sigmas · σ_best + mask_extra_px``
            (a Gaussian stripe of σ_s peaks at ``σ_best = √2 σ_s``: 2.2 σ_best ≈ 3 σ_s).
        edge_clearance_px: outline edge points closer than this to the inpainted line are not used.
        profile_half_px: half-length of the edge profiles of the NoIR outline (first pass; half of it next).
        inpaint_radius: ``cv2.inpaint`` neighbourhood (px).
        outline_margin_px: ridge points closer than this to the outline are not used for the line fits.
        line_ransac_px, line_ransac_iterations: RANSAC of the per-half line fits.
        min_line_points: fewest ridge points per half.
        min_crossing_angle_deg: a crossing of the scan line with an edge at a smaller angle is dropped.
        mapping: ``affine`` (the paper) or ``homography`` (plane-induced, undistorted).
        pnp: settings of the final PnP.
        seed: RANSAC seed (deterministic).
    """

    clahe_clip: float = 2.0
    clahe_tile: int = 8
    ridge_scales: tuple[float, ...] = (1.5, 2.5, 4.0, 6.0)
    ridge_rel: float = 0.25
    ridge_symmetry: float = 0.4
    ridge_min_run: int = 8
    mask_sigmas: float = 2.2
    mask_extra_px: float = 2.0
    edge_clearance_px: float = 4.0
    profile_half_px: float = 16.0
    inpaint_radius: int = 5
    outline_margin_px: float = 4.0
    line_ransac_px: float = 1.5
    line_ransac_iterations: int = 200
    min_line_points: int = 8
    min_crossing_angle_deg: float = 12.0
    mapping: Mapping = "homography"
    pnp: PnPConfig = field(default_factory=PnPConfig)
    laser: LaserFeatureConfig = field(default_factory=LaserFeatureConfig)
    thermal: ThermalTargetConfig = field(default_factory=ThermalTargetConfig)
    noir_target: ThermalTargetConfig = field(
        default_factory=lambda: ThermalTargetConfig(min_contrast_k=4.0, min_area_px=200.0)
    )
    still: StillPoseConfig = field(default_factory=StillPoseConfig)
    T_camera_laser_guess: RigidTransform = NOMINAL_T_CAMERA_LASER
    seed: int = 0


# ---- 1. the scan line as a ridge ------------------------------------------------------------------------


def equalize(gray: npt.ArrayLike, config: NoirConfig | None = None) -> npt.NDArray[np.uint8]:
    """CLAHE-equalised 8-bit copy of a gray image (uint8 or uint16 / float, rescaled to 0..255 first)."""
    cfg = config or NoirConfig()
    g = np.asarray(gray)
    if g.dtype != np.uint8:
        f = np.asarray(g, dtype=np.float64)
        lo, hi = float(np.nanmin(f)), float(np.nanmax(f))
        g = np.clip(np.rint((f - lo) / max(hi - lo, 1e-9) * 255.0), 0, 255).astype(np.uint8)
    clahe = cv2.createCLAHE(clipLimit=cfg.clahe_clip, tileGridSize=(cfg.clahe_tile, cfg.clahe_tile))
    return np.asarray(clahe.apply(g), dtype=np.uint8)


@dataclass(frozen=True)
class RidgePoints:
    """Ridge (scan line) points of an image.

    Attributes:
        uv: (N, 2) sub-pixel positions, distorted pixels.
        strength: (N,) scale-normalised ridge strength.
        scale: (N,) the Gaussian scale (px) at which the strength peaked (≈ the stripe's width).
    """

    uv: Array
    strength: Array
    scale: Array


def ridge_strength(image: npt.ArrayLike, scales: Sequence[float]) -> tuple[Array, Array]:
    """Scale-normalised bright-ridge strength ``max_σ σ² max(0, −λ_min)`` and the arg-max scale, (H, W) each.

    ``λ_min`` is the smaller eigenvalue of the Hessian of the image smoothed with a Gaussian of σ."""
    img = np.asarray(image, dtype=np.float64)
    best = np.zeros_like(img)
    best_s = np.zeros_like(img)
    for s in scales:
        ixx = ndimage.gaussian_filter(img, s, order=(0, 2))
        iyy = ndimage.gaussian_filter(img, s, order=(2, 0))
        ixy = ndimage.gaussian_filter(img, s, order=(1, 1))
        lam = (ixx + iyy) / 2.0 - np.sqrt(((ixx - iyy) / 2.0) ** 2 + ixy**2)
        r = s * s * np.maximum(-lam, 0.0)
        upd = r > best
        best = np.where(upd, r, best)
        best_s = np.where(upd, s, best_s)
    return best, best_s


def find_ridge_points(
    image: npt.ArrayLike, config: NoirConfig | None = None, mask: npt.ArrayLike | None = None
) -> RidgePoints:
    """Scan-line points: per column, the local maxima (along v) of the ridge strength above the threshold.

    The threshold is ``ridge_rel`` times the median of the per-column maxima that belong to the stripe (the
    upper half of them), so it adapts to the stripe's brightness; ``mask`` (H, W) limits the search."""
    cfg = config or NoirConfig()
    R, S = ridge_strength(image, cfg.ridge_scales)
    if mask is not None:
        R = np.where(np.asarray(mask, dtype=bool), R, 0.0)
    colmax = R.max(axis=0)
    pos = colmax[colmax > 0]
    if pos.size == 0:
        return RidgePoints(np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    typical = float(np.median(pos[pos >= np.median(pos)]))
    thr = cfg.ridge_rel * typical
    up = np.zeros_like(R)
    dn = np.zeros_like(R)
    up[1:] = R[:-1]
    dn[:-1] = R[1:]
    peak = (thr < R) & (up <= R) & (dn < R)
    peak[0] = False
    peak[-1] = False
    vs, us = np.nonzero(peak)
    # a line is darker on both sides; a step edge (a plate's border) also has a ridge response, but on one
    # side it stays bright: keep peaks whose smaller side drop is at least ``ridge_symmetry`` of the larger
    img = np.asarray(ndimage.gaussian_filter(np.asarray(image, dtype=np.float64), 1.0), dtype=np.float64)
    k = np.ceil(2.0 * S[vs, us] + 1.0).astype(np.int64)
    h = img.shape[0]
    top = img[np.clip(vs - k, 0, h - 1), us]
    bot = img[np.clip(vs + k, 0, h - 1), us]
    mid = img[vs, us]
    d_lo = np.minimum(mid - top, mid - bot)
    d_hi = np.maximum(mid - top, mid - bot)
    sym = (d_lo > 0) & (d_lo >= cfg.ridge_symmetry * d_hi)
    vs, us = vs[sym], us[sym]
    # a line runs on: keep peaks in chains (8-connected) spanning at least ``ridge_min_run`` columns —
    # drops the isolated responses of the plates' corner tips and of noise
    chain = np.zeros(R.shape, np.uint8)
    chain[vs, us] = 1
    _, lab, stats, _ = cv2.connectedComponentsWithStats(chain, connectivity=8)
    long_enough = stats[:, cv2.CC_STAT_WIDTH] >= cfg.ridge_min_run
    keep = long_enough[lab[vs, us]]
    vs, us = vs[keep], us[keep]
    r0, r1, r2 = R[vs - 1, us], R[vs, us], R[vs + 1, us]
    den = r0 - 2 * r1 + r2
    off = np.where(np.abs(den) > 1e-12, 0.5 * (r0 - r2) / np.where(np.abs(den) > 1e-12, den, 1.0), 0.0)
    off = np.clip(off, -0.5, 0.5)
    uv = np.stack([us.astype(np.float64), vs + off], axis=1)
    return RidgePoints(uv, r1.astype(np.float64), S[vs, us].astype(np.float64))


def line_mask(ridge: RidgePoints, shape: tuple[int, int], config: NoirConfig | None = None) -> Array:
    """(H, W) uint8 mask (255 = scan line) of discs of half-width ``mask_sigmas · scale + mask_extra_px``."""
    cfg = config or NoirConfig()
    m = np.zeros(shape, dtype=np.uint8)
    for (u, v), s in zip(ridge.uv, ridge.scale, strict=True):
        rad = int(np.ceil(cfg.mask_sigmas * s + cfg.mask_extra_px))
        cv2.circle(m, (round(u), round(v)), rad, 255, -1)
    return m  # type: ignore[return-value]


def paint_out_line(gray: npt.ArrayLike, mask: npt.ArrayLike, radius: int = 5) -> npt.NDArray[np.uint8]:
    """The image with the masked scan line inpainted (``cv2.inpaint``, Telea), uint8."""
    g = np.asarray(gray)
    if g.dtype != np.uint8:
        g = np.clip(np.rint(np.asarray(g, dtype=np.float64)), 0, 255).astype(np.uint8)
    return np.asarray(cv2.inpaint(g, np.asarray(mask, dtype=np.uint8), radius, cv2.INPAINT_TELEA), np.uint8)


# ---- geometry helpers ------------------------------------------------------------------------------------


def _to_xy(camera: CameraModel, uv: Array) -> Array:
    # contiguous: OpenCV's fisheye bindings misread strided arrays
    return (
        camera.undistort_pixels(np.ascontiguousarray(uv, dtype=np.float64))
        if uv.shape[0]
        else np.zeros((0, 2))
    )


def _to_uv(camera: CameraModel, xy: Array) -> Array:
    uv, _ = camera.project(np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1))
    return uv


def fit_line_ransac(
    xy: Array, threshold: float, rng: np.random.Generator, iterations: int = 200
) -> tuple[Array, Array, BoolArray]:
    """Robust 2D line: RANSAC (two-point samples, inlier distance ``threshold``), then total least squares on
    the inliers, repeated once with the refined line. Returns ``(point, unit direction, inlier mask)``."""
    n = xy.shape[0]
    best = np.zeros(n, dtype=np.bool_)
    for _ in range(iterations):
        i, j = rng.choice(n, 2, replace=False)
        d = xy[j] - xy[i]
        ln = float(np.hypot(*d))
        if ln < 1e-12:
            continue
        nrm = np.array([-d[1], d[0]]) / ln
        inl = np.abs((xy - xy[i]) @ nrm) <= threshold
        if inl.sum() > best.sum():
            best = inl
    if best.sum() < 2:
        best = np.ones(n, dtype=np.bool_)
    c = xy.mean(axis=0)
    direction = np.array([1.0, 0.0])
    for _ in range(2):
        c = xy[best].mean(axis=0)
        _, _, vt = np.linalg.svd(xy[best] - c, full_matrices=False)
        direction = vt[0]
        nrm = np.array([-direction[1], direction[0]])
        new = np.abs((xy - c) @ nrm) <= threshold
        if new.sum() < 2 or np.array_equal(new, best):
            break
        best = new
    if direction[0] < 0:
        direction = -direction
    return c, direction, best


def _intersect(c0: Array, d0: Array, c1: Array, d1: Array) -> tuple[Array, float] | None:
    """Intersection of ``c0 + s d0`` and ``c1 + t d1``: ``(point, t)``; None if parallel."""
    A = np.array([[d0[0], -d1[0]], [d0[1], -d1[1]]])
    if abs(np.linalg.det(A)) < 1e-12:
        return None
    s, t = np.linalg.solve(A, c1 - c0)
    return c0 + s * d0, float(t)


def _angle(d0: Array, d1: Array) -> float:
    c = abs(float(d0 @ d1)) / (np.linalg.norm(d0) * np.linalg.norm(d1))
    return float(np.arccos(np.clip(c, 0.0, 1.0)))


def _inside_polygon(xy: Array, poly: Array, margin: float) -> BoolArray:
    """Points inside a convex polygon (any orientation), at least ``margin`` from every side."""
    n = poly.shape[0]
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    sgn = 1.0 if area > 0 else -1.0
    ok = np.ones(xy.shape[0], dtype=np.bool_)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        e = b - a
        cross = (e[0] * (xy[:, 1] - a[1]) - e[1] * (xy[:, 0] - a[0])) * sgn / np.hypot(*e)
        ok &= cross >= margin
    return ok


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


def _segment_distance(p: Array, a: Array, b: Array) -> Array:
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + t[:, None] * ab), axis=1), dtype=np.float64)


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
    h, w = img.shape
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
            a, b = corners_uv[i], corners_uv[(i + 1) % 4]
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
            found = []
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
                t_in_all.append(float(t_in[j]))
                t_out_all.append(float(t_out[j]))
            if len(found) < cfg.min_line_points:
                return None
            uv = np.asarray(found)
            xy = _to_xy(camera, uv)
            c, d, inl = fit_line_ransac(xy, 0.5 / camera.fx, rng, 100)
            if inl.sum() < cfg.min_line_points:
                return None
            nl = np.array([-d[1], d[0]])
            lines[i] = np.array([nl[0], nl[1], -(nl @ c)])
            sig[i] = float(np.sqrt(np.mean(((xy[inl] - c) @ nl) ** 2))) * camera.fx
            edge_uv.append(uv[inl])
            edge_xy.append(xy[inl])
        corners_xy = np.zeros((4, 2))
        for i in range(4):
            pc = np.cross(lines[(i - 1) % 4], lines[i])
            if abs(pc[2]) < 1e-12:
                return None
            corners_xy[i] = pc[:2] / pc[2]
        corners_uv = _to_uv(camera, corners_xy)
        if not np.all(np.isfinite(corners_uv)):
            return None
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


# ---- 2.–3. one NoIR image: outline, line per half, crossings -----------------------------------------------


@dataclass(frozen=True)
class NoirImageObservation:
    """What one (averaged) NoIR image shows.

    Attributes:
        outline: the target outline (corners ``corners_uv`` (4, 2), counter-clockwise) in the NoIR image.
        hinge: (2,) indices of the outline corners that are the hinge ends; the other two are the outer
            vertices.
        halves: per half ``h`` (0, 1): the outline corner indices ``(hinge_a, outer, hinge_b)`` of that
            triangle.
        line_xy: per half, ``(point (2,), direction (2,))`` of the fitted scan line, NoIR normalised.
        crossings_xy: (3, 2) image points in left-to-right order (outer crossing of the left half, apex,
            outer crossing of the right half), NoIR normalised; NaN rows where dropped.
        crossing_half: (3,) the half each crossing lies on (-1 for the apex, on both).
        crossing_angle_deg: (3,) angle between the scan line and the edge at each crossing.
        ridge_uv: (N, 2) all ridge points of the image (distorted pixels); used: those on the target.
        n_line_points: (2,) inliers of each half's line fit.
    """

    outline: ThermalObservation
    hinge: tuple[int, int]
    halves: tuple[tuple[int, int, int], tuple[int, int, int]]
    line_xy: tuple[tuple[Array, Array], tuple[Array, Array]]
    crossings_xy: Array
    crossing_half: npt.NDArray[np.int64]
    crossing_angle_deg: Array
    ridge_uv: Array
    n_line_points: tuple[int, int]
    inpainted: npt.NDArray[np.uint8] | None = None

    @property
    def corners_uv(self) -> Array:
        return self.outline.corners_uv


def observe_noir_image(
    gray: npt.ArrayLike, camera: CameraModel, config: NoirConfig | None = None, keep_images: bool = False
) -> NoirImageObservation:
    """Steps 1–3 on one NoIR image (uint8 or float, (H, W)). Raises :class:`CalibrationError` with the reason
    when the line or the target is not found."""
    cfg = config or NoirConfig()
    g = np.asarray(gray)
    if g.ndim != 2 or g.shape != (camera.height, camera.width):
        raise InputError(
            f"NoIR image has shape {g.shape} but the NoIR camera file is for {camera.width}x{camera.height}; "
            "use the NoIR camera's own file"
        )
    raw = np.asarray(g, dtype=np.float64)
    eq = equalize(g, cfg)
    ridge = find_ridge_points(eq, cfg)
    if ridge.uv.shape[0] < 2 * cfg.min_line_points:
        raise CalibrationError("no laser scan line in the NoIR image; record in the dark with the scanner on")
    mask = line_mask(ridge, g.shape, cfg)
    painted = paint_out_line(np.clip(np.rint(raw), 0, 255), mask, cfg.inpaint_radius)
    outline = find_outline(painted, camera, mask, cfg)
    if outline is None:
        raise CalibrationError("target plates not found in the NoIR image (too dark or out of view)")
    corners_xy = _to_xy(camera, outline.corners_uv)
    f = camera.fx
    # the scan line on the target alone
    ridge_xy = _to_xy(camera, ridge.uv)
    on = _inside_polygon(ridge_xy, corners_xy, cfg.outline_margin_px / f)
    pts = ridge_xy[on]
    if pts.shape[0] < 2 * cfg.min_line_points:
        raise CalibrationError("the scan line does not cross the target in the NoIR image")
    rng = np.random.default_rng(cfg.seed)
    c_all, d_all, _ = fit_line_ransac(pts, 3 * cfg.line_ransac_px / f, rng, cfg.line_ransac_iterations)
    nrm_all = np.array([-d_all[1], d_all[0]])
    # hinge = the diagonal whose ends lie on opposite sides of the line (the more upright one if both)
    cands = []
    for a, b in ((0, 2), (1, 3)):
        sa = (corners_xy[a] - c_all) @ nrm_all
        sb = (corners_xy[b] - c_all) @ nrm_all
        dd = corners_xy[b] - corners_xy[a]
        upright = abs(dd[1]) / (np.hypot(*dd) + 1e-12)
        cands.append((sa * sb < 0, upright, (a, b)))
    cands.sort(key=lambda c: (not c[0], -c[1]))
    if not cands[0][0]:
        raise CalibrationError("the scan line does not cross the target's hinge in the NoIR image")
    ha, hb = cands[0][2]
    outer = [k for k in range(4) if k not in (ha, hb)]
    # split the line points at the hinge
    hd = corners_xy[hb] - corners_xy[ha]
    side = hd[0] * (pts[:, 1] - corners_xy[ha][1]) - hd[1] * (pts[:, 0] - corners_xy[ha][0])
    o0_side = hd[0] * (corners_xy[outer[0]][1] - corners_xy[ha][1]) - hd[1] * (
        corners_xy[outer[0]][0] - corners_xy[ha][0]
    )
    lines: list[tuple[Array, Array]] = []
    n_in: list[int] = []
    for sel in (side * o0_side > 0, side * o0_side < 0):  # the half of outer[0], then of outer[1]
        p = pts[sel]
        if p.shape[0] < cfg.min_line_points:
            raise CalibrationError("too few scan-line points on one triangle of the target in the NoIR image")
        c, d, inl = fit_line_ransac(p, cfg.line_ransac_px / f, rng, cfg.line_ransac_iterations)
        if inl.sum() < cfg.min_line_points:
            raise CalibrationError("the scan line on one triangle is not straight in the NoIR image")
        lines.append((c, d))
        n_in.append(int(inl.sum()))
    # the apex: each half's line meets the hinge diagonal (well conditioned, unlike the two nearly
    # collinear halves meeting each other); the mean of the two
    hits = [_intersect(c, d, corners_xy[ha], hd) for c, d in lines]
    if hits[0] is None or hits[1] is None:
        raise CalibrationError("the scan line runs along the hinge in the NoIR image")
    apex = (hits[0][0] + hits[1][0]) / 2.0
    crossings: list[tuple[Array, int, float]] = []
    for h, o in enumerate(outer):
        c, d = lines[h]
        best: tuple[Array, float] | None = None
        for k in (ha, hb):
            e0, e1 = corners_xy[o], corners_xy[k]
            hit = _intersect(c, d, e0, e1 - e0)
            if hit is None:
                continue
            p, t = hit
            if -0.05 <= t <= 1.05:
                ang = float(np.rad2deg(_angle(d, e1 - e0)))
                if best is None or abs(t - 0.5) < abs(best[1] - 0.5):
                    best = (p, t)
                    best_ang = ang
        if best is None:
            crossings.append((np.full(2, np.nan), h, float("nan")))
        elif best_ang < cfg.min_crossing_angle_deg:
            crossings.append((np.full(2, np.nan), h, best_ang))
        else:
            crossings.append((best[0], h, best_ang))
    hinge_ang = float(np.rad2deg(min(_angle(lines[0][1], hd), _angle(lines[1][1], hd))))
    pts3 = [crossings[0][0], apex, crossings[1][0]]
    halves_idx = [0, -1, 1]
    angs = [crossings[0][2], hinge_ang, crossings[1][2]]
    if hinge_ang < cfg.min_crossing_angle_deg:
        pts3[1] = np.full(2, np.nan)
    # left-to-right order in the image (normalised x grows to the right)
    xs = [c[0] if np.all(np.isfinite(c)) else np.nan for c in (crossings[0][0], crossings[1][0])]
    order = [0, 1, 2]
    halves: tuple[tuple[int, int, int], tuple[int, int, int]] = (
        (ha, outer[0], hb),
        (ha, outer[1], hb),
    )
    left_first = corners_xy[outer[0]][0] <= corners_xy[outer[1]][0]
    if np.all(np.isfinite(xs)):
        left_first = xs[0] <= xs[1]
    if not left_first:
        order = [2, 1, 0]
    crossings_xy = np.stack([pts3[i] for i in order])
    return NoirImageObservation(
        outline=outline,
        hinge=(ha, hb),
        halves=halves,
        line_xy=(lines[0], lines[1]),
        crossings_xy=crossings_xy,
        crossing_half=np.array([halves_idx[i] for i in order], dtype=np.int64),
        crossing_angle_deg=np.array([angs[i] for i in order]),
        ridge_uv=ridge.uv,
        n_line_points=(n_in[0], n_in[1]),
        inpainted=painted if keep_images else None,
    )


# ---- 4. NoIR -> thermal ------------------------------------------------------------------------------------


def match_outlines(noir_xy: Array, thermal_xy: Array) -> npt.NDArray[np.int64]:
    """(4,) ``perm`` such that thermal corner ``perm[k]`` is NoIR corner ``k``.

    Both outlines are counter-clockwise; the cameras look the same way from a few cm apart, so the cyclic
    shift with the smallest distance between the centred normalised corners is the match."""
    a = noir_xy - noir_xy.mean(axis=0)
    b = thermal_xy - thermal_xy.mean(axis=0)
    costs = [float(np.sum((a - np.roll(b, -s, axis=0)) ** 2)) for s in range(4)]
    s = int(np.argmin(costs))
    return np.asarray((np.arange(4) + s) % 4, dtype=np.int64)


def affine_map_half(noir_uv3: Array, thermal_uv3: Array, uv: Array) -> Array:
    """The paper's map: ``cv2.getAffineTransform`` from three NoIR corners to three thermal corners (raw
    pixels), applied to ``uv`` (N, 2)."""
    A = cv2.getAffineTransform(noir_uv3.astype(np.float32), thermal_uv3.astype(np.float32))
    A = np.asarray(A, dtype=np.float64)
    return np.asarray(uv @ A[:, :2].T + A[:, 2], dtype=np.float64)


@dataclass(frozen=True)
class RigGeometry:
    """Relative pose of the thermal camera to the NoIR camera from the essential matrix (scale-free):
    ``x_thermal ~ R x_noir + t`` for points at infinity, ``|t| = 1``; ``n_inliers`` of ``n_points``."""

    R: Array
    t: Array
    n_inliers: int
    n_points: int


def rig_geometry(noir_xy: Array, thermal_xy: Array, threshold: float = 1e-3) -> RigGeometry:
    """``(R, t)`` (thermal from NoIR, unit t) from normalised corner correspondences of all poses:
    ``cv2.findEssentialMat`` (RANSAC, threshold in normalised units) and ``cv2.recoverPose``."""
    if noir_xy.shape[0] < 8:
        raise CalibrationError("too few outline corners seen in both cameras for the homography mapping")
    E, mask = cv2.findEssentialMat(
        noir_xy.reshape(-1, 1, 2), thermal_xy.reshape(-1, 1, 2), np.eye(3), cv2.RANSAC, 0.999, threshold
    )
    if E is None or E.shape != (3, 3):
        raise CalibrationError(
            "the NoIR-thermal epipolar geometry could not be estimated; use --mapping affine"
        )
    n_in, R, t, _ = cv2.recoverPose(
        E, noir_xy.reshape(-1, 1, 2), thermal_xy.reshape(-1, 1, 2), np.eye(3), mask=mask
    )
    return RigGeometry(
        np.asarray(R, np.float64), np.asarray(t, np.float64).ravel(), int(n_in), int(noir_xy.shape[0])
    )


def refine_rig(rig: RigGeometry, plates: Sequence[tuple[Array, Array]]) -> RigGeometry:
    """Refine ``(R, t)`` so that every plate's plane-induced homography transfers its three NoIR corners onto
    its thermal corners (Levenberg–Marquardt over all plates; ``m`` of each plate eliminated by linear least
    squares). ``plates``: ``(noir_xy (3, 2), thermal_xy (3, 2))`` normalised. The epipolar constraint alone
    (the essential matrix) leaves the rotation a few tenths of a degree off; the planes fix it."""
    if len(plates) < 3:
        return rig
    r0 = Rotation.from_matrix(rig.R).as_rotvec()

    def unpack(x: Array) -> RigGeometry:
        t = x[3:] / max(float(np.linalg.norm(x[3:])), 1e-12)
        return RigGeometry(Rotation.from_rotvec(x[:3]).as_matrix(), t, rig.n_inliers, rig.n_points)

    def fun(x: Array) -> Array:
        g = unpack(x)
        res = []
        for nx, tx in plates:
            H = plane_homography(g, nx, tx)
            res.append((apply_homography(H, nx) - tx).ravel())
        return np.concatenate(res)

    sol = least_squares(fun, np.concatenate([r0, rig.t]), method="lm", x_scale="jac")
    return unpack(np.asarray(sol.x, dtype=np.float64))


def plane_homography(rig: RigGeometry, noir_xy3: Array, thermal_xy3: Array) -> Array:
    """The homography ``H = R + t mᵀ`` induced by the plane through three corners (normalised coordinates,
    NoIR -> thermal). ``m`` (3,) solves ``x' × (R x + t (mᵀ x)) = 0`` for the three corners (least
    squares)."""
    rows = []
    rhs = []
    for x2, xp2 in zip(noir_xy3, thermal_xy3, strict=True):
        x = np.array([x2[0], x2[1], 1.0])
        xp = np.array([xp2[0], xp2[1], 1.0])
        cx = np.array([[0, -xp[2], xp[1]], [xp[2], 0, -xp[0]], [-xp[1], xp[0], 0]])
        a = cx @ rig.t  # (3,)
        b = -(cx @ (rig.R @ x))
        rows.append(np.outer(a, x))
        rhs.append(b)
    A = np.concatenate(rows)
    m, *_ = np.linalg.lstsq(A, np.concatenate(rhs), rcond=None)
    return np.asarray(rig.R + np.outer(rig.t, m), dtype=np.float64)


def apply_homography(H: Array, xy: Array) -> Array:
    p = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1) @ H.T
    return np.asarray(p[:, :2] / p[:, 2:3], dtype=np.float64)


# ---- per pose and the whole method -------------------------------------------------------------------------


@dataclass(frozen=True)
class NoirPose:
    """One still pose of the NoIR method.

    Attributes:
        label: pose name (``pose<k>``).
        noir: the NoIR image observation.
        thermal: the thermal outline.
        perm: thermal corner index of each NoIR corner (:func:`match_outlines`).
        v: the laser-side V.
        p_laser: (3, 3) laser edge points in left-to-right image order (laser frame, metres).
        uv_thermal: (3, 2) their thermal pixels (after the mapping); NaN rows where dropped.
        stamp_ns: header stamp of the pose's (averaged) scan, integer ns.
    """

    label: str
    noir: NoirImageObservation
    thermal: ThermalObservation
    perm: npt.NDArray[np.int64]
    v: VObservation
    p_laser: Array
    uv_thermal: Array = field(default_factory=lambda: np.full((3, 2), np.nan))
    stamp_ns: int = 0


def laser_points_left_to_right(v: VObservation, guess: RigidTransform) -> Array:
    """(3, 3) first/apex/last edge points ordered left to right as the camera sees them (by the sign of the
    camera x of the points under the rough mount ``guess``)."""
    pts = v.edge_points_laser
    xc = guess.apply(pts)
    x = xc[:, 0] / np.maximum(xc[:, 2], 1e-6)
    ends = [0, 2] if x[0] <= x[2] else [2, 0]
    return np.stack([pts[ends[0]], pts[1], pts[ends[1]]])


def observe_pose(
    label: str,
    scan: LaserScan,
    thermal_c: Array,
    noir_gray: Array,
    target: Target,
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    config: NoirConfig | None = None,
) -> NoirPose:
    """Steps 1–3 and 5 for one still pose; raises :class:`CalibrationError` with the reason to reject it."""
    cfg = config or NoirConfig()
    v = detect_v(scan, target, thermal_camera, cfg.T_camera_laser_guess, cfg.laser)
    if v is None:
        raise CalibrationError("no V target in the scan")
    th = detect_target(thermal_c, thermal_camera, target, cfg.thermal)
    if th is None:
        raise CalibrationError("target not found in the thermal image")
    nobs = observe_noir_image(noir_gray, noir_camera, cfg)
    perm = match_outlines(_to_xy(noir_camera, nobs.corners_uv), _to_xy(thermal_camera, th.corners_uv))
    return NoirPose(
        label,
        nobs,
        th,
        perm,
        v,
        laser_points_left_to_right(v, cfg.T_camera_laser_guess),
        stamp_ns=scan.stamp_ns,
    )


def map_pose(
    pose: NoirPose,
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    mapping: Mapping,
    rig: RigGeometry | None = None,
) -> Array:
    """(3, 2) thermal pixels of the pose's three NoIR crossings (NaN where dropped)."""
    nob = pose.noir
    n_uv = nob.corners_uv
    t_uv = pose.thermal.corners_uv[pose.perm]
    n_xy = _to_xy(noir_camera, n_uv)
    t_xy = _to_xy(thermal_camera, t_uv)
    out = np.full((3, 2), np.nan)
    for i in range(3):
        xy = nob.crossings_xy[i]
        if not np.all(np.isfinite(xy)):
            continue
        h_list = [0, 1] if nob.crossing_half[i] < 0 else [int(nob.crossing_half[i])]
        ests = []
        for h in h_list:
            idx = list(nob.halves[h])
            if mapping == "affine":
                uv_n = _to_uv(noir_camera, xy[None])
                ests.append(affine_map_half(n_uv[idx], t_uv[idx], uv_n)[0])
            else:
                if rig is None:
                    raise ValueError("homography mapping needs the rig geometry")
                H = plane_homography(rig, n_xy[idx], t_xy[idx])
                ests.append(_to_uv(thermal_camera, apply_homography(H, xy[None]))[0])
        out[i] = np.mean(ests, axis=0)
    return out


@dataclass(frozen=True)
class NoirResult:
    """Result of the NoIR method.

    Attributes:
        T_camera_laser: the extrinsic.
        pnp: the final PnP (errors, inliers, σ) over the pairs of all used poses.
        poses: the used poses (with their thermal pixels).
        poses_rejected: ``(label, reason)``.
        pair_pose: (N,) index into ``poses`` of each PnP pair.
        mapping: the NoIR -> thermal mapping used.
        rig: the NoIR-thermal relative pose (homography mapping only).
    """

    T_camera_laser: RigidTransform
    pnp: PnPResult
    poses: tuple[NoirPose, ...]
    poses_rejected: tuple[tuple[str, str], ...]
    pair_pose: npt.NDArray[np.int64]
    mapping: Mapping
    rig: RigGeometry | None = None
    method: str = "noir"


def solve_noir(
    poses: Sequence[NoirPose],
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    config: NoirConfig | None = None,
    rejected: Sequence[tuple[str, str]] = (),
) -> NoirResult:
    """Steps 4 and 6: map the crossings of all poses into the thermal image and solve PnP over all pairs."""
    cfg = config or NoirConfig()
    poses = list(poses)
    rej = list(rejected)
    if not poses:
        raise CalibrationError("no usable pose for the NoIR method: " + _reasons(rej))
    rig = None
    if cfg.mapping == "homography":
        n_xy = np.concatenate([_to_xy(noir_camera, p.noir.corners_uv) for p in poses])
        t_xy = np.concatenate([_to_xy(thermal_camera, p.thermal.corners_uv[p.perm]) for p in poses])
        rig = rig_geometry(n_xy, t_xy, threshold=3.0 / thermal_camera.fx)
        plates: list[tuple[Array, Array]] = []
        for p in poses:
            pn = _to_xy(noir_camera, p.noir.corners_uv)
            pt = _to_xy(thermal_camera, p.thermal.corners_uv[p.perm])
            plates.extend((pn[list(h)], pt[list(h)]) for h in p.noir.halves)
        rig = refine_rig(rig, plates)
    mapped = []
    P, UV, owner = [], [], []
    for k, p in enumerate(poses):
        uv = map_pose(p, thermal_camera, noir_camera, cfg.mapping, rig)
        mapped.append(NoirPose(p.label, p.noir, p.thermal, p.perm, p.v, p.p_laser, uv))
        ok = np.all(np.isfinite(uv), axis=1)
        P.append(p.p_laser[ok])
        UV.append(uv[ok])
        owner.extend([k] * int(ok.sum()))
    Pa, UVa = np.concatenate(P), np.concatenate(UV)
    if Pa.shape[0] < 6:
        raise CalibrationError(
            f"only {Pa.shape[0]} point pairs from {len(poses)} pose(s); the NoIR method needs 3 poses or more"
        )
    res = solve_pnp(Pa, UVa, thermal_camera, config=cfg.pnp, T_camera_laser_guess=cfg.T_camera_laser_guess)
    return NoirResult(
        T_camera_laser=res.T_camera_laser,
        pnp=res,
        poses=tuple(mapped),
        poses_rejected=tuple(rej),
        pair_pose=np.asarray(owner, dtype=np.int64),
        mapping=cfg.mapping,
        rig=rig,
    )


def _reasons(rej: Sequence[tuple[str, str]]) -> str:
    if not rej:
        return "none found"
    reasons: dict[str, int] = {}
    for _, r in rej:
        reasons[r] = reasons.get(r, 0) + 1
    return "; ".join(f"{r} ({n}x)" for r, n in reasons.items())


def average_images(images: Sequence[Image]) -> Array:
    """(H, W) float mean of the gray images of a still pose."""
    return np.asarray(np.mean(np.stack([np.asarray(i.gray(), dtype=np.float64) for i in images]), axis=0))


def observe_recording(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    noir_images: Sequence[Image],
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    target: Target,
    config: NoirConfig | None = None,
    progress: Callable[[str], Any] | None = None,
) -> tuple[list[NoirPose], list[tuple[str, str]]]:
    """Still poses (laser + thermal, :func:`lasertherm.calibration.still_poses.find_still_poses`), the mean
    NoIR frame of each, and the features of every pose: ``(poses, rejected (label, reason))``."""
    cfg = config or NoirConfig()
    if not scans:
        raise CalibrationError("the recording has no laser scans; check --scan-topic")
    if not frames:
        raise CalibrationError("the recording has no thermal frames; check --thermal-topic")
    if not noir_images:
        raise CalibrationError("the recording has no NoIR images; check --noir-topic")
    h, w = frames[0].temperature_c.shape
    thermal_camera.with_size_check(w, h, "the thermal frames")
    noir_camera.with_size_check(noir_images[0].width, noir_images[0].height, "the NoIR images")
    still = find_still_poses(scans, frames, thermal_camera, cfg.T_camera_laser_guess, cfg.still)
    if progress:
        progress(f"{len(still)} still pose(s) found")
    if not still:
        raise CalibrationError(
            "no still poses in the recording; hold the target still for a second at each pose"
        )
    noir_sorted = sorted(noir_images, key=lambda i: i.stamp_ns)
    stamps = np.array([i.stamp_ns for i in noir_sorted], dtype=np.int64)
    poses: list[NoirPose] = []
    rejected: list[tuple[str, str]] = []
    for sp in still:
        label = f"pose{sp.index}"
        try:
            poses.append(
                _observe_still(sp, label, noir_sorted, stamps, target, thermal_camera, noir_camera, cfg)
            )
        except CalibrationError as err:
            rejected.append((label, str(err)))
            if progress:
                progress(f"{label}: rejected: {err}")
    return poses, rejected


def calibrate_noir_detailed(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    noir_images: Sequence[Image],
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    target: Target,
    config: NoirConfig | None = None,
    progress: Callable[[str], Any] | None = None,
) -> NoirResult:
    """The whole NoIR method on a recording (:func:`observe_recording` then :func:`solve_noir`), with every
    intermediate result. Raises :class:`CalibrationError` with a one-line reason."""
    cfg = config or NoirConfig()
    poses, rejected = observe_recording(
        scans, frames, noir_images, thermal_camera, noir_camera, target, cfg, progress
    )
    if len(poses) < 3:
        raise CalibrationError(
            f"only {len(poses)} usable pose(s) for the NoIR method (need 3): " + _reasons(rejected)
        )
    return solve_noir(poses, thermal_camera, noir_camera, cfg, rejected)


def _observe_still(
    sp: StillPose,
    label: str,
    noir_sorted: Sequence[Image],
    stamps: npt.NDArray[np.int64],
    target: Target,
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    cfg: NoirConfig,
) -> NoirPose:
    lo = int(np.searchsorted(stamps, sp.start_ns, side="left"))
    hi = int(np.searchsorted(stamps, sp.end_ns, side="right"))
    sel = list(noir_sorted[lo:hi])
    if not sel:
        raise CalibrationError("no NoIR frame during the still pose")
    return observe_pose(
        label, sp.scan, sp.image_c, average_images(sel), target, thermal_camera, noir_camera, cfg
    )


def to_extrinsics_result(result: NoirResult) -> ExtrinsicsResult:
    """The NoIR result in the form every extrinsic method returns (``method="noir"``; σ in degrees about the
    camera axes and millimetres; residuals of the PnP in pixels)."""
    pnp = result.pnp
    e = pnp.errors_px[pnp.inliers]
    residuals: dict[str, float] = {
        "pnp_rmse_px": float(pnp.rmse_px),
        "pnp_median_px": float(np.median(e)),
        "pnp_max_px": float(np.max(e)),
        "pairs": float(pnp.n_pairs),
        "pairs_inliers": float(pnp.n_inliers),
    }
    try:
        info = np.linalg.eigvalsh(np.linalg.inv(pnp.covariance))
    except np.linalg.LinAlgError:
        info = np.zeros(6)
    rejected = list(result.poses_rejected)
    for k, p in enumerate(result.poses):
        n_out = int(np.count_nonzero(~pnp.inliers[result.pair_pose == k]))
        if n_out:
            rejected.append((p.label, f"{n_out} of its image points are RANSAC outliers (kept the rest)"))
    return ExtrinsicsResult(
        T_camera_laser=result.T_camera_laser,
        covariance=pnp.covariance,
        sigma=pnp.sigma_deg_mm,
        T_camera_target=(),
        poses_used=tuple(p.label for p in result.poses),
        poses_rejected=tuple(rejected),
        residuals=residuals,
        information_eigen=np.asarray(info, dtype=np.float64),
        method="noir",
        # per pose: the laser V (for the scan figures) and the PnP errors of its pairs (pixels)
        pose_data=tuple(PoseData(p.label, p.stamp_ns, p.v, p.thermal, ()) for p in result.poses),
        pose_residuals=tuple(
            {"pnp_px": np.asarray(pnp.errors_px[result.pair_pose == k], dtype=np.float64)}
            for k in range(len(result.poses))
        ),
    )


def calibrate_noir(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    noir_images: Sequence[Image],
    thermal_camera: CameraModel,
    noir_camera: CameraModel,
    target: Target,
    config: NoirConfig | None = None,
    progress: Callable[[str], Any] | None = None,
) -> ExtrinsicsResult:
    """The NoIR method as ``calibrate-extrinsics --method noir`` runs it: :func:`calibrate_noir_detailed`
    converted by :func:`to_extrinsics_result`."""
    return to_extrinsics_result(
        calibrate_noir_detailed(
            scans, frames, noir_images, thermal_camera, noir_camera, target, config, progress
        )
    )
