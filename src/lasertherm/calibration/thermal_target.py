"""Thermal side of the extrinsic calibration: the heated V target in the thermal image.

Pipeline (:func:`detect_target`):

1. Levels: background = median of the image, target = a high percentile; the target must stand out by
   ``min_contrast_k``. The hot region (above the mid level, closed so that a cold hinge slit does not split
   it) with the largest area is the target; its convex hull simplified to a quadrilateral gives rough sides.
2. Sub-pixel edge points: along each rough side (away from the corners, which blur rounds) the temperature
   profile across the side is sampled (bilinear) and the crossing of the mid level between the inside and the
   outside temperature is located by linear interpolation — not the pixels of a thresholded contour, which
   bias the outline.
3. The edge points are undistorted (camera model) and a straight line is fitted per side (robust TLS) in
   normalised coordinates — straight edges are straight only there. Corners = intersections of adjacent lines.

The target's outline (:func:`outline_model`) is derived from the target's triangles: for a V of two triangles,
each triangle has a hinge edge (closest to the line where the two planes meet) and two outer edges; the
outline is the cycle of the four outer edges, its corners are the outer vertices and the two points where the
outer edges of the two triangles meet near the hinge ends (the hinge vertices when there is no slit).

:func:`pose_candidates` gives per-pose PnP solutions (SQPNP and IPPE, refined with Levenberg–Marquardt) for
every cyclic labelling of the image corners; the half-turn and fold-flip ambiguities are left for the joint
solver to decide with the laser (:mod:`lasertherm.calibration.extrinsics`).

Frames: ``uv`` distorted pixels (pixel (0, 0) = centre of the top-left pixel), ``xy`` undistorted normalised
camera coordinates ``(X/Z, Y/Z)``, target frame in metres.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.target import Target
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ThermalTargetConfig:
    """Thresholds of the thermal target detection (pixels, kelvin)."""

    min_contrast_k: float = 2.0
    min_area_px: float = 60.0
    close_px: int = 5
    profile_half_px: float = 6.0
    plateau_px: float = 1.5
    profile_step_px: float = 0.25
    corner_exclusion: float = 0.12
    corner_exclusion_px: float = 3.0
    border_px: float = 2.0
    min_edge_points: int = 6
    min_edge_sigma_px: float = 0.002
    clean_px: float = 2.5
    clean_fraction: float = 0.3
    join_min_area: float = 0.3
    join_max_gap: float = 0.3


@dataclass(frozen=True)
class OutlineModel:
    """The V target's silhouette and hinge, for the initial pose guess (target frame, metres).

    Attributes:
        corners_target: (K, 3) corners of the target's convex silhouette seen from the sensors' side (corners
            closer than ``merge_fraction`` of the target's size merged into their midpoint: a slit's two hinge
            ends), in cyclic order. Used only for a first PnP; the pose is then fitted to every plate's edges.
        hinge: (2, 3) the hinge segment (where the planes meet).
        view: (3,) unit direction from the target towards the sensors (mean of the plate normals).
    """

    corners_target: Array
    hinge: Array
    view: Array

    @property
    def n_corners(self) -> int:
        return int(self.corners_target.shape[0])


def outline_model(target: Target, merge_fraction: float = 0.1) -> OutlineModel:
    """The silhouette model of a V target of two flat convex plates (any sizes and shapes, any hinge angle,
    plates joined, with a gap or touching at one corner). Raises CalibrationError, naming what is wrong, for
    a target that cannot work (not two plates, coplanar plates)."""
    if target.n_plates != 2:
        raise CalibrationError(
            f"the target file has {target.n_plates} plate(s), but calibrate-extrinsics needs a V of exactly "
            "two flat plates (two triangles or other convex plates) at an angle; see docs/extrinsics.md"
        )
    if not target.is_v():
        raise CalibrationError(
            "the target's two plates are (nearly) coplanar; calibrate-extrinsics needs a V folded along the "
            "hinge (an inside angle well below 180°, e.g. 150°)"
        )
    n = target.normals()
    view = n[0] + n[1]
    view = view / np.linalg.norm(view)
    u = np.cross(view, np.array([0.0, 0.0, 1.0]))
    if np.linalg.norm(u) < 1e-6:
        u = np.cross(view, np.array([1.0, 0.0, 0.0]))
    u = u / np.linalg.norm(u)
    w = np.cross(view, u)
    v3 = target.vertices()
    uv = np.stack([v3 @ u, v3 @ w], axis=1)
    hull = cv2.convexHull(uv.astype(np.float32), returnPoints=False).ravel()
    ring = [v3[int(i)] for i in hull]
    tol = merge_fraction * target.size()
    changed = True
    while changed and len(ring) > 3:
        changed = False
        pts = np.array(ring)
        d = np.linalg.norm(pts - np.roll(pts, -1, axis=0), axis=1)
        i = int(np.argmin(d))
        if d[i] < tol:
            j = (i + 1) % len(ring)
            mid = (ring[i] + ring[j]) / 2.0
            ring = [mid if q == i else ring[q] for q in range(len(ring)) if q != j]
            changed = True
            continue
        # nearly straight corners (inside angle above 165°) cannot be found in the image
        for q in range(len(ring)):
            a, b, c = ring[q - 1], ring[q], ring[(q + 1) % len(ring)]
            e0, e1 = a - b, c - b
            cosang = float(e0 @ e1 / (np.linalg.norm(e0) * np.linalg.norm(e1)))
            if cosang < -np.cos(np.deg2rad(15.0)):
                del ring[q]
                changed = True
                break
    corners = np.array(ring)
    return OutlineModel(corners, target.hinge_segment(), view)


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
    img = np.asarray(image_c, dtype=np.float64)
    if img.ndim != 2 or img.shape != (camera.height, camera.width):
        raise CalibrationError(
            f"thermal image has shape {img.shape} but the camera file is "
            f"for {camera.width}x{camera.height}; use the camera file of this camera"
        )
    finite = np.isfinite(img)
    if finite.sum() < 0.5 * img.size:
        return None
    img = np.where(finite, img, np.median(img[finite]))
    bg = float(np.median(img))
    hot = float(np.percentile(img, 99.5))
    if hot - bg < cfg.min_contrast_k:
        return None
    level0 = (bg + hot) / 2.0
    mask: npt.NDArray[np.uint8] = (img > level0).astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (cfg.close_px, cfg.close_px))
    mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k), dtype=np.uint8)
    n_lab, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n_lab < 2:
        return None
    lab = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[lab, cv2.CC_STAT_AREA] < cfg.min_area_px:
        return None
    blob = join_plates(labels, stats, lab, cfg.join_min_area, cfg.join_max_gap)
    quad = _rough_quad(blob)
    if quad is None:
        return None
    # inside / outside temperatures near the outline
    inner = cv2.erode(blob, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7)))
    ring = cv2.dilate(blob, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (15, 15))) - cv2.dilate(
        blob, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
    )
    if inner.sum() < 5 or ring.sum() < 5:
        return None
    t_in = float(np.median(img[inner > 0]))
    t_out = float(np.median(img[ring > 0]))
    if t_in - t_out < cfg.min_contrast_k:
        return None
    level = (t_in + t_out) / 2.0
    img32 = img.astype(np.float32)
    centre = quad.mean(axis=0)
    s = np.arange(-cfg.profile_half_px, cfg.profile_half_px + 1e-9, cfg.profile_step_px)
    # pass 1 around the rough quadrilateral's sides, pass 2 around the sides fitted in pass 1 (the rough
    # sides can be pixels off near the corners, where the profile then misses a plateau)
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
    fit = _fit_sides(img32, bases, s, level, t_in - t_out, camera, cfg)
    if fit is None:
        return None
    corners_xy = _corners(fit[2])
    if corners_xy is None:
        return None
    bases2 = _side_bases(corners_xy, [b[1][0] for b in bases], camera, cfg)
    if bases2 is not None:
        fit2 = _fit_sides(img32, bases2, s, level, t_in - t_out, camera, cfg)
        c2 = _corners(fit2[2]) if fit2 is not None else None
        if fit2 is not None and c2 is not None:
            fit, corners_xy = fit2, c2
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


@dataclass(frozen=True)
class PlateEdges:
    """Image edge points of the target's plates at one pose hypothesis (model-based, see
    :func:`fit_plate_edges`).

    Attributes:
        edges_target: (M, 2, 3) the 3D plate edges that were seen (end points, target frame, metres).
        plate: (M,) the plate of each edge; edge_index: (M,) its index in :meth:`Target.plate_edges`.
        edge_xy: per edge, (n_m, 2) undistorted normalised edge points; edge_uv: the same in pixels.
        sigma_px: (M,) noise of each edge's points across the edge, pixels (focal-length scaled).
    """

    edges_target: Array
    plate: npt.NDArray[np.int64]
    edge_index: npt.NDArray[np.int64]
    edge_xy: tuple[Array, ...]
    edge_uv: tuple[Array, ...]
    sigma_px: Array

    @property
    def n_points(self) -> int:
        return int(sum(e.shape[0] for e in self.edge_xy))


@dataclass(frozen=True)
class PoseCandidate:
    """A target pose hypothesis: ``T_camera_target``, the silhouette labelling it came from (image corner
    ``i`` is outline corner ``labels[i]``), the RMS distance of the plate edge points from the projected plate
    edges (pixels) and those edge points."""

    T_camera_target: RigidTransform
    labels: tuple[int, ...]
    rms_px: float
    edges: PlateEdges | None = None


def _labellings(k: int) -> list[tuple[int, ...]]:
    out = []
    for shift in range(k):
        out.append(tuple((i + shift) % k for i in range(k)))
        out.append(tuple((shift - i) % k for i in range(k)))
    return out


def _pnp_inits(obj: Array, img: Array, K: Array, D: Array) -> list[tuple[Array, Array]]:
    inits: list[tuple[Array, Array]] = []
    if obj.shape[0] >= 4:
        try:
            ok, rv, tv = cv2.solvePnP(obj, img, K, D, flags=cv2.SOLVEPNP_SQPNP)
            if ok:
                inits.append((np.asarray(rv, dtype=np.float64), np.asarray(tv, dtype=np.float64)))
        except cv2.error:
            pass
    # IPPE on the best-fit plane of the corners
    c = obj.mean(axis=0)
    _, _, vt = np.linalg.svd(obj - c)
    Rp = vt.copy()
    if np.linalg.det(Rp) < 0:
        Rp[2] = -Rp[2]
    planar = (obj - c) @ Rp.T
    planar[:, 2] = 0.0
    if obj.shape[0] >= 4:
        try:
            n_sol, rvs, tvs, _ = cv2.solvePnPGeneric(planar, img, K, D, flags=cv2.SOLVEPNP_IPPE)
        except cv2.error:
            n_sol, rvs, tvs = 0, [], []
        for j in range(int(n_sol)):
            Rpl, _ = cv2.Rodrigues(rvs[j])
            R = Rpl @ Rp
            t = tvs[j].ravel() - R @ c
            rv, _ = cv2.Rodrigues(R)
            inits.append((rv, t.reshape(3, 1)))
    return inits


def corner_pose_candidates(
    corners_uv: Array,
    camera: CameraModel,
    outline: OutlineModel,
    target: Target,
    max_rms_px: float = 8.0,
) -> list[PoseCandidate]:
    """Rough pose hypotheses from the image silhouette's corners (K, 2) matched to the outline model's K
    corners in every cyclic labelling (SQPNP and both IPPE solutions, refined with Levenberg–Marquardt),
    plates' front (concave side) towards the camera; sorted by corner RMS, near-duplicates removed."""
    K = camera.K
    D = camera.opencv_distortion()
    img = corners_uv.reshape(-1, 1, 2).astype(np.float64)
    cands: list[PoseCandidate] = []
    normals = target.normals()
    centroids = np.stack([p.mean(axis=0) for p in target.plates])
    for labels in _labellings(outline.n_corners):
        obj = outline.corners_target[list(labels)].astype(np.float64)
        for rv, tv in _pnp_inits(obj, img, K, D):
            try:
                rv2, tv2 = cv2.solvePnPRefineLM(obj, img, K, D, rv.copy(), tv.copy().reshape(3, 1))
            except cv2.error:
                continue
            T = RigidTransform.from_rvec_tvec(rv2.ravel(), tv2.ravel())
            if T.t[2] <= 0:
                continue
            nc = normals @ T.R.T
            pc = T.apply(centroids)
            if np.any(np.einsum("ij,ij->i", nc, -pc) <= 0):
                continue
            proj, _ = cv2.projectPoints(obj, rv2, tv2, K, D)
            rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - corners_uv) ** 2, axis=1))))
            if not rms <= max_rms_px:
                continue
            if not any(
                cd.T_camera_target.rotation_angle_to(T) < np.deg2rad(0.5)
                and cd.T_camera_target.translation_distance_to(T) < 0.01
                for cd in cands
            ):
                cands.append(PoseCandidate(T, labels, rms))
    cands.sort(key=lambda c: c.rms_px)
    return cands


