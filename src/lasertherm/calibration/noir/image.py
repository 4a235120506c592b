"""Steps 1–3 of the NoIR method on one (averaged) NoIR image: :func:`observe_noir_image`.

Ridge points, line painted out, outline (:mod:`.ridge`, :mod:`.outline`); the ridge points on the target
split at the hinge diagonal; per half a line (RANSAC + TLS, :mod:`.lines`); its crossings with the outer
edge and the hinge: :class:`NoirImageObservation` with the three image points ``crossings_xy`` (3, 2) in
the NoIR camera's undistorted normalised coordinates, left to right.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.noir.config import NoirConfig
from lasertherm.calibration.noir.lines import _angle, _inside_polygon, _intersect, _to_xy, fit_line_ransac
from lasertherm.calibration.noir.outline import find_outline
from lasertherm.calibration.noir.ridge import (
    RidgePoints,
    equalize,
    find_ridge_points,
    line_mask,
    paint_out_line,
)
from lasertherm.calibration.thermal_target import (
    ThermalObservation,
)
from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel

Array = npt.NDArray[np.float64]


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


def _find_line_and_outline(
    g: npt.NDArray[Any], camera: CameraModel, cfg: NoirConfig
) -> tuple[RidgePoints, npt.NDArray[np.uint8], ThermalObservation]:
    """Steps 1–2: the ridge points of the scan line, the image with the line painted out, the outline.
    Raises :class:`CalibrationError` if either is not found."""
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
    return ridge, painted, outline


def _hinge_diagonal(corners_xy: Array, c_all: Array, d_all: Array) -> tuple[int, int]:
    """The outline diagonal (corner indices) whose ends lie on opposite sides of the line ``c_all + s
    d_all`` (the more upright one if both): the hinge. :class:`CalibrationError` if neither."""
    nrm_all = np.array([-d_all[1], d_all[0]])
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
    return cands[0][2]


def _half_lines(
    pts: Array,
    corners_xy: Array,
    ha: int,
    hd: Array,
    outer: list[int],
    *,
    rng: np.random.Generator,
    cfg: NoirConfig,
    f: float,
) -> tuple[list[tuple[Array, Array]], list[int]]:
    """The line points split at the hinge (corner ``ha`` + direction ``hd``), a line fitted per half (the
    half of ``outer[0]``, then of ``outer[1]``): ``(point, direction)`` per half and its inlier count."""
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
    return lines, n_in


def _outer_crossing(
    c: Array, d: Array, corners_xy: Array, o: int, hinge: tuple[int, int], *, h: int, cfg: NoirConfig
) -> tuple[Array, int, float]:
    """Where half ``h``'s line ``c + s d`` crosses its outer edge (one of the two outline sides from the
    outer corner ``o`` to a hinge end, the crossing nearest the side's middle): ``(xy, h, angle °)``; NaN
    point where there is none or the angle is below ``min_crossing_angle_deg``."""
    best: tuple[Array, float] | None = None
    best_ang = float("nan")
    for k in hinge:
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
        return (np.full(2, np.nan), h, float("nan"))
    if best_ang < cfg.min_crossing_angle_deg:
        return (np.full(2, np.nan), h, best_ang)
    return (best[0], h, best_ang)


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
    ridge, painted, outline = _find_line_and_outline(g, camera, cfg)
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
    # hinge = the diagonal whose ends lie on opposite sides of the line (the more upright one if both)
    ha, hb = _hinge_diagonal(corners_xy, c_all, d_all)
    outer = [k for k in range(4) if k not in (ha, hb)]
    # split the line points at the hinge, a line per half
    hd = corners_xy[hb] - corners_xy[ha]
    lines, n_in = _half_lines(pts, corners_xy, ha, hd, outer, rng=rng, cfg=cfg, f=f)
    # the apex: each half's line meets the hinge diagonal (well conditioned, unlike the two nearly
    # collinear halves meeting each other); the mean of the two
    hits = [_intersect(c, d, corners_xy[ha], hd) for c, d in lines]
    if hits[0] is None or hits[1] is None:
        raise CalibrationError("the scan line runs along the hinge in the NoIR image")
    apex = (hits[0][0] + hits[1][0]) / 2.0
    crossings = [
        _outer_crossing(*lines[h], corners_xy, o, (ha, hb), h=h, cfg=cfg) for h, o in enumerate(outer)
    ]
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
