"""The joint problem of the target method: its residuals (model) and the solver-ready observations.

Parameters ``x = [δ_cl (6), δ_ct_0 (6), ...]``: left perturbations ``R = exp([δω]×) R₀``, ``t = t₀ + δt``
of ``T_camera_laser`` and of every still pose's ``T_camera_target_k`` (radians, metres). Residuals per pose,
each divided by its noise (see the package docstring): laser point to its triangle's plane, scan end point
to the triangle's outer edge along the scan line, image edge point (undistorted normalised ``xy``, times
``f = fx`` so in pixels) to the projected outline side. :class:`_Pose` holds one pose's observations with a
fixed wing → triangle assignment (laser points (n, 3) in the laser frame, metres; the plate edges (M, 2, 3)
in the target frame); :func:`keep_plate_points` drops beams that miss their plate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from lasertherm.calibration.extrinsics.data import ExtrinsicsConfig, PoseData
from lasertherm.calibration.laser_features import VObservation
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import OutlineModel, PoseCandidate
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


@dataclass
class _Pose:
    """Solver-ready observations of one pose with a fixed wing→triangle assignment."""

    data: PoseData
    assign: tuple[int, int]
    T_camera_target_init: RigidTransform
    pts: list[Array]  # per wing (n, 3) laser frame
    sig_pts: list[float]
    ends: list[Array]
    dirs: list[Array]
    sig_ends: list[float]
    edge_xy: list[Array]
    sig_edge: list[float]
    edges_target: Array  # (M, 2, 3) the seen plate edges, target frame
    cand: PoseCandidate | None = None


def _perturb(T: RigidTransform, x: Array) -> RigidTransform:
    """``exp([x[:3]]×) R``, ``t + x[3:]`` (left perturbation)."""
    return RigidTransform(Rotation.from_rotvec(x[:3]).as_matrix() @ T.R, T.t + x[3:])


def _kabsch(src: Array, dst: Array) -> RigidTransform:
    """Proper rigid transform mapping ``src`` (N, 3) onto ``dst`` (N, 3) in the least-squares sense."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    H = (src - cs).T @ (dst - cd)
    U, _, Vt = np.linalg.svd(H)
    S = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0)])
    R = Vt.T @ S @ U.T
    return RigidTransform(R, cd - R @ cs)


def _line_crossing(e: Array, u: Array, A: Array, B: Array) -> tuple[Array, Array]:
    """For lines ``e + s u`` and ``A + t (B - A)`` (rows broadcast): the parameters ``(s, t)`` of closest
    approach. ``e``, ``u``: (3,); ``A``, ``B``: (M, 3)."""
    v = B - A
    w = e[None] - A
    uu = float(u @ u)
    uv = v @ u
    vv = np.einsum("ij,ij->i", v, v)
    wu = w @ u
    wv = np.einsum("ij,ij->i", w, v)
    det = -uu * vv + uv * uv
    det = np.where(np.abs(det) < 1e-12, 1e-12, det)
    s = (wu * vv - uv * wv) / det
    t = (uu * -wv - uv * -wu) / det
    return s, t


def _rodrigues(w: Array) -> Array:
    """Rotation matrix of the rotation vector ``w`` (3,)."""
    th = float(np.sqrt(w @ w))
    if th < 1e-15:
        return np.array([[1.0, -w[2], w[1]], [w[2], 1.0, -w[0]], [-w[1], w[0], 1.0]])
    k = w / th
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.asarray(np.eye(3) + np.sin(th) * K + (1.0 - np.cos(th)) * (K @ K), dtype=np.float64)


