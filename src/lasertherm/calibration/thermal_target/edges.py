"""The target's outline in a thermal image from sub-pixel edge profiles (:func:`detect_target`).

Levels (background median, target percentile), the largest hot region and its hull simplified to a
quadrilateral (rough sides, :func:`quad_from_hull`); along each rough side the temperature profile across it
is sampled (bilinear) and the mid-level crossing located; the edge points are undistorted and a straight
line fitted per side in normalised coordinates ``xy``; corners = intersections of adjacent lines.
:class:`ThermalObservation`: corners ``corners_uv`` (4, 2) distorted pixels, per-side edge points and
lines in ``xy``. Also used on the inpainted NoIR image (:mod:`lasertherm.calibration.noir`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target.config import ThermalTargetConfig
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ThermalObservation:
    """The target outline found in one (averaged) thermal image.

    Attributes:
        stamp_ns: the frame's stamp.
        corners_uv: (4, 2) outline corners (intersections of the fitted side lines), distorted pixels,
            counter-clockwise in the image (as displayed, v down).
        edge_xy: per side ``k`` (from corner ``k`` to ``k + 1``), (n_k, 2) undistorted normalised edge points.
        edge_uv: per side, (n_k, 2) the same points in distorted pixels.
        lines_xy: (4, 3) side lines ``a x + b y + c = 0`` in normalised coordinates, ``a² + b² = 1``.
        edge_sigma_px: (4,) RMS distance of the edge points from their line, pixels (focal-length scaled).
        level_c: the mid level used (°C); inside_c / outside_c: the two temperatures.
    """

    stamp_ns: int
    corners_uv: Array
    edge_xy: tuple[Array, ...]
    edge_uv: tuple[Array, ...]
    lines_xy: Array
    edge_sigma_px: Array
    level_c: float
    inside_c: float
    outside_c: float


def average_frames(images: list[npt.NDArray[np.float32]]) -> npt.NDArray[np.float64]:
    """Mean of the frames of a still pose (NaN-aware)."""
    stack = np.stack([np.asarray(i, dtype=np.float64) for i in images])
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.asarray(np.nanmean(stack, axis=0), dtype=np.float64)


def join_plates(
    labels: npt.ArrayLike,
    stats: npt.ArrayLike,
    lab: int,
    min_area: float = 0.3,
    max_gap: float = 0.3,
) -> npt.NDArray[np.uint8]:
    """The mask (uint8 0/1) of component ``lab`` joined with the components that are the other plate of a V
    whose hinge slit separates the plates in the image: area at least ``min_area`` of ``lab``'s, and at most
    ``max_gap`` times the square root of ``lab``'s area away from it (a slit of a few cm is a small fraction
    of the target's size at any distance). ``labels``, ``stats``: of ``cv2.connectedComponentsWithStats``."""
    labels = np.asarray(labels)
    stats = np.asarray(stats)
    blob: npt.NDArray[np.uint8] = np.asarray(labels == lab, dtype=np.uint8)
    area = float(stats[lab, cv2.CC_STAT_AREA])
    others = [
        j for j in range(1, stats.shape[0]) if j != lab and stats[j, cv2.CC_STAT_AREA] >= min_area * area
    ]
    if not others:
        return blob
    dist = cv2.distanceTransform((1 - blob).astype(np.uint8), cv2.DIST_L2, 3)
    out = blob.copy()
    for j in others:
        if float(dist[labels == j].min()) <= max_gap * np.sqrt(area):
            out[labels == j] = 1
    return out


def quad_from_hull(points: npt.ArrayLike) -> Array | None:
    """(4, 2) corners of the convex hull of ``points`` (pixels) simplified to a quadrilateral, counter-
    clockwise as displayed (v down); None if the hull is not close to a quadrilateral."""
    hull = cv2.convexHull(np.asarray(points).astype(np.int32))
    peri = cv2.arcLength(hull, True)
    for frac in (0.01, 0.02, 0.03, 0.04, 0.06, 0.08, 0.1):
        approx = cv2.approxPolyDP(hull, frac * peri, True)
        if len(approx) == 4:
            q = approx.reshape(4, 2).astype(np.float64)
            # counter-clockwise as displayed (v down): positive signed area in (u, -v)
            area = 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1])
            return q if area < 0 else q[::-1].copy()
        if len(approx) < 4:
            return None
    return None


def _rough_quad(mask: npt.NDArray[np.uint8]) -> Array | None:
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    big = max(cv2.contourArea(c) for c in contours)
    # the plates of a V with a slit are separate contours: the outline is the hull of all large ones
    c = np.concatenate([c for c in contours if cv2.contourArea(c) >= 0.2 * big])
    return quad_from_hull(c)


