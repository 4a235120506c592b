"""Plate fitting: target pose hypotheses from the heated region and model-based plate edges.

:func:`plate_pose_candidates` (what the target method uses): the hot region and its silhouette
(:func:`hot_region`, :func:`polygon_from_hull`), pose candidates from its corners, then for each candidate
the plate edges projected from the target's geometry, sub-pixel edge points sampled along them
(:func:`sample_plate_edges`) and ``T_camera_target`` refined on them (:func:`fit_plate_edges`); edge points
in undistorted normalised coordinates ``xy``, RMS in pixels (:func:`edge_rms_px`). Any target geometry the
target YAML can describe, any vertex or plate order.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target.config import ThermalTargetConfig
from lasertherm.calibration.thermal_target.edges import (
    _inside_outside_c,
    _largest_hot_blob,
    _sample_side,
    _valid_image,
)
from lasertherm.calibration.thermal_target.outline import OutlineModel
from lasertherm.calibration.thermal_target.poses import PlateEdges, PoseCandidate, corner_pose_candidates
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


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
    img = _valid_image(image_c, camera)
    if img is None:
        return "most of the thermal image is invalid (NaN)"
    blob = _largest_hot_blob(img, cfg)
    if isinstance(blob, str):
        return blob
    temps = _inside_outside_c(img, blob, cfg)
    if isinstance(temps, str):
        return temps
    t_in, t_out = temps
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


def _profile_mask(
    base: Array, nrm: Array, k: int, polys: list[Array], camera: CameraModel, cfg: ThermalTargetConfig
) -> npt.NDArray[np.bool_]:
    """(n,) which edge profiles of plate ``k`` to sample (base points and outward normals (n, 2) px; plate
    polygons in undistorted ``xy``): the inside end on the plate, the outside end on no plate, the inside end
    on no other plate (touching corners), both ends inside the image."""
    p_out = camera.undistort_pixels(base + cfg.profile_half_px * nrm)
    p_in = camera.undistort_pixels(base - cfg.profile_half_px * nrm)
    margin = 0.5 / camera.fx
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
    return ok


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
            ok = _profile_mask(base, nrm, k, polys, camera, cfg)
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


def _is_duplicate(T: RigidTransform, cands: list[PoseCandidate]) -> bool:
    """``T`` is within 0.3° and 5 mm of one of ``cands``."""
    return any(
        c.T_camera_target.rotation_angle_to(T) < np.deg2rad(0.3)
        and c.T_camera_target.translation_distance_to(T) < 0.005
        for c in cands
    )


def _fit_rough(
    region: HotRegion,
    camera: CameraModel,
    target: Target,
    rough: list[PoseCandidate],
    cfg: ThermalTargetConfig,
    missing: dict[int, int],
) -> list[PoseCandidate]:
    """Stage 1 of :func:`plate_pose_candidates`: :func:`fit_plate_edges` (``iterations=1``) from every rough
    hypothesis, duplicates dropped, sorted by edge RMS; a plate with fewer than two edges found counts in
    ``missing`` (plate -> hypotheses that missed it)."""
    first: list[PoseCandidate] = []
    for cand in rough:
        got = fit_plate_edges(region, camera, target, cand.T_camera_target, cfg, iterations=1)
        if got is None:
            found = sample_plate_edges(region, camera, target, cand.T_camera_target, cfg)
            for p in range(target.n_plates):
                if sum(1 for k, _, _ in found if k == p) < 2:
                    missing[p] = missing.get(p, 0) + 1
            continue
        if not _is_duplicate(got[0], first):
            first.append(PoseCandidate(got[0], cand.labels, edge_rms_px(camera, got[0], got[1]), got[1]))
    first.sort(key=lambda c: c.rms_px)
    return first


def _fit_plausible(
    region: HotRegion,
    camera: CameraModel,
    target: Target,
    first: list[PoseCandidate],
    keep_ratio: float,
    cfg: ThermalTargetConfig,
) -> list[PoseCandidate]:
    """Stage 2 of :func:`plate_pose_candidates`: :func:`fit_plate_edges` (``iterations=2``) from the stage-1
    hypotheses whose edge RMS is within ``2 keep_ratio`` times the best (+ 1 px), duplicates dropped."""
    out: list[PoseCandidate] = []
    for cand in first:
        if cand.rms_px > 2 * keep_ratio * first[0].rms_px + 1.0:
            continue
        got = fit_plate_edges(region, camera, target, cand.T_camera_target, cfg, iterations=2)
        if got is None or _is_duplicate(got[0], out):
            continue
        out.append(PoseCandidate(got[0], cand.labels, edge_rms_px(camera, got[0], got[1]), got[1]))
    return out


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
    missing: dict[int, int] = {}
    # stage 1: two fitting rounds for every rough hypothesis; stage 2: two more for the plausible ones
    first = _fit_rough(region, camera, target, rough[:max_candidates], cfg, missing)
    out = _fit_plausible(region, camera, target, first, keep_ratio, cfg)
    if not out:
        plate = max(missing, key=lambda p: missing[p]) if missing else 0
        return f"the edges of plate {plate} were not found in the thermal image"
    out.sort(key=lambda c: c.rms_px)
    best = out[0].rms_px
    return [c for c in out if c.rms_px <= keep_ratio * best + 0.3]