def _cross3(a: Array, b: Array) -> Array:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class _Problem:
    """Residuals of the joint problem; parameters ``x = [δ_cl (6), δ_ct_0 (6), ...]`` around ``T0``."""

    def __init__(
        self, poses: list[_Pose], target: Target, outline: OutlineModel, camera: CameraModel
    ) -> None:
        self.poses = poses
        self.target = target
        self.outline = outline
        self.f = camera.fx
        self.n_t = target.normals()
        self.d_t = target.plane_offsets()
        # outer edges per plate, padded to the same count by repeating the first (a repeat changes nothing)
        outer = [target.outer_edges(k) for k in range(2)]
        m = max(o.shape[0] for o in outer)
        self.outer = [np.concatenate([o, np.repeat(o[:1], m - o.shape[0], axis=0)]) for o in outer]
        # per pose, concatenated image edge points (homogeneous) with their side index and weight
        self._img: list[tuple[Array, npt.NDArray[np.int64], Array]] = []
        self._pts: list[tuple[Array, npt.NDArray[np.int64], Array]] = []
        for P in poses:
            xy = np.concatenate(P.edge_xy)
            side = np.concatenate([np.full(e.shape[0], i, np.int64) for i, e in enumerate(P.edge_xy)])
            w = np.concatenate([np.full(e.shape[0], 1.0 / P.sig_edge[i]) for i, e in enumerate(P.edge_xy)])
            self._img.append((np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1), side, w * self.f))
            pts = np.concatenate(P.pts)
            tri = np.concatenate([np.full(p.shape[0], P.assign[w_], np.int64) for w_, p in enumerate(P.pts)])
            wp = np.concatenate([np.full(p.shape[0], 1.0 / P.sig_pts[w_]) for w_, p in enumerate(P.pts)])
            self._pts.append((pts, tri, wp))
        # per pose: the outer edges of each wing's triangle (2 wings, 2 edges, 2 ends, 3), ends, directions
        self._oe = [np.stack([self.outer[P.assign[w]] for w in range(2)]) for P in poses]
        self._ends = [
            (np.stack(P.ends), np.stack(P.dirs), np.asarray(P.sig_ends, dtype=np.float64)) for P in poses
        ]
        self._sides = [
            (np.ascontiguousarray(P.edges_target[:, 0]), np.ascontiguousarray(P.edges_target[:, 1]))
            for P in poses
        ]

    def n_params(self) -> int:
        return 6 + 6 * len(self.poses)

    def transforms(
        self, x: Array, T_camera_laser_init: RigidTransform, T_camera_target_init: Sequence[RigidTransform]
    ) -> tuple[RigidTransform, list[RigidTransform]]:
        T_camera_laser = _perturb(T_camera_laser_init, x[:6])
        return T_camera_laser, [
            _perturb(T_camera_target_init[k], x[6 + 6 * k : 12 + 6 * k]) for k in range(len(self.poses))
        ]

    def _raw(
        self,
        k: int,
        R_cl: Array,
        t_cl: Array,
        R_ct: Array,
        t_ct: Array,
        *,
        scale_target: float = 1.0,
        scale_image: float = 1.0,
    ) -> dict[str, Array]:
        """Residuals of pose ``k`` at the given rotations and translations; ``scale_target`` multiplies every
        target coordinate (``Target.scaled``), ``scale_image`` the image edge points' normalised coordinates
        (a focal length ``scale_image`` times too large in the camera file)."""
        st = scale_target != 1.0
        n_c = self.n_t @ R_ct.T
        d_c = (self.d_t * scale_target if st else self.d_t) + n_c @ t_ct
        pts, tri, wp = self._pts[k]
        pc = pts @ R_cl.T + t_cl
        plane = (np.einsum("ij,ij->i", pc, n_c[tri]) - d_c[tri]) * wp
        # scan ends: offset along the scan line to the nearest crossing with an outer edge of the wing's
        # triangle that lies within the edge (both wings, both edges at once; see _line_crossing)
        R_tl = R_ct.T @ R_cl
        t_tl = R_ct.T @ (t_cl - t_ct)
        E, U, sig_e = self._ends[k]
        oe = self._oe[k] * scale_target if st else self._oe[k]
        e_t = E @ R_tl.T + t_tl
        u_t = U @ R_tl.T
        A = oe[:, :, 0]
        v = oe[:, :, 1] - A
        w_ = e_t[:, None, :] - A
        uu = np.sum(u_t * u_t, axis=1)[:, None]
        uv = np.einsum("wej,wj->we", v, u_t)
        vv = np.sum(v * v, axis=2)
        wu = np.einsum("wej,wj->we", w_, u_t)
        wv = np.sum(w_ * v, axis=2)
        det = -uu * vv + uv * uv
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        s_ = (wu * vv - uv * wv) / det
        t_ = (uu * -wv - uv * -wu) / det
        outside = np.maximum(np.maximum(-t_, t_ - 1.0), 0.0)
        j = np.argmin(outside + 1e-9 * np.abs(s_), axis=1)
        ends = s_[np.arange(2), j] / sig_e
        # image edge points to the projected outline sides
        sa, sb = self._sides[k]
        if st:
            sa, sb = sa * scale_target, sb * scale_target
        Ac = sa @ R_ct.T + t_ct
        Bc = sb @ R_ct.T + t_ct
        lines = np.stack(
            [
                Ac[:, 1] * Bc[:, 2] - Ac[:, 2] * Bc[:, 1],
                Ac[:, 2] * Bc[:, 0] - Ac[:, 0] * Bc[:, 2],
                Ac[:, 0] * Bc[:, 1] - Ac[:, 1] * Bc[:, 0],
            ],
            axis=1,
        )
        lines = lines / np.hypot(lines[:, 0], lines[:, 1])[:, None]
        xyh, side, wi = self._img[k]
        if scale_image != 1.0:
            xyh = np.concatenate([xyh[:, :2] * scale_image, xyh[:, 2:]], axis=1)
        edge = (xyh @ lines.T)[np.arange(xyh.shape[0]), side] * wi
        return {"plane": plane, "end": ends, "edge": edge}

    def pose_residuals(
        self, k: int, T_camera_laser: RigidTransform, T_camera_target: RigidTransform
    ) -> dict[str, Array]:
        """Normalised residuals of pose ``k`` by kind: ``plane``, ``end``, ``edge``."""
        return self._raw(k, T_camera_laser.R, T_camera_laser.t, T_camera_target.R, T_camera_target.t)

    def residuals(
        self,
        x: Array,
        T_camera_laser_init: RigidTransform,
        T_camera_target_init: Sequence[RigidTransform],
        scale_target: float = 1.0,
        scale_image: float = 1.0,
    ) -> Array:
        """All poses' normalised residuals at ``x``; the scales as in :meth:`_raw` (1: the files' values)."""
        R_cl = _rodrigues(x[:3]) @ T_camera_laser_init.R
        t_cl = T_camera_laser_init.t + x[3:6]
        out = []
        for k in range(len(self.poses)):
            xk = x[6 + 6 * k : 12 + 6 * k]
            r = self._raw(
                k,
                R_cl,
                t_cl,
                _rodrigues(xk[:3]) @ T_camera_target_init[k].R,
                T_camera_target_init[k].t + xk[3:],
                scale_target=scale_target,
                scale_image=scale_image,
            )
            out.extend([r["plane"], r["end"], r["edge"]])
        return np.concatenate(out)

    def sparsity(self) -> Array:
        rows = []
        n = self.n_params()
        for k, P in enumerate(self.poses):
            m = sum(p.shape[0] for p in P.pts) + 2 + sum(e.shape[0] for e in P.edge_xy)
            block = np.zeros((m, n))
            block[:, :6] = 1.0
            block[:, 6 + 6 * k : 12 + 6 * k] = 1.0
            n_img = sum(e.shape[0] for e in P.edge_xy)
            block[m - n_img :, :6] = 0.0  # image residuals do not depend on T_camera_laser
            rows.append(block)
        return np.concatenate(rows)

    def jacobian(
        self,
        x: Array,
        T_camera_laser_init: RigidTransform,
        T_camera_target_init: Sequence[RigidTransform],
        central: bool = True,
        scale_target: float = 1.0,
        scale_image: float = 1.0,
    ) -> Array:
        """Dense Jacobian by grouped differences (each pose's parameters only touch its rows), at the given
        scales (:meth:`residuals`)."""
        h = 1e-6 if central else 1e-7
        scales = (scale_target, scale_image)
        r0 = self.residuals(x, T_camera_laser_init, T_camera_target_init, *scales)

        def diff(dx: Array) -> Array:
            if central:
                return (
                    self.residuals(x + dx, T_camera_laser_init, T_camera_target_init, *scales)
                    - self.residuals(x - dx, T_camera_laser_init, T_camera_target_init, *scales)
                ) / (2 * h)
            return (self.residuals(x + dx, T_camera_laser_init, T_camera_target_init, *scales) - r0) / h

        J = np.zeros((r0.size, self.n_params()))
        rows = []
        start = 0
        for P in self.poses:
            m = sum(p.shape[0] for p in P.pts) + 2 + sum(e.shape[0] for e in P.edge_xy)
            rows.append((start, start + m))
            start += m
        for j in range(6):
            dx = np.zeros_like(x)
            dx[j] = h
            J[:, j] = diff(dx)
        for j in range(6):
            dx = np.zeros_like(x)
            dx[6 + j :: 6] = h
            dr = diff(dx)
            for k, (a, b) in enumerate(rows):
                J[a:b, 6 + 6 * k + j] = dr[a:b]
        return J