def pose_candidates(
    obs: ThermalObservation,
    camera: CameraModel,
    outline: OutlineModel,
    target: Target,
    max_rms_px: float = 6.0,
) -> list[PoseCandidate]:
    """Rough pose hypotheses from a quadrilateral outline (:func:`detect_target`); see
    :func:`corner_pose_candidates`."""
    if outline.n_corners != obs.corners_uv.shape[0]:
        return []
    return corner_pose_candidates(obs.corners_uv, camera, outline, target, max_rms_px)


# ---- the heated region, its silhouette, model-based plate edges ------------------------------------------


@dataclass(frozen=True)
class HotRegion:
    """The heated target's region in a thermal image: the filled image (°C), the mask (uint8), the inside and
    outside temperatures near its outline and the hull of its contours (pixels)."""

    image_c: Array
    mask: npt.NDArray[np.uint8]
    inside_c: float
    outside_c: float
    hull_uv: Array


def hot_region(
    image_c: npt.ArrayLike, camera: CameraModel, config: ThermalTargetConfig | None = None
) -> HotRegion | str:
    """The heated target's region (the largest warm component, joined with the other plate across a cold
    slit), or the reason why there is none."""
    cfg = config or ThermalTargetConfig()
    img = np.asarray(image_c, dtype=np.float64)
    if img.ndim != 2 or img.shape != (camera.height, camera.width):
        raise CalibrationError(
            f"thermal image has shape {img.shape} but the camera file is "
            f"for {camera.width}x{camera.height}; use the camera file of this camera"
        )
    finite = np.isfinite(img)
    if finite.sum() < 0.5 * img.size:
        return "most of the thermal image is invalid (NaN)"
    img = np.where(finite, img, np.median(img[finite]))
    bg = float(np.median(img))
    hot = float(np.percentile(img, 99.5))
    if hot - bg < cfg.min_contrast_k:
        return "no heated region in the thermal image"
    mask: npt.NDArray[np.uint8] = (img > (bg + hot) / 2.0).astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (cfg.close_px, cfg.close_px))
    mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k), dtype=np.uint8)
    n_lab, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n_lab < 2:
        return "no heated region in the thermal image"
    lab = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[lab, cv2.CC_STAT_AREA] < cfg.min_area_px:
        return "the heated region in the thermal image is too small"
    blob = join_plates(labels, stats, lab, cfg.join_min_area, cfg.join_max_gap)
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
    contours, _ = cv2.findContours(blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    big = max(cv2.contourArea(c) for c in contours)
    pts = np.concatenate([c for c in contours if cv2.contourArea(c) >= 0.2 * big]).reshape(-1, 2)
    hull = cv2.convexHull(pts.astype(np.int32)).reshape(-1, 2).astype(np.float64)
    return HotRegion(img, blob, t_in, t_out, hull)


def polygon_from_hull(hull_uv: Array, k: int) -> Array | None:
    """(k, 2) the hull simplified to ``k`` corners (Douglas–Peucker with growing tolerance), counter-clockwise
    as displayed; None if no tolerance gives exactly ``k``."""
    hull = hull_uv.reshape(-1, 1, 2).astype(np.float32)
    peri = cv2.arcLength(hull, True)
    for frac in (0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1, 0.12):
        approx = cv2.approxPolyDP(hull, frac * peri, True)
        if len(approx) == k:
            q = approx.reshape(k, 2).astype(np.float64)
            area = 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1])
            return q if area < 0 else q[::-1].copy()
        if len(approx) < k:
            return None
    return None