def _clean_step(
    prof: Array, s: Array, sc: float, level: float, contrast: float, cfg: ThermalTargetConfig
) -> bool:
    """True if the profile is a clean single edge at ``sc``: beyond ``clean_px`` from the crossing it stays
    hot on the inside and cold on the outside (by ``clean_fraction`` of the contrast). Rejects profiles that
    run into a cold hinge slit inside the plate or into the other plate outside (near a corner)."""
    if contrast <= 0:
        return True
    margin = cfg.clean_fraction * contrast
    inside = prof[s <= sc - cfg.clean_px]
    outside = prof[s >= sc + cfg.clean_px]
    if inside.size and float(inside.min()) < level + margin:
        return False
    return not (outside.size and float(outside.max()) > level - margin)


def _sample_side(
    img32: npt.NDArray[np.float32],
    base: Array,
    nrm: Array,
    s: Array,
    level: float,
    contrast: float,
    cfg: ThermalTargetConfig,
) -> Array:
    """(k, 2) sub-pixel edge points (distorted pixels) along one side: per base point the profile along its
    outward normal ``nrm`` (n, 2) at offsets ``s``, the crossing of its local mid level."""
    h, w = img32.shape
    pts = base[:, None, :] + s[None, :, None] * nrm[:, None, :]
    mx = pts[..., 0].astype(np.float32)
    my = pts[..., 1].astype(np.float32)
    prof = cv2.remap(img32, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    # local levels: mid-way between the profile's inside and outside plateaus (plates are not uniformly
    # warm; a global level would shift the crossing by (level error / contrast) * sqrt(2 pi) * blur)
    n_pl = max(round(cfg.plateau_px / cfg.profile_step_px), 1)
    t_in_loc = np.median(prof[:, :n_pl], axis=1)
    t_out_loc = np.median(prof[:, -n_pl:], axis=1)
    good = (t_in_loc - t_out_loc) > 0.5 * contrast
    lev = np.where(good, (t_in_loc + t_out_loc) / 2.0, level)
    f = prof - lev[:, None]  # positive inside (s < 0), negative outside
    sign_change = (f[:, :-1] > 0) & (f[:, 1:] <= 0)
    found = []
    for j in range(base.shape[0]):
        idx = np.flatnonzero(sign_change[j])
        if idx.size == 0:
            continue
        c_idx = idx[np.argmin(np.abs(s[idx]))]
        f0, f1 = f[j, c_idx], f[j, c_idx + 1]
        frac = f0 / (f0 - f1)
        sc = s[c_idx] + frac * (s[c_idx + 1] - s[c_idx])
        if not _clean_step(prof[j], s, sc, lev[j], t_in_loc[j] - t_out_loc[j], cfg):
            continue
        p = base[j] + sc * nrm[j]
        if cfg.border_px <= p[0] <= w - 1 - cfg.border_px and cfg.border_px <= p[1] <= h - 1 - cfg.border_px:
            found.append(p)
    return np.asarray(found, dtype=np.float64).reshape(-1, 2)


def _fit_sides(
    img32: npt.NDArray[np.float32],
    bases: list[tuple[Array, Array]],
    s: Array,
    level: float,
    contrast: float,
    camera: CameraModel,
    cfg: ThermalTargetConfig,
) -> tuple[list[Array], list[Array], Array, Array] | None:
    """Edge points and a line per side (undistorted normalised coordinates); None if a side has too few."""
    edge_uv: list[Array] = []
    edge_xy: list[Array] = []
    lines = np.zeros((4, 3))
    sig = np.zeros(4)
    for i, (base, nrm) in enumerate(bases):
        uv = _sample_side(img32, base, nrm, s, level, contrast, cfg)
        if uv.shape[0] < cfg.min_edge_points:
            return None
        xy = camera.undistort_pixels(uv)
        line, rms, keep = _fit_line_xy(xy)
        edge_uv.append(uv[keep])
        edge_xy.append(xy[keep])
        lines[i] = line
        sig[i] = max(rms * camera.fx, cfg.min_edge_sigma_px)
    return edge_uv, edge_xy, lines, sig


def _corners(lines: Array) -> Array | None:
    """(4, 2) intersections of adjacent side lines (corner ``i`` joins sides ``i - 1`` and ``i``)."""
    corners_xy = np.zeros((4, 2))
    for i in range(4):
        p = np.cross(lines[(i - 1) % 4], lines[i])
        if abs(p[2]) < 1e-12:
            return None
        corners_xy[i] = p[:2] / p[2]
    return corners_xy


def _side_bases(
    corners_xy: Array, outward: list[Array], camera: CameraModel, cfg: ThermalTargetConfig
) -> list[tuple[Array, Array]] | None:
    """Base points and outward normals (distorted pixels) along the straight sides between the corners
    (undistorted), away from the corners; the normals follow the distorted curve."""
    out = []
    for i in range(4):
        a, b = corners_xy[i], corners_xy[(i + 1) % 4]
        ends, _ = camera.project(np.array([[a[0], a[1], 1.0], [b[0], b[1], 1.0]]))
        length = float(np.linalg.norm(ends[1] - ends[0]))
        if not np.isfinite(length) or length < 4 * cfg.corner_exclusion_px:
            return None
        ex = max(cfg.corner_exclusion, cfg.corner_exclusion_px / length)
        n_samp = max(int(length * (1 - 2 * ex)), cfg.min_edge_points)
        ts = np.linspace(ex, 1 - ex, n_samp)
        xy = a[None] + ts[:, None] * (b - a)[None]
        base, _ = camera.project(np.concatenate([xy, np.ones((n_samp, 1))], axis=1))
        if not np.all(np.isfinite(base)):
            return None
        tang = np.gradient(base, axis=0)
        tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-12)
        nrm = np.stack([-tang[:, 1], tang[:, 0]], axis=1)
        if float(np.mean(nrm @ outward[i])) < 0:
            nrm = -nrm
        out.append((base, nrm))
    return out