def _wing_points(v: VObservation, w: int, trim: int) -> Array:
    p = v.wings[w].points_laser
    if p.shape[0] > 2 * trim + 3:
        p = p[trim:-trim] if trim > 0 else p
    return p


def plate_point_mask(
    pts_laser: Array,
    T_camera_laser: RigidTransform,
    T_camera_target: RigidTransform,
    target: Target,
    plate: int,
    margin: float,
) -> npt.NDArray[np.bool_]:
    """(N,) laser points that fall on ``plate`` (inside its polygon shrunk by ``margin`` metres, in the
    plate's plane) at the given transforms: beams through a slit, onto a backing behind the plates or past an
    edge are not plate points."""
    T_target_laser = T_camera_target.inverse() @ T_camera_laser
    p = T_target_laser.apply(pts_laser)
    poly = target.plates[plate]
    n = target.normals()[plate]
    c = poly.mean(axis=0)
    e = np.roll(poly, -1, axis=0) - poly
    out_n = np.cross(e, n)  # outward in-plane normals (the polygon runs counter-clockwise about n)
    out_n /= np.linalg.norm(out_n, axis=1, keepdims=True)
    dist = (p - c) @ out_n.T - np.einsum("ij,ij->i", poly - c, out_n)[None]
    return np.asarray(np.all(dist <= -margin, axis=1), dtype=np.bool_)