def _inside_convex(xy: Array, poly: Array, margin: float) -> npt.NDArray[np.bool_]:
    """(N,) points ``xy`` inside the convex polygon ``poly`` (P, 2) shrunk by ``margin`` (negative: grown)."""
    c = poly.mean(axis=0)
    e = np.roll(poly, -1, axis=0) - poly
    nrm = np.stack([e[:, 1], -e[:, 0]], axis=1)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-15)
    # outward normals
    flip = np.einsum("ij,ij->i", nrm, poly - c) < 0
    nrm[flip] = -nrm[flip]
    dist = np.einsum("pj,nj->np", nrm, xy) - np.einsum("pj,pj->p", nrm, poly)[None]
    return np.asarray(np.all(dist <= -margin, axis=1), dtype=np.bool_)


def sample_plate_edges(
    region: HotRegion,
    camera: CameraModel,
    target: Target,
    T_camera_target: RigidTransform,
    config: ThermalTargetConfig | None = None,
) -> list[tuple[int, int, Array]]:
    """Sub-pixel edge points of every plate edge that borders the cold background at the pose: per edge
    ``(plate, edge index, (n, 2) distorted pixels)``. Profiles whose inside end leaves the plate or whose
    outside end lies on a plate (a hinge of joined plates, a narrow slit, near the corner where plates touch)
    are not sampled: the hinge of joined plates comes from the model, not from an edge one cannot see."""
    cfg = config or ThermalTargetConfig()
    img32 = region.image_c.astype(np.float32)
    s = np.arange(-cfg.profile_half_px, cfg.profile_half_px + 1e-9, cfg.profile_step_px)
    f = camera.fx
    polys = []
    for p in target.plates:
        pc = T_camera_target.apply(p)
        if np.any(pc[:, 2] <= 1e-3):
            return []
        polys.append(pc[:, :2] / pc[:, 2:])
    level = (region.inside_c + region.outside_c) / 2.0
    contrast = region.inside_c - region.outside_c
    out: list[tuple[int, int, Array]] = []
    for k in range(target.n_plates):
        edges = target.plate_edges(k)
        cen_uv, _ = camera.project(T_camera_target.apply(target.plates[k].mean(axis=0)[None]))
        for e in range(edges.shape[0]):
            A, B = T_camera_target.apply(edges[e])
            ends, _ = camera.project(np.stack([A, B]))
            length = float(np.linalg.norm(ends[1] - ends[0]))
            if not np.isfinite(length) or length < 4 * cfg.corner_exclusion_px:
                continue
            ex = max(cfg.corner_exclusion, cfg.corner_exclusion_px / length)
            n_samp = max(int(length * (1 - 2 * ex)), cfg.min_edge_points)
            ts = np.linspace(ex, 1 - ex, n_samp)
            base, _ = camera.project(A[None] + ts[:, None] * (B - A)[None])
            tang = np.gradient(base, axis=0)
            tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-12)
            nrm = np.stack([-tang[:, 1], tang[:, 0]], axis=1)
            if float(np.mean(np.einsum("ij,ij->i", base - cen_uv, nrm))) < 0:
                nrm = -nrm
            p_out = camera.undistort_pixels(base + cfg.profile_half_px * nrm)
            p_in = camera.undistort_pixels(base - cfg.profile_half_px * nrm)
            margin = 0.5 / f
            ok = _inside_convex(p_in, polys[k], margin)
            for j, poly in enumerate(polys):
                ok &= ~_inside_convex(p_out, poly, -margin)
                if j != k:
                    # the inside of the profile must not reach the other plate either (touching corners)
                    ok &= ~_inside_convex(p_in, poly, -margin)
            inside_img = camera.in_image(base + cfg.profile_half_px * nrm, cfg.border_px) & camera.in_image(
                base - cfg.profile_half_px * nrm, cfg.border_px
            )
            ok &= inside_img
            if int(ok.sum()) < cfg.min_edge_points:
                continue
            uv = _sample_side(img32, base[ok], nrm[ok], s, level, contrast, cfg)
            if uv.shape[0] >= cfg.min_edge_points:
                out.append((k, e, uv))
    return out


