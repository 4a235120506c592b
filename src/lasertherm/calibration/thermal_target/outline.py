"""The V target's outline as the camera sees it, from the target's geometry (:func:`outline_model`).

Per triangle a hinge edge (closest to the line where the two planes meet) and outer edges; the outline is
the cycle of the four outer edges: corners (4, 3) in the target frame (metres): the outer vertices and the
points where the outer edges of the two triangles meet near the hinge ends (the hinge vertices when there
is no slit).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.target import Target
from lasertherm.errors import CalibrationError

Array = npt.NDArray[np.float64]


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
