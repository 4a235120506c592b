"""Target pose hypotheses ``T_camera_target`` from the outline's corners (PnP).

:func:`corner_pose_candidates` / :func:`pose_candidates`: SQPNP and IPPE solutions, refined with
Levenberg–Marquardt, for every cyclic labelling of the image corners (``corners_uv`` (K, 2), distorted
pixels, against the outline's corners in the target frame, metres); the half-turn and fold-flip
ambiguities are left to the joint solver (:mod:`lasertherm.calibration.extrinsics`).
:class:`PoseCandidate` holds one hypothesis with its RMS (px) and, per plate, the image edges it explains
(:class:`PlateEdges`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target.edges import ThermalObservation
from lasertherm.calibration.thermal_target.outline import OutlineModel
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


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