def _edge_lines(T: RigidTransform, edges_target: Array) -> Array:
    """(M, 3) normalised-image lines of the 3D edges (M, 2, 3) at pose ``T``, ``a² + b² = 1``."""
    A = edges_target[:, 0] @ T.R.T + T.t
    B = edges_target[:, 1] @ T.R.T + T.t
    lines = np.cross(A, B)
    return np.asarray(lines / np.hypot(lines[:, 0], lines[:, 1])[:, None], dtype=np.float64)


def fit_plate_edges(
    region: HotRegion,
    camera: CameraModel,
    target: Target,
    T_init: RigidTransform,
    config: ThermalTargetConfig | None = None,
    iterations: int = 4,
) -> tuple[RigidTransform, PlateEdges] | None:
    """Model-based fit of the target pose to the image: project every plate's edges, sample the image's edge
    points across them (:func:`sample_plate_edges`), fit ``T_camera_target`` to the point-to-projected-edge
    distances (robust least squares), repeat. None if fewer than two edges of each plate are seen."""
    from scipy.optimize import least_squares

    cfg = config or ThermalTargetConfig()
    f = camera.fx
    T = T_init
    found: list[tuple[int, int, Array]] = []
    for _ in range(iterations):
        found = sample_plate_edges(region, camera, target, T, cfg)
        if not found:
            return None
        E = np.stack([target.plate_edges(k)[e] for k, e, _ in found])
        xy = [camera.undistort_pixels(uv) for _, _, uv in found]
        idx = np.concatenate([np.full(q.shape[0], m, np.int64) for m, q in enumerate(xy)])
        xyh = np.concatenate([np.concatenate(xy), np.ones((idx.size, 1))], axis=1)

        def fun(
            x: Array,
            E: Array = E,
            xyh: Array = xyh,
            idx: npt.NDArray[np.int64] = idx,
            T: RigidTransform = T,
        ) -> Array:
            Tx = RigidTransform(cv2.Rodrigues(x[:3])[0] @ T.R, T.t + x[3:])
            lines = _edge_lines(Tx, E)
            return np.asarray(f * np.einsum("ij,ij->i", xyh, lines[idx]), dtype=np.float64)

        sol = least_squares(fun, np.zeros(6), method="trf", loss="soft_l1", f_scale=1.0, max_nfev=25)
        T = RigidTransform(cv2.Rodrigues(sol.x[:3])[0] @ T.R, T.t + sol.x[3:])
    found = sample_plate_edges(region, camera, target, T, cfg)
    per_plate = [sum(1 for k, _, _ in found if k == p) for p in range(target.n_plates)]
    if min(per_plate, default=0) < 2:
        return None
    E = np.stack([target.plate_edges(k)[e] for k, e, _ in found])
    lines = _edge_lines(T, E)
    xy_l: list[Array] = []
    uv_l: list[Array] = []
    sig: list[float] = []
    for m, (_, _, uv) in enumerate(found):
        pts = camera.undistort_pixels(uv)
        r = f * (pts @ lines[m, :2] + lines[m, 2])
        rms = float(np.sqrt(np.mean(r * r)))
        keep = np.abs(r) <= max(3.0 * rms, 0.3)
        xy_l.append(pts[keep])
        uv_l.append(uv[keep])
        sig.append(max(float(np.sqrt(np.mean(r[keep] ** 2))), cfg.min_edge_sigma_px))
    edges = PlateEdges(
        E,
        np.array([k for k, _, _ in found], dtype=np.int64),
        np.array([e for _, e, _ in found], dtype=np.int64),
        tuple(xy_l),
        tuple(uv_l),
        np.asarray(sig, dtype=np.float64),
    )
    return T, edges


