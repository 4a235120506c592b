"""Laser–thermal extrinsic calibration with the V target (issue 6, paper §3.3, after Dong & Isler 2016).

Unknowns: ``T_camera_laser`` and, for every still pose ``k``, ``T_camera_target_k``. Observations per pose
(:class:`PoseData`): the two wings of the V in the (averaged) scan, their outer end points, and the sub-pixel
edge points of the target's four outline sides in the (averaged) thermal image.

1. Initial estimate (closed form per pose, consensus over poses): for every image pose hypothesis (PnP of the
   outline corners: labellings × fold flips, :func:`thermal_target.pose_candidates`) and every wing→triangle
   assignment, the scan's apex and end points are placed on the hinge and on the outer edges by their mutual
   distances (three unknown edge parameters), which gives ``T_target_laser`` by Kabsch and so a candidate
   ``T_camera_laser = T_camera_target T_target_laser``. The candidate agreed on by most poses wins (this also
   resolves the half-turn ambiguity with the laser and the image together); its agreeing candidates are
   averaged. Per pose, the hypothesis that fits best with it (the target pose refined with the extrinsic
   held fixed) is kept. A rival cluster agreed on by almost as many poses is solved too; if it fits about
   as well, the recording is refused as ambiguous (all poses at one tilt).
2. One joint robust nonlinear least squares (``scipy.optimize.least_squares``, soft-L1) over
   ``T_camera_laser`` and all ``T_camera_target_k`` (bundle-adjustment style), every residual divided by its
   noise:

   - laser point to its triangle's plane: ``(n_c · (R_cl p + t_cl) - d_c) / σ_wing`` (σ from the wing's fit);
   - scan end point to the triangle's outer edge, along the scan line: the offset ``s`` from the observed end
     to where the scan line crosses the edge, ``/ σ_end`` (one beam's footprint, uniform: ``/√12``);
   - image edge point to the projected outline edge: ``f · (l · (x, y, 1)) / |l_xy| / σ_edge`` with
     ``l = A_c × B_c`` (undistorted normalised coordinates, f = fx).

   Poses whose normalised RMS residual is far above the others are dropped and the problem is solved again.
3. Covariance ``(JᵀJ)⁻¹ · max(1, χ²/dof)`` at the solution (plain residuals, grouped central differences).
   ``T_camera_laser`` is perturbed on the left, ``R = exp([δω]×) R₀``, ``t = t₀ + δt``: the σ of the rotation
   is about the camera's axes (degrees), of the translation along them (mm). A set of poses whose σ exceeds
   the limits is refused with the motion that is missing (eigenvector of the marginal covariance).
   :func:`cramer_rao_bound` evaluates the same information at the truth.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix
from scipy.spatial.transform import Rotation

from lasertherm.calibration.laser_features import (
    NOMINAL_T_CAMERA_LASER,
    LaserFeatureConfig,
    VObservation,
    detect_v,
    hinge_segment,
    place_on_edges,
)
from lasertherm.calibration.still_poses import StillPose, StillPoseConfig, find_still_poses
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import (
    OutlineModel,
    PoseCandidate,
    ThermalObservation,
    ThermalTargetConfig,
    outline_model,
    plate_pose_candidates,
)
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ExtrinsicsConfig:
    """Settings of the target method."""

    laser: LaserFeatureConfig = field(default_factory=LaserFeatureConfig)
    thermal: ThermalTargetConfig = field(default_factory=ThermalTargetConfig)
    still: StillPoseConfig = field(default_factory=StillPoseConfig)
    T_camera_laser_guess: RigidTransform | None = NOMINAL_T_CAMERA_LASER
    min_poses: int = 3
    loss: str = "soft_l1"
    f_scale: float = 3.0
    outlier_factor: float = 3.0
    outlier_min_rms: float = 3.0
    consensus_rot_deg: float = 8.0
    consensus_trans: float = 0.15
    max_initial_rms: float = 8.0
    min_range_sigma: float = 0.0005
    min_end_sigma: float = 0.0005
    max_sigma_rot_deg: float = 0.15
    max_sigma_trans_mm: float = 5.0
    max_hypotheses: int = 4
    rival_fraction: float = 0.75
    ambiguity_ratio: float = 1.5
    end_trim_beams: int = 1
    assign_ratio: float = 3.0
    misfit_refuse: float = 5.0
    plate_margin: float = 0.004
    max_inflation: float = 8.0
    note_inflation: float = 2.0


@dataclass(frozen=True)
class PoseData:
    """The features of one still pose.

    ``label``: a name for messages (``pose 3``); ``v``: laser V; ``thermal``: image outline;
    ``candidates``: image pose hypotheses."""

    label: str
    stamp_ns: int
    v: VObservation
    thermal: ThermalObservation | None
    candidates: tuple[PoseCandidate, ...]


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


@dataclass(frozen=True)
class ExtrinsicsResult:
    """Outcome of the calibration.

    Attributes:
        T_camera_laser: the extrinsic, ``p_camera = T_camera_laser @ p_laser``.
        covariance: (6, 6) of ``(δω [rad], δt [m])`` (left perturbation, camera axes).
        sigma: (6,) ``[σ_rx, σ_ry, σ_rz]`` degrees and ``[σ_tx, σ_ty, σ_tz]`` millimetres.
        T_camera_target: per used pose.
        poses_used: labels; poses_rejected: ``(label, reason)``.
        residuals: statistics per residual kind (RMS in physical units and in σ).
        information_eigen: eigenvalues of the scaled marginal information (rad·1 m and m).
        method: ``target`` (or ``noir``).
    """

    T_camera_laser: RigidTransform
    covariance: Array
    sigma: Array
    T_camera_target: tuple[RigidTransform, ...]
    poses_used: tuple[str, ...]
    poses_rejected: tuple[tuple[str, str], ...]
    residuals: dict[str, float]
    information_eigen: Array
    method: str = "target"
    pose_data: tuple[PoseData, ...] = ()
    pose_residuals: tuple[dict[str, Array], ...] = ()
    notes: tuple[str, ...] = ()
    inflation: float = 1.0

    @property
    def sigma_rotation_deg(self) -> Array:
        return self.sigma[:3].copy()

    @property
    def sigma_translation_mm(self) -> Array:
        return self.sigma[3:].copy()


# ---- small geometry helpers --------------------------------------------------------------------------------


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


# ---- the model ------------------------------------------------------------------------------------------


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

    def _raw(self, k: int, R_cl: Array, t_cl: Array, R_ct: Array, t_ct: Array) -> dict[str, Array]:
        n_c = self.n_t @ R_ct.T
        d_c = self.d_t + n_c @ t_ct
        pts, tri, wp = self._pts[k]
        pc = pts @ R_cl.T + t_cl
        plane = (np.einsum("ij,ij->i", pc, n_c[tri]) - d_c[tri]) * wp
        # scan ends: offset along the scan line to the nearest crossing with an outer edge of the wing's
        # triangle that lies within the edge (both wings, both edges at once; see _line_crossing)
        R_tl = R_ct.T @ R_cl
        t_tl = R_ct.T @ (t_cl - t_ct)
        E, U, sig_e = self._ends[k]
        oe = self._oe[k]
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
        edge = (xyh @ lines.T)[np.arange(xyh.shape[0]), side] * wi
        return {"plane": plane, "end": ends, "edge": edge}

    def pose_residuals(
        self, k: int, T_camera_laser: RigidTransform, T_camera_target: RigidTransform
    ) -> dict[str, Array]:
        """Normalised residuals of pose ``k`` by kind: ``plane``, ``end``, ``edge``."""
        return self._raw(k, T_camera_laser.R, T_camera_laser.t, T_camera_target.R, T_camera_target.t)

    def residuals(
        self, x: Array, T_camera_laser_init: RigidTransform, T_camera_target_init: Sequence[RigidTransform]
    ) -> Array:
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
    ) -> Array:
        """Dense Jacobian by grouped differences (each pose's parameters only touch its rows)."""
        h = 1e-6 if central else 1e-7
        r0 = self.residuals(x, T_camera_laser_init, T_camera_target_init)

        def diff(dx: Array) -> Array:
            if central:
                return (
                    self.residuals(x + dx, T_camera_laser_init, T_camera_target_init)
                    - self.residuals(x - dx, T_camera_laser_init, T_camera_target_init)
                ) / (2 * h)
            return (self.residuals(x + dx, T_camera_laser_init, T_camera_target_init) - r0) / h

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


# ---- building the observations ----------------------------------------------------------------------------


def extract_pose(
    pose: StillPose,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    config: ExtrinsicsConfig,
    label: str | None = None,
) -> PoseData | str:
    """Features of one still pose, or the reason why it cannot be used."""
    name = label or f"pose {pose.index}"
    v = detect_v(pose.scan, target, camera, config.T_camera_laser_guess, config.laser)
    if v is None:
        return "scan side: no V target in the scan (no two straight wings at the target's opening angle)"
    cands = plate_pose_candidates(pose.image_c, camera, target, outline, config.thermal)
    if isinstance(cands, str):
        return f"image side: {cands}"
    return PoseData(name, pose.scan.stamp_ns, v, None, tuple(cands))


def _wing_points(v: VObservation, w: int, trim: int) -> Array:
    p = v.wings[w].points_laser
    if p.shape[0] > 2 * trim + 3:
        p = p[trim:-trim] if trim > 0 else p
    return p


def _candidates_of_pose(
    pd: PoseData, target: Target, outline: OutlineModel
) -> list[tuple[RigidTransform, PoseCandidate, tuple[int, int]]]:
    """Candidate ``T_camera_laser`` from one pose (closed form; see the module doc)."""
    hinge = hinge_segment(target)
    A_l = pd.v.apex_laser
    E_l = [pd.v.wings[0].end_laser, pd.v.wings[1].end_laser]
    out = []
    for assign in ((0, 1), (1, 0)):
        sols = []
        for e0 in target.outer_edges(assign[0]):
            for e1 in target.outer_edges(assign[1]):
                sols.extend(place_on_edges(A_l, E_l, hinge, [e0, e1]))
        for A_t, E0_t, E1_t in sols:
            src = np.stack([A_l, E_l[0], E_l[1]])
            dst = np.stack([A_t, E0_t, E1_t])
            T_target_laser = _kabsch(src, dst)
            for cand in pd.candidates:
                out.append((cand.T_camera_target @ T_target_laser, cand, assign))
    return out


def _mean_transform(Ts: list[RigidTransform]) -> RigidTransform:
    R = Rotation.from_matrix(np.stack([T.R for T in Ts])).mean().as_matrix()
    return RigidTransform(R, np.mean([T.t for T in Ts], axis=0))


def initial_estimates(
    poses: Sequence[PoseData], target: Target, outline: OutlineModel, config: ExtrinsicsConfig
) -> list[tuple[RigidTransform, int]]:
    """Consensus closed-form estimates of ``T_camera_laser``: the per-pose candidate agreed on by most poses
    (within ``consensus_rot_deg`` / ``consensus_trans``), averaged with the nearest candidate of each
    agreeing pose; and, if another candidate outside that cluster is agreed on by almost as many poses
    (``rival_fraction``), that rival too. Returns ``[(T, n_agreeing_poses), ...]``, best first."""
    per_pose = [_candidates_of_pose(pd, target, outline) for pd in poses]
    flat = [(k, c[0]) for k, cs in enumerate(per_pose) for c in cs]
    if not flat:
        raise CalibrationError(
            "the scan's V and the thermal outline fit together in no pose; check that the target file "
            "matches the target used"
        )
    rot_tol = np.deg2rad(config.consensus_rot_deg)
    Rs = np.stack([T.R for _, T in flat])
    ts = np.stack([T.t for _, T in flat])
    owner = np.array([k for k, _ in flat])
    cos_tol = np.cos(rot_tol)
    scores: list[tuple[int, float]] = []
    closes = []
    for i in range(len(flat)):
        cosang = (np.einsum("ijk,jk->i", Rs, Rs[i]) - 1.0) / 2.0
        dist = np.linalg.norm(ts - ts[i], axis=1)
        close = (cosang >= cos_tol) & (dist <= config.consensus_trans)
        closes.append(close)
        scores.append((len(set(owner[close].tolist())), -float(np.sum(dist[close]))))

    def estimate(i: int) -> RigidTransform:
        cosang = (np.einsum("ijk,jk->i", Rs, Rs[i]) - 1.0) / 2.0
        dist = np.linalg.norm(ts - ts[i], axis=1)
        cost = (1.0 - cosang) / (1.0 - cos_tol) + dist / config.consensus_trans
        members = []
        for k in range(len(poses)):
            idx = np.flatnonzero((owner == k) & closes[i])
            if idx.size:
                members.append(flat[int(idx[np.argmin(cost[idx])])][1])
        return _mean_transform(members)

    order = sorted(range(len(flat)), key=lambda i: scores[i], reverse=True)
    best = order[0]
    out = [(estimate(best), scores[best][0])]
    for i in order[1:]:
        if scores[i][0] < max(config.min_poses, config.rival_fraction * scores[best][0]):
            break
        if not closes[best][i]:
            out.append((estimate(i), scores[i][0]))
            break
    return out


def initial_estimate(
    poses: Sequence[PoseData], target: Target, outline: OutlineModel, config: ExtrinsicsConfig
) -> RigidTransform:
    """The best of :func:`initial_estimates`."""
    return initial_estimates(poses, target, outline, config)[0][0]


def choose_hypotheses(
    poses: Sequence[PoseData],
    T_camera_laser: RigidTransform,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    config: ExtrinsicsConfig,
) -> list[tuple[_Pose, float]]:
    """Per pose: the image hypothesis and wing assignment that fit best with ``T_camera_laser`` held fixed
    (the pose's ``T_camera_target`` refined by a small robust least squares), and its normalised RMS
    residual."""
    out: list[tuple[_Pose, float]] = []
    for pd in poses:
        best: tuple[_Pose, float] | None = None
        top = pd.candidates[0].rms_px
        for cand in pd.candidates[: config.max_hypotheses]:
            if cand.rms_px > 3.0 * top + 1.0:
                continue
            trials = []
            for assign in ((0, 1), (1, 0)):
                P = _make_pose(pd, cand, assign, config)
                prob = _Problem([P], target, outline, camera)
                r0 = prob.residuals(np.zeros(12), T_camera_laser, [P.T_camera_target_init])
                trials.append((float(np.sqrt(np.mean(r0 * r0))), P, prob))
            # the wing -> triangle assignment that fits far worse before refinement is not refined
            low = min(t[0] for t in trials)
            for rms0, P, prob in trials:
                if rms0 > config.assign_ratio * low:
                    continue

                def fun(xp: Array, prob: _Problem = prob, P: _Pose = P) -> Array:
                    return prob.residuals(
                        np.concatenate([np.zeros(6), xp]), T_camera_laser, [P.T_camera_target_init]
                    )

                sol = least_squares(
                    fun, np.zeros(6), method="trf", loss=config.loss, f_scale=config.f_scale, max_nfev=8
                )
                P.T_camera_target_init = _perturb(P.T_camera_target_init, sol.x)
                r = fun(np.zeros(6))
                rms = float(np.sqrt(np.mean(r * r)))
                if best is None or rms < best[1]:
                    best = (P, rms)
        if best is not None:
            keep_plate_points(best[0], T_camera_laser, best[0].T_camera_target_init, target, config)
            out.append(best)
    return out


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


@dataclass
class _Solution:
    T_camera_laser: RigidTransform
    T_camera_target: list[RigidTransform]
    cov: Array  # (6, 6) inverse information (not scaled)
    chi2: float
    dof: int
    per_pose: list[dict[str, Array]]
    cov_poses: Array | None = None  # (6, 6) cluster-robust (per-pose sandwich) covariance


def _type_rms(per_pose: Sequence[dict[str, Array]]) -> dict[str, float]:
    """RMS of the normalised residuals of each kind (1 when the residuals have the noise they should)."""
    out = {}
    for kind in ("plane", "end", "edge"):
        r = np.concatenate([p[kind] for p in per_pose])
        out[kind] = float(np.sqrt(np.mean(r * r))) if r.size else 0.0
    return out


def _solve(
    problem: _Problem,
    T_camera_laser_init: RigidTransform,
    T_camera_target_init: list[RigidTransform],
    config: ExtrinsicsConfig,
) -> _Solution:
    x0 = np.zeros(problem.n_params())
    res = least_squares(
        problem.residuals,
        x0,
        # sparse: each pose's rows touch only the extrinsic's and its own 6 columns (lsmr multiplies faster)
        jac=lambda x, a, b: csr_matrix(problem.jacobian(x, a, b, central=False)),
        method="trf",
        tr_solver="lsmr",
        loss=config.loss,
        f_scale=config.f_scale,
        args=(T_camera_laser_init, T_camera_target_init),
        x_scale="jac",
        xtol=1e-10,
        ftol=1e-10,
        gtol=1e-10,
        max_nfev=60,
    )
    T_camera_laser, T_camera_target = problem.transforms(res.x, T_camera_laser_init, T_camera_target_init)
    # re-linearise at the solution (x = 0 around it) for the covariance
    z = np.zeros(problem.n_params())
    r = problem.residuals(z, T_camera_laser, T_camera_target)
    J = problem.jacobian(z, T_camera_laser, T_camera_target)
    H = J.T @ J
    dof = max(r.size - problem.n_params(), 1)
    chi2 = float(r @ r)
    try:
        cov = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(H)
    # cluster-robust covariance with the poses as clusters: Hinv (sum_k g_k g_k^T) Hinv, g_k = J_k^T r_k.
    # It holds what varies from pose to pose but the noise model does not know (edge-point bias, intrinsics
    # errors, residual misfit); N / (N - 1) is the small-sample correction.
    G = np.zeros_like(H)
    start = 0
    for P in problem.poses:
        m = sum(p.shape[0] for p in P.pts) + 2 + sum(e.shape[0] for e in P.edge_xy)
        g = J[start : start + m].T @ r[start : start + m]
        G += np.outer(g, g)
        start += m
    n_pose = len(problem.poses)
    cov_poses = (cov @ G @ cov)[:6, :6] * n_pose / max(n_pose - 1, 1)
    per_pose = [
        problem.pose_residuals(k, T_camera_laser, T_camera_target[k]) for k in range(len(problem.poses))
    ]
    return _Solution(
        T_camera_laser,
        T_camera_target,
        np.asarray(cov[:6, :6], dtype=np.float64),
        chi2,
        dof,
        per_pose,
        np.asarray(cov_poses, dtype=np.float64),
    )


def honest_covariance(sol: _Solution) -> tuple[Array, float]:
    """The reported covariance of ``T_camera_laser`` (6, 6) and its inflation over the noise model.

    ``C_model = (JᵀJ)⁻¹ · max(1, χ²/dof)`` holds the noise the residuals are normalised by; the per-pose
    sandwich ``C_poses`` (see :func:`_solve`) holds errors that are common to the points of one pose but vary
    from pose to pose. Reported: ``C_model + (C_poses - C_model)₊`` (the positive part, eigenvalue by
    eigenvalue): at least either of the two in every direction, times ``(t_0.975(N-1) / z_0.975)²`` because
    the scatter is estimated from only N poses (Student's t: σ × 1.21 for 8 poses, × 1.12 for 12). Returns
    ``(C, factor)`` with ``factor`` the largest ratio over the six axes of the σ (before the t factor) to the
    noise model's σ: how much the data disagree beyond their noise."""
    from scipy.stats import t as student_t

    c_noise = sol.cov
    c_model = c_noise * max(1.0, sol.chi2 / sol.dof)
    if sol.cov_poses is None:
        return c_model, 1.0
    D = sol.cov_poses - c_model
    D = (D + D.T) / 2.0
    w, V = np.linalg.eigh(D)
    C = c_model + (V * np.maximum(w, 0.0)) @ V.T
    ratio = np.sqrt(np.diag(C) / np.maximum(np.diag(c_noise), 1e-30))
    n = max(len(sol.per_pose), 2)
    t_factor = (float(student_t.ppf(0.975, n - 1)) / 1.959964) ** 2
    return np.asarray(C * t_factor, dtype=np.float64), float(np.max(ratio))


_MOTION_ADVICE = {
    "rx": "tilt the target about its horizontal axis (lean it towards and away from the sensors) at some "
    "poses and vary the height at which the scan crosses it",
    "ry": "move the target to the left and right of the image and turn it about its vertical axis",
    "rz": "place the target at the left and right of the image and roll it about the viewing direction",
    "tx": "move the target to the left and right of the image and turn it about its vertical axis",
    "ty": "tilt the target about its horizontal axis at some poses and vary the height at which the scan "
    "crosses it",
    "tz": "vary the distance of the target (near and far poses)",
}


def degeneracy_check(cov: Array, config: ExtrinsicsConfig) -> str | None:
    """None if the marginal covariance of ``T_camera_laser`` (6×6, rad / m) is within the limits, else a
    one-line reason naming the missing motion."""
    sig = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sr = np.rad2deg(sig[:3])
    st = sig[3:] * 1000.0
    if (
        np.all(np.isfinite(sig))
        and sr.max() <= config.max_sigma_rot_deg
        and st.max() <= config.max_sigma_trans_mm
    ):
        return None
    # weakest direction of the scaled covariance (rad·1 m vs m)
    w, V = np.linalg.eigh(np.nan_to_num(cov, nan=1e6, posinf=1e6))
    v = V[:, int(np.argmax(w))]
    names = ["rx", "ry", "rz", "tx", "ty", "tz"]
    key = names[int(np.argmax(np.abs(v)))]
    return (
        f"the poses leave the extrinsic poorly determined (σ rotation up to {sr.max():.2f}°, translation "
        f"up to {st.max():.1f} mm; weakest: {key}); {_MOTION_ADVICE[key]}"
    )


def _solve_from(
    T_camera_laser_init: RigidTransform,
    poses: Sequence[PoseData],
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    cfg: ExtrinsicsConfig,
    rej: list[tuple[str, str]],
) -> tuple[_Solution, list[_Pose], list[tuple[str, str]]]:
    """Hypotheses per pose, joint solve and outlier-pose rejection from one initial ``T_camera_laser``."""
    work: list[_Pose] = []
    chosen = choose_hypotheses(poses, T_camera_laser_init, camera, target, outline, cfg)
    med = float(np.median([r for _, r in chosen])) if chosen else 0.0
    for P, rms in chosen:
        if rms > max(cfg.max_initial_rms, cfg.outlier_factor * 2 * med):
            rej.append((P.data.label, f"laser and image disagree with the other poses (RMS {rms:.0f} σ)"))
        else:
            work.append(P)
    sol: _Solution | None = None
    refiltered = False
    for _ in range(4):
        if len(work) < cfg.min_poses:
            raise CalibrationError(
                f"only {len(work)} consistent still pose(s) remain (need at least {cfg.min_poses}); "
                "record more poses with the whole target in the image and in the scan"
            )
        problem = _Problem(work, target, outline, camera)
        sol = _solve(problem, T_camera_laser_init, [p.T_camera_target_init for p in work], cfg)
        if not refiltered:
            # the plate points again, at the joint solution (the initial estimate can be a centimetre off)
            refiltered = True
            before = [sum(q.shape[0] for q in P.pts) for P in work]
            for k, P in enumerate(work):
                P.pts = [_wing_points(P.data.v, w, cfg.end_trim_beams) for w in range(2)]
                keep_plate_points(P, sol.T_camera_laser, sol.T_camera_target[k], target, cfg)
            if before != [sum(q.shape[0] for q in P.pts) for P in work]:
                for k in range(len(work)):
                    work[k].T_camera_target_init = sol.T_camera_target[k]
                T_camera_laser_init = sol.T_camera_laser
                problem = _Problem(work, target, outline, camera)
                sol = _solve(problem, T_camera_laser_init, [p.T_camera_target_init for p in work], cfg)
        pose_rms = np.array([np.sqrt(np.mean(np.concatenate(list(r.values())) ** 2)) for r in sol.per_pose])
        limit = max(cfg.outlier_min_rms, cfg.outlier_factor * float(np.median(pose_rms)))
        bad = np.flatnonzero(pose_rms > limit)
        if bad.size == 0:
            break
        worst = int(bad[np.argmax(pose_rms[bad])])
        rej.append((work[worst].data.label, f"outlier (normalised RMS residual {pose_rms[worst]:.1f})"))
        T_camera_laser_init = sol.T_camera_laser
        for k in range(len(work)):
            work[k].T_camera_target_init = sol.T_camera_target[k]
        del work[worst]
        sol = None
    if sol is None:
        problem = _Problem(work, target, outline, camera)
        sol = _solve(problem, T_camera_laser_init, [p.T_camera_target_init for p in work], cfg)
    return sol, work, rej


def solve_extrinsics(
    poses: Sequence[PoseData],
    camera: CameraModel,
    target: Target,
    config: ExtrinsicsConfig | None = None,
    rejected: Sequence[tuple[str, str]] = (),
    check_degeneracy: bool = True,
    check_model: bool = True,
) -> ExtrinsicsResult:
    """Initial estimate, joint robust solve, outlier poses, model check (misfit far beyond the noise:
    refused naming the suspect input), honest covariance (:func:`honest_covariance`), degeneracy check."""
    cfg = config or ExtrinsicsConfig()
    outline = outline_model(target)
    if len(poses) < cfg.min_poses:
        raise CalibrationError(
            f"only {len(poses)} usable still pose(s) with the target seen by laser and camera (need at least "
            f"{cfg.min_poses}); record more poses, holding the target still for a second at each"
        )
    seeds = initial_estimates(poses, target, outline, cfg)
    runs = []
    for T_seed, _ in seeds:
        try:
            runs.append(_solve_from(T_seed, poses, camera, target, outline, cfg, list(rejected)))
        except CalibrationError:
            if len(seeds) == 1:
                raise
    if not runs:
        raise CalibrationError(
            "no consistent solution: the poses' laser and image features disagree; check the target file"
        )
    runs.sort(key=lambda r: r[0].chi2 / r[0].dof)
    sol, work, rej = runs[0]
    if len(runs) > 1:
        other = runs[1][0]
        far = (
            sol.T_camera_laser.rotation_angle_to(other.T_camera_laser) > np.deg2rad(0.5)
            or sol.T_camera_laser.translation_distance_to(other.T_camera_laser) > 0.01
        )
        if far and other.chi2 / other.dof < cfg.ambiguity_ratio * sol.chi2 / sol.dof:
            dz = float(np.linalg.norm(sol.T_camera_laser.t - other.T_camera_laser.t) * 1000.0)
            raise CalibrationError(
                "the poses fit two different extrinsics equally well (they differ by "
                f"{np.rad2deg(sol.T_camera_laser.rotation_angle_to(other.T_camera_laser)):.2f}° and "
                f"{dz:.0f} mm: the scan height "
                "above or below the target's middle is ambiguous when all poses are at one tilt); tilt the "
                "target about its horizontal axis (lean it towards and away from the sensors) at some poses"
            )
    kinds = _type_rms(sol.per_pose)
    cov, factor = honest_covariance(sol)
    if check_model and (max(kinds.values()) > cfg.misfit_refuse or factor > cfg.max_inflation):
        raise CalibrationError(_misfit_message(work, sol, kinds, factor, camera, target, outline, cfg))
    if check_degeneracy:
        reason = degeneracy_check(sol.cov * max(1.0, sol.chi2 / sol.dof), cfg)
        if reason is not None:
            raise CalibrationError(reason)
    notes: list[str] = []
    if factor > cfg.note_inflation:
        notes.append(
            f"σ inflated up to {factor:.1f}x over the noise model (residual misfit in noise units: laser "
            f"plane {kinds['plane']:.1f}, scan ends {kinds['end']:.1f}, image edges {kinds['edge']:.1f}; "
            "pose-to-pose scatter): the data agree less well than their noise says; a camera file or target "
            "file slightly off does this"
        )
    sig = np.sqrt(np.maximum(np.diag(cov), 0.0))
    sigma = np.concatenate([np.rad2deg(sig[:3]), sig[3:] * 1000.0])
    info_eig = np.linalg.eigvalsh(np.linalg.pinv(sol.cov))
    return ExtrinsicsResult(
        T_camera_laser=sol.T_camera_laser,
        covariance=cov,
        sigma=sigma,
        T_camera_target=tuple(sol.T_camera_target),
        poses_used=tuple(p.data.label for p in work),
        poses_rejected=tuple(rej),
        residuals=_residual_stats(work, sol),
        information_eigen=np.asarray(info_eig, dtype=np.float64),
        pose_data=tuple(
            replace(p.data, candidates=(p.cand,) if p.cand is not None else p.data.candidates) for p in work
        ),
        pose_residuals=tuple(sol.per_pose),
        notes=tuple(notes),
        inflation=factor,
    )


def _rescaled_chi2(
    work: list[_Pose],
    sol: _Solution,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    cfg: ExtrinsicsConfig,
    what: str,
    s: float,
) -> float:
    """The misfit score (:func:`_misfit_score`) of the joint solve with the target scaled by ``s``
    (``what="target"``) or the image's normalised coordinates scaled by ``s`` (``what="focal"``: the camera
    file's focal length ``s`` times too large), started from ``sol``."""
    if what == "target":
        tgt = target.scaled(s)
        poses = [replace(P, edges_target=P.edges_target * s) for P in work]
    else:
        tgt = target
        poses = [replace(P, edge_xy=[e * s for e in P.edge_xy]) for P in work]
    prob = _Problem(poses, tgt, outline, camera)
    init = list(sol.T_camera_target)
    if what == "target":
        # keep the target's centroid where it was (the image fixes it): scaled about its centroid
        c = target.vertices().mean(axis=0)
        init = [RigidTransform(T.R, T.t + T.R @ (c * (1.0 - s))) for T in init]
    try:
        got = _solve(prob, sol.T_camera_laser, init, cfg)
    except (np.linalg.LinAlgError, ValueError):
        return float("inf")
    return _misfit_score(got, cfg)


def _misfit_score(sol: _Solution, cfg: ExtrinsicsConfig) -> float:
    """Above 1: the model check refuses (a residual kind beyond ``misfit_refuse`` times its noise, or poses
    scattering more than ``max_inflation`` times theirs)."""
    kinds = _type_rms(sol.per_pose)
    _, factor = honest_covariance(sol)
    return max(max(kinds.values()) / cfg.misfit_refuse, factor / cfg.max_inflation)


def _misfit_message(
    work: list[_Pose],
    sol: _Solution,
    kinds: dict[str, float],
    factor: float,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    cfg: ExtrinsicsConfig,
) -> str:
    """One line: how far beyond the noise the data disagree, and which input is suspect (a target scale or a
    focal length that removes most of the misfit is named with its size)."""
    from scipy.optimize import minimize_scalar

    stats = _residual_stats(work, sol)
    head = (
        "the laser and the image disagree far beyond their noise (RMS residuals in noise units: laser plane "
        f"{kinds['plane']:.1f} ({stats['laser_plane_rms_mm']:.1f} mm), scan ends {kinds['end']:.1f} "
        f"({stats['laser_end_rms_mm']:.0f} mm), image edges {kinds['edge']:.1f} "
        f"({stats['image_edge_rms_px']:.2f} px), at most {cfg.misfit_refuse:g} accepted; the poses scatter "
        f"{factor:.1f}x their noise, at most {cfg.max_inflation:g}x accepted)"
    )
    base = _misfit_score(sol, cfg)
    best: tuple[float, str, float] | None = None
    for what in ("target", "focal"):
        opt = minimize_scalar(
            lambda s, w=what: _rescaled_chi2(work, sol, camera, target, outline, cfg, w, float(s)),
            bounds=(0.93, 1.07),
            method="bounded",
            options={"xatol": 0.002, "maxiter": 12},
        )
        if best is None or float(opt.fun) < best[0]:
            best = (float(opt.fun), what, float(opt.x))
    inside = best is not None and 0.935 < best[2] < 1.065  # an optimum at a bound explains nothing
    if best is not None and inside and best[0] < min(0.5 * base, 1.0) and abs(best[2] - 1.0) > 0.003:
        pct = 100.0 * (best[2] - 1.0)
        if best[1] == "target":
            return (
                f"{head}: the target file's size looks wrong: the data fit a target {best[2]:.3f} times the "
                f"file's ({pct:+.1f} %); measure the target again and fix the target file (metres)"
            )
        return (
            f"{head}: the camera file looks wrong: the data fit a focal length {1 / best[2]:.3f} times the "
            f"file's ({-pct:+.1f} % on fx, fy); use the camera file (intrinsics) of this camera "
            "(calibrate-intrinsics)"
        )
    return (
        f"{head}: the camera file (intrinsics: focal length, principal point, distortion) or the target file "
        "(size, units) does not match the recording; check both"
    )


def _residual_stats(work: list[_Pose], sol: _Solution) -> dict[str, float]:
    plane_m = np.concatenate(
        [
            r["plane"] * np.repeat(p.sig_pts, [q.shape[0] for q in p.pts])
            for p, r in zip(work, sol.per_pose, strict=True)
        ]
    )
    end_m = np.concatenate(
        [r["end"] * np.asarray(p.sig_ends) for p, r in zip(work, sol.per_pose, strict=True)]
    )
    edge_px = np.concatenate(
        [
            r["edge"] * np.repeat(p.sig_edge, [e.shape[0] for e in p.edge_xy])
            for p, r in zip(work, sol.per_pose, strict=True)
        ]
    )

    def rms(a: Array) -> float:
        return float(np.sqrt(np.mean(a * a))) if a.size else 0.0

    return {
        "laser_plane_rms_mm": rms(plane_m) * 1000.0,
        "laser_end_rms_mm": rms(end_m) * 1000.0,
        "image_edge_rms_px": rms(edge_px),
        "chi2_per_dof": sol.chi2 / sol.dof,
        "n_laser_points": int(plane_m.size),
        "n_end_points": int(end_m.size),
        "n_image_edge_points": int(edge_px.size),
        **{f"{k}_rms_noise": v for k, v in _type_rms(sol.per_pose).items()},
    }


def cramer_rao_bound(
    result: ExtrinsicsResult,
    camera: CameraModel,
    target: Target,
    T_camera_laser_true: RigidTransform,
    T_camera_target_true: Sequence[RigidTransform],
    config: ExtrinsicsConfig | None = None,
) -> Array:
    """(6, 6) Cramér–Rao bound of ``T_camera_laser`` (rad / m, left perturbation): the inverse information of
    the joint problem (same observations and noise levels as ``result``) evaluated at the true transforms."""
    cfg = config or ExtrinsicsConfig()
    outline = outline_model(target)
    work = []
    for pd, T_camera_target in zip(result.pose_data, T_camera_target_true, strict=True):
        # the image edges the solution used (pose_data holds the chosen hypothesis first)
        if not pd.candidates or pd.candidates[0].edges is None:
            raise CalibrationError("the result holds no image edges for a pose (not a target-method result)")
        cand = PoseCandidate(T_camera_target, pd.candidates[0].labels, 0.0, pd.candidates[0].edges)
        assign = _assignment_at(pd, T_camera_target, T_camera_laser_true, target)
        work.append(_make_pose(pd, cand, assign, cfg))
    problem = _Problem(work, target, outline, camera)
    z = np.zeros(problem.n_params())
    J = problem.jacobian(z, T_camera_laser_true, list(T_camera_target_true))
    return np.asarray(np.linalg.inv(J.T @ J)[:6, :6], dtype=np.float64)


def _assignment_at(
    pd: PoseData, T_camera_target: RigidTransform, T_camera_laser: RigidTransform, target: Target
) -> tuple[int, int]:
    n_c = target.normals() @ T_camera_target.R.T
    d_c = target.plane_offsets() + n_c @ T_camera_target.t
    cost = []
    for assign in ((0, 1), (1, 0)):
        c = 0.0
        for w in range(2):
            pc = T_camera_laser.apply(pd.v.wings[w].points_laser)
            c += float(np.sum((pc @ n_c[assign[w]] - d_c[assign[w]]) ** 2))
        cost.append(c)
    return (0, 1) if cost[0] <= cost[1] else (1, 0)


def match_truth_poses(
    result: ExtrinsicsResult, candidates_true: Sequence[RigidTransform], target: Target
) -> list[RigidTransform]:
    """For each used pose, the true ``T_camera_target`` nearest in time order/space (helper for benchmarks):
    ``candidates_true`` are all true poses; the nearest in translation to the solved one is taken."""
    out = []
    for T in result.T_camera_target:
        d = [T.translation_distance_to(Tt) for Tt in candidates_true]
        out.append(candidates_true[int(np.argmin(d))])
    return out


def calibrate_extrinsics_from_target(
    scans: Sequence[LaserScan],
    frames: Sequence[ThermalFrame],
    camera: CameraModel,
    target: Target,
    config: ExtrinsicsConfig | None = None,
    progress: Callable[[str], Any] | None = None,
) -> ExtrinsicsResult:
    """``T_camera_laser`` by the target method on a recording: still poses, features, joint solve.

    (Was ``calibrate_target``, which is kept as a deprecated alias.)

    Raises :class:`CalibrationError` (one-line reason) when the recording holds too few usable poses, no
    target, or a degenerate set of poses.
    """
    cfg = config or ExtrinsicsConfig()
    if not scans:
        raise CalibrationError("the recording has no laser scans; check --scan-topic")
    if not frames:
        raise CalibrationError("the recording has no thermal frames; check --thermal-topic")
    h, w = frames[0].temperature_c.shape
    camera.with_size_check(w, h, "the thermal frames")
    outline = outline_model(target)
    still = find_still_poses(scans, frames, camera, cfg.T_camera_laser_guess, cfg.still)
    if progress:
        progress(f"{len(still)} still pose(s) found")
    if not still:
        raise CalibrationError(
            "no still poses in the recording (the scene never stays still for "
            f"{cfg.still.min_duration_s:g} s); hold the target still for a second at each pose"
        )
    data: list[PoseData] = []
    rejected: list[tuple[str, str]] = []
    for sp in still:
        got = extract_pose(sp, camera, target, outline, cfg)
        if isinstance(got, str):
            rejected.append((f"pose {sp.index}", got))
        else:
            data.append(got)
    if not data:
        reasons = sorted({r for _, r in rejected})
        raise CalibrationError(
            f"the target was found in none of the {len(still)} still poses ({'; '.join(reasons)}); check the "
            "target file, that the target is heated and inside the camera's view and the scan"
        )
    return solve_extrinsics(data, camera, target, cfg, rejected)


#: Deprecated names of this module: old name -> new name.
_DEPRECATED = {"calibrate_target": "calibrate_extrinsics_from_target"}


def __getattr__(name: str) -> Any:
    """``calibrate_target``: deprecated alias of :func:`calibrate_extrinsics_from_target` (it computes
    ``T_camera_laser`` by the target method, not a target); warns when the name is looked up."""
    if name in _DEPRECATED:
        new = _DEPRECATED[name]
        warnings.warn(
            f"lasertherm.calibration.extrinsics.{name} is deprecated: use {new} (same arguments)",
            DeprecationWarning,
            stacklevel=2,
        )
        return globals()[new]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
