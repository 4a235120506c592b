"""Step 1 of :func:`lasertherm.calibration.pnp.solve_pnp`: validate the pairs (:func:`validate_pairs`).

Shapes ((N, 3) or (N, 2) laser points, metres; (N, 2) pixels), finite values, at least :data:`MIN_PAIRS`,
not all one point or on one line, and units (laser points in millimetres or centimetres, pixels given as
normalised coordinates are refused with what to do).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.pnp.problem import MIN_PAIRS, PnPConfig, PnPProblem, as_points_laser
from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel

Array = npt.NDArray[np.float64]


def _check_spread(P: Array, cfg: PnPConfig) -> None:
    """Refuse laser points that are (nearly) all one point or all on one line: the rotation about that line
    is then undetermined. Raises :class:`CalibrationError`."""
    c = P - P.mean(axis=0)
    sv = np.linalg.svd(c, compute_uv=False)
    extent = float(sv[0]) / np.sqrt(P.shape[0])
    if extent < 1e-6:
        raise CalibrationError(
            "degenerate geometry: all laser points are the same point; use pairs of distinct points"
        )
    off_line = float(sv[1]) / np.sqrt(P.shape[0])
    if off_line < cfg.min_off_line * extent:
        raise CalibrationError(
            f"degenerate geometry: the laser points lie on one line (RMS {1000 * off_line:.2g} mm off it "
            f"over {extent:.2g} m); add points off that line (other ranges and bearings)"
        )


def _check_units(P: Array, UV: Array, camera: CameraModel, cfg: PnPConfig) -> None:
    """Laser points in millimetres or centimetres, pixels that are normalised coordinates: refused."""
    rng = float(np.median(np.linalg.norm(P, axis=1)))
    if rng > cfg.max_range_m:
        raise InputError(
            f"the laser points' median range is {rng:.4g}, which in metres is beyond any calibration target "
            f"(limit {cfg.max_range_m:g} m): the pairs look like millimetres; divide x, y (and z) by 1000 "
            "(by 100 if they are centimetres): solve-pnp wants metres"
        )
    if max(camera.width, camera.height) >= 64 and float(np.max(np.abs(UV))) < 2.0:
        raise InputError(
            f"all pixels lie within ±2 of (0, 0) in a {camera.width}x{camera.height} image: these are "
            "normalised coordinates, not pixels; give u, v in pixels"
        )


def validate_pairs(
    p_laser: npt.ArrayLike,
    uv: npt.ArrayLike,
    camera: CameraModel,
    undistorted: bool = False,
    config: PnPConfig | None = None,
) -> PnPProblem:
    """Step 1: check the pairs (shapes, finite, count, spread, units) and set up the problem.

    Raises:
        InputError: shapes wrong, fewer than :data:`MIN_PAIRS` pairs, non-finite values, units wrong.
        CalibrationError: degenerate geometry (all one point, or on one line).
    """
    cfg = config or PnPConfig()
    # contiguous copies: OpenCV's fisheye bindings misread strided arrays (e.g. columns of a CSV table)
    P = np.ascontiguousarray(as_points_laser(p_laser))
    UV = np.ascontiguousarray(uv, dtype=np.float64)
    if UV.ndim != 2 or UV.shape[1] != 2 or UV.shape[0] != P.shape[0]:
        raise InputError(f"need one (u, v) pixel per laser point: {P.shape[0]} points, pixels {UV.shape}")
    if P.shape[0] < MIN_PAIRS:
        raise InputError(
            f"solve-pnp needs at least {MIN_PAIRS} point pairs, got {P.shape[0]}; add more pairs"
        )
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(UV))):
        raise InputError("point pairs contain NaN or Inf; remove those rows")
    _check_units(P, UV, camera, cfg)
    _check_spread(P, cfg)
    if undistorted:
        xy = np.stack([(UV[:, 0] - camera.cx) / camera.fx, (UV[:, 1] - camera.cy) / camera.fy], axis=1)
    else:
        xy = camera.undistort_pixels(UV)
    c = P - P.mean(axis=0)
    sv = np.linalg.svd(c, compute_uv=False)
    planar = bool(sv[2] <= 1e-9 * max(float(sv[0]), 1e-12))
    return PnPProblem(
        P=P,
        UV=UV,
        camera=camera,
        undistorted=undistorted,
        xy=np.ascontiguousarray(xy, dtype=np.float64),
        planar=planar,
        diagonal_px=float(math.hypot(camera.width, camera.height)),
    )