def edge_rms_px(camera: CameraModel, T: RigidTransform, edges: PlateEdges) -> float:
    """RMS distance (pixels) of the edge points from the projected plate edges at pose ``T``."""
    lines = _edge_lines(T, edges.edges_target)
    r = np.concatenate([q @ lines[m, :2] + lines[m, 2] for m, q in enumerate(edges.edge_xy)])
    return float(camera.fx * np.sqrt(np.mean(r * r)))


def plate_pose_candidates(
    image_c: npt.ArrayLike,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    config: ThermalTargetConfig | None = None,
    max_candidates: int = 8,
    keep_ratio: float = 2.5,
) -> list[PoseCandidate] | str:
    """Target pose hypotheses from one thermal image, each fitted to the plates' own edges
    (:func:`fit_plate_edges`), started from PnP of the silhouette corners; sorted by edge RMS. Which of the
    surviving hypotheses is right (half-turn, fold flip, a parallelogram's two diagonals) is left to the laser
    (:mod:`lasertherm.calibration.extrinsics`). Returns the reason (which plate) when none fits."""
    cfg = config or ThermalTargetConfig()
    region = hot_region(image_c, camera, cfg)
    if isinstance(region, str):
        return region
    poly = polygon_from_hull(region.hull_uv, outline.n_corners)
    if poly is None:
        return f"the heated region's outline is not a {outline.n_corners}-corner shape like the target's"
    rough = corner_pose_candidates(
        poly, camera, outline, target, max_rms_px=0.08 * float(np.ptp(poly, axis=0).max()) + 3.0
    )
    if not rough:
        return "no plausible target pose from the image (PnP of the outline corners)"
    out: list[PoseCandidate] = []
    missing: dict[int, int] = {}

    def dup(T: RigidTransform, cands: list[PoseCandidate]) -> bool:
        return any(
            c.T_camera_target.rotation_angle_to(T) < np.deg2rad(0.3)
            and c.T_camera_target.translation_distance_to(T) < 0.005
            for c in cands
        )

    # stage 1: two fitting rounds for every rough hypothesis; stage 2: two more for the plausible ones
    first: list[PoseCandidate] = []
    for cand in rough[:max_candidates]:
        got = fit_plate_edges(region, camera, target, cand.T_camera_target, cfg, iterations=1)
        if got is None:
            found = sample_plate_edges(region, camera, target, cand.T_camera_target, cfg)
            for p in range(target.n_plates):
                if sum(1 for k, _, _ in found if k == p) < 2:
                    missing[p] = missing.get(p, 0) + 1
            continue
        if not dup(got[0], first):
            first.append(PoseCandidate(got[0], cand.labels, edge_rms_px(camera, got[0], got[1]), got[1]))
    first.sort(key=lambda c: c.rms_px)
    for cand in first:
        if cand.rms_px > 2 * keep_ratio * first[0].rms_px + 1.0:
            continue
        got = fit_plate_edges(region, camera, target, cand.T_camera_target, cfg, iterations=2)
        if got is None or dup(got[0], out):
            continue
        out.append(PoseCandidate(got[0], cand.labels, edge_rms_px(camera, got[0], got[1]), got[1]))
    if not out:
        plate = max(missing, key=lambda p: missing[p]) if missing else 0
        return f"the edges of plate {plate} were not found in the thermal image"
    out.sort(key=lambda c: c.rms_px)
    best = out[0].rms_px
    return [c for c in out if c.rms_px <= keep_ratio * best + 0.3]