def keep_plate_points(
    P: _Pose,
    T_camera_laser: RigidTransform,
    T_camera_target: RigidTransform,
    target: Target,
    cfg: ExtrinsicsConfig,
) -> None:
    """Drop each wing's points that do not fall on its plate (:func:`plate_point_mask`, ``plate_margin``);
    a wing keeps all its points if fewer than ``min_points_per_wing`` would remain."""
    for w in range(2):
        m = plate_point_mask(P.pts[w], T_camera_laser, T_camera_target, target, P.assign[w], cfg.plate_margin)
        if int(m.sum()) >= cfg.laser.min_points_per_wing:
            P.pts[w] = P.pts[w][m]


def _make_pose(pd: PoseData, cand: PoseCandidate, assign: tuple[int, int], config: ExtrinsicsConfig) -> _Pose:
    pts = [_wing_points(pd.v, w, config.end_trim_beams) for w in range(2)]
    if cand.edges is None:
        raise CalibrationError("internal: a pose hypothesis without image edges")
    ed = cand.edges
    return _Pose(
        data=pd,
        assign=assign,
        T_camera_target_init=cand.T_camera_target,
        pts=pts,
        sig_pts=[max(pd.v.wings[w].rms, config.min_range_sigma) for w in range(2)],
        ends=[pd.v.wings[w].end_laser for w in range(2)],
        dirs=[np.array([*pd.v.wings[w].direction, 0.0]) for w in range(2)],
        sig_ends=[max(pd.v.wings[w].end_sigma, config.min_end_sigma) for w in range(2)],
        edge_xy=list(ed.edge_xy),
        sig_edge=[float(x) for x in ed.sigma_px],
        edges_target=ed.edges_target,
        cand=cand,
    )