def _fit_line_xy(xy: Array) -> tuple[Array, float, npt.NDArray[np.bool_]]:
    keep = np.ones(xy.shape[0], dtype=np.bool_)
    line = np.zeros(3)
    rms = 0.0
    for _ in range(4):
        c = xy[keep].mean(axis=0)
        _, _, vt = np.linalg.svd(xy[keep] - c, full_matrices=False)
        nrm = np.array([-vt[0][1], vt[0][0]])
        line = np.array([nrm[0], nrm[1], -(nrm @ c)])
        res = xy @ line[:2] + line[2]
        rms = float(np.sqrt(np.mean(res[keep] ** 2)))
        new = np.abs(res) <= max(3.0 * rms, 1e-9)
        if new.sum() < 3 or np.array_equal(new, keep):
            break
        keep = new
    return line, rms, keep


def _valid_image(image_c: npt.ArrayLike, camera: CameraModel) -> Array | None:
    """The thermal image (H, W) °C as float64 with its NaNs replaced by the median; None if most of it is
    NaN. :class:`CalibrationError` if its size is not the camera file's."""
    img = np.asarray(image_c, dtype=np.float64)
    if img.ndim != 2 or img.shape != (camera.height, camera.width):
        raise CalibrationError(
            f"thermal image has shape {img.shape} but the camera file is "
            f"for {camera.width}x{camera.height}; use the camera file of this camera"
        )
    finite = np.isfinite(img)
    if finite.sum() < 0.5 * img.size:
        return None
    return np.where(finite, img, np.median(img[finite]))


def _largest_hot_blob(img: Array, cfg: ThermalTargetConfig) -> npt.NDArray[np.uint8] | str:
    """The target's region (uint8 mask (H, W)): above the level midway between the background (median) and
    the target (99.5th percentile), closed, the largest component with its plates joined; or the reason why
    there is none (the target does not stand out by ``min_contrast_k``, is smaller than ``min_area_px``)."""
    bg = float(np.median(img))
    hot = float(np.percentile(img, 99.5))
    if hot - bg < cfg.min_contrast_k:
        return "no heated region in the thermal image"
    level0 = (bg + hot) / 2.0
    mask: npt.NDArray[np.uint8] = (img > level0).astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (cfg.close_px, cfg.close_px))
    mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k), dtype=np.uint8)
    n_lab, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n_lab < 2:
        return "no heated region in the thermal image"
    lab = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[lab, cv2.CC_STAT_AREA] < cfg.min_area_px:
        return "the heated region in the thermal image is too small"
    return join_plates(labels, stats, lab, cfg.join_min_area, cfg.join_max_gap)


def _inside_outside_c(
    img: Array, blob: npt.NDArray[np.uint8], cfg: ThermalTargetConfig
) -> tuple[float, float] | str:
    """Median temperatures (°C) just inside and just outside the region's outline, or the reason why they
    cannot be used (either band (nearly) empty, or they differ by less than ``min_contrast_k``)."""
    inner = cv2.erode(blob, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7)))
    ring = cv2.dilate(blob, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (15, 15))) - cv2.dilate(
        blob, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
    )
    if inner.sum() < 5 or ring.sum() < 5:
        return "the heated region in the thermal image is too small"
    t_in = float(np.median(img[inner > 0]))
    t_out = float(np.median(img[ring > 0]))
    if t_in - t_out < cfg.min_contrast_k:
        return "the heated region does not stand out from its surroundings"
    return t_in, t_out


