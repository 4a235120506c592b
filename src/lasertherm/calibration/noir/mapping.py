"""Step 4 of the NoIR method: NoIR image points into the thermal image.

``affine`` (the paper's): per triangle half, the affine map of its three outline corners (raw pixels).
``homography`` (plane-induced, undistorted normalised coordinates): the rig's relative pose ``(R, t)``
(NoIR → thermal, from the essential matrix of all outline corners, refined over all plates:
:class:`RigGeometry`) and per plate ``H = R + t mᵀ`` with the plate's plane ``m = n / d`` in the NoIR
frame (Hartley & Zisserman §13.1). Points (N, 2), homographies (3, 3).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from lasertherm.errors import CalibrationError

Array = npt.NDArray[np.float64]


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