def _rough_side_bases(quad: Array, cfg: ThermalTargetConfig) -> list[tuple[Array, Array]] | None:
    """Per side of the rough quadrilateral (4, 2) px: the profile base points along it (away from the
    corners) and the outward normal at each; None if a side is too short."""
    centre = quad.mean(axis=0)
    bases: list[tuple[Array, Array]] = []
    for i in range(4):
        a, b = quad[i], quad[(i + 1) % 4]
        length = float(np.linalg.norm(b - a))
        if length < 4 * cfg.corner_exclusion_px:
            return None
        t_dir = (b - a) / length
        nrm = np.array([-t_dir[1], t_dir[0]])
        if nrm @ ((a + b) / 2 - centre) < 0:
            nrm = -nrm  # outward
        ex = max(cfg.corner_exclusion, cfg.corner_exclusion_px / length)
        n_samp = max(int(length * (1 - 2 * ex)), cfg.min_edge_points)
        ts = np.linspace(ex, 1 - ex, n_samp)
        base = a[None] + ts[:, None] * (b - a)[None]
        bases.append((base, np.broadcast_to(nrm, base.shape)))
    return bases


def _fit_two_passes(
    img32: npt.NDArray[np.float32],
    bases: list[tuple[Array, Array]],
    s: Array,
    level: float,
    contrast: float,
    *,
    camera: CameraModel,
    cfg: ThermalTargetConfig,
) -> tuple[tuple[list[Array], list[Array], Array, Array], Array] | None:
    """The side fits and corners (4, 2) in ``xy``: pass 1 around the rough quadrilateral's sides, pass 2
    around the sides fitted in pass 1 (the rough sides can be pixels off near the corners, where the profile
    then misses a plateau); pass 2 is kept when it succeeds."""
    fit = _fit_sides(img32, bases, s, level, contrast, camera, cfg)
    if fit is None:
        return None
    corners_xy = _corners(fit[2])
    if corners_xy is None:
        return None
    bases2 = _side_bases(corners_xy, [b[1][0] for b in bases], camera, cfg)
    if bases2 is not None:
        fit2 = _fit_sides(img32, bases2, s, level, contrast, camera, cfg)
        c2 = _corners(fit2[2]) if fit2 is not None else None
        if fit2 is not None and c2 is not None:
            fit, corners_xy = fit2, c2
    return fit, corners_xy


def detect_target(
    image_c: npt.ArrayLike,
    camera: CameraModel,
    target: Target | None = None,
    config: ThermalTargetConfig | None = None,
    stamp_ns: int = 0,
) -> ThermalObservation | None:
    """Find the heated V target's outline in a thermal image (°C, (H, W)); None if not found.

    ``target`` is accepted for symmetry with the laser side (the outline is always a quadrilateral).
    """
    cfg = config or ThermalTargetConfig()
    img = _valid_image(image_c, camera)
    if img is None:
        return None
    blob = _largest_hot_blob(img, cfg)
    quad = None if isinstance(blob, str) else _rough_quad(blob)
    if isinstance(blob, str) or quad is None:
        return None
    temps = _inside_outside_c(img, blob, cfg)
    if isinstance(temps, str):
        return None
    t_in, t_out = temps
    level = (t_in + t_out) / 2.0
    img32 = img.astype(np.float32)
    s = np.arange(-cfg.profile_half_px, cfg.profile_half_px + 1e-9, cfg.profile_step_px)
    bases = _rough_side_bases(quad, cfg)
    if bases is None:
        return None
    fitted = _fit_two_passes(img32, bases, s, level, t_in - t_out, camera=camera, cfg=cfg)
    if fitted is None:
        return None
    fit, corners_xy = fitted
    edge_uv, edge_xy, lines, sig = fit
    corners_uv, _ = camera.project(np.concatenate([corners_xy, np.ones((4, 1))], axis=1))
    return ThermalObservation(
        stamp_ns=stamp_ns,
        corners_uv=corners_uv,
        edge_xy=tuple(edge_xy),
        edge_uv=tuple(edge_uv),
        lines_xy=lines,
        edge_sigma_px=sig,
        level_c=level,
        inside_c=t_in,
        outside_c=t_out,
    )
